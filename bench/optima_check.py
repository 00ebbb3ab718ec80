"""Do two versions of the solver reach the same optima? The check behind every change to the search (the grid,
the short runs, their tolerance; README, batched section).

``run`` fits 1500 varied 200-sample problems through ``fit_many`` — blinn and torrance-sparrow on mgo and
aluminium data, and blinn on torrance-sparrow data, 300 each, seeded — and writes each problem's cost, message,
continuation and parameters. ``compare`` reads two such files and says, per configuration, how many fits ended
worse or better than the first file's by more than 1e-9 in cost, the largest differences, the mean number of
starts that agree, and how many needed the Levenberg-Marquardt fallback.

python bench/optima_check.py run out/before.json      (check out the other version, then)
python bench/optima_check.py run out/after.json
python bench/optima_check.py compare out/before.json out/after.json
"""

import argparse
import json
import re

import jax
import numpy as np

jax.config.update("jax_cpu_enable_async_dispatch", False)  # as the command line runs

import brdffit  # noqa: E402

CONFIGS = (("mgo", "blinn", "blinn"), ("mgo", "torrance-sparrow", "torrance-sparrow"), ("aluminium", "blinn", "blinn"),
           ("mgo", "blinn", "torrance-sparrow"), ("aluminium", "torrance-sparrow", "torrance-sparrow"))


def run(path: str, count: int = 300) -> None:
    rng = np.random.default_rng(3)
    out = {}
    for material, model, truth in CONFIGS:
        ms = []
        for i in range(count):
            params = {"n": float(rng.uniform(1.3, 2.5))} if material == "mgo" else {}
            if truth == "blinn":
                params["c3"] = float(rng.uniform(0.1, 0.8))
            else:
                params["c2"] = float(rng.uniform(0.05, 0.5))
            ms.append(brdffit.synthesize(material, pattern="hemisphere", samples=200, seed=i, params=params, model=truth))
        rs = brdffit.fit_many(ms, model)
        out[f"{material}:{model}:{truth}"] = {"cost": [r.cost for r in rs], "message": [r.message for r in rs],
                                              "continuation": [r.continuation for r in rs],
                                              "params": [r.params for r in rs]}
        print(material, model, "on", truth, "data: converged", np.mean([r.converged for r in rs]), flush=True)
    with open(path, "w") as f:
        json.dump(out, f)


def _agree(messages) -> float:
    counts = [re.search(r"(\d+) of \d+ starts", m) for m in messages]
    return float(np.mean([int(c.group(1)) for c in counts if c])) if any(counts) else float("nan")


def compare(first: str, second: str) -> None:
    with open(first) as f:
        a = json.load(f)
    with open(second) as f:
        b = json.load(f)
    for key in a:
        ca, cb = np.array(a[key]["cost"]), np.array(b[key]["cost"])
        rel = (cb - ca) / ca
        fallback = [sum("Levenberg" in c for c in x[key]["continuation"]) for x in (a, b)]
        print(f"{key:45s} worse: {np.sum(rel > 1e-9):3d}  better: {np.sum(rel < -1e-9):3d}  "
              f"largest {rel.max():+.2e} / {rel.min():+.2e}  agree {_agree(a[key]['message']):.2f} -> "
              f"{_agree(b[key]['message']):.2f}  LM fallback {fallback[0]} -> {fallback[1]}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("run").add_argument("json")
    both = sub.add_parser("compare")
    both.add_argument("first")
    both.add_argument("second")
    args = parser.parse_args()
    if args.what == "run":
        run(args.json)
    else:
        compare(args.first, args.second)
