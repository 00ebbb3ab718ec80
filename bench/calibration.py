"""Simulation-based calibration of the uncertainty: how often do the 50 % and 90 % intervals contain
the truth, for MCMC and for the least-squares intervals?

Each of N data sets is drawn from the simulation prior below (which is also the inference prior,
as calibration requires), 100 hemisphere samples of MgO-like blinn data with 5 % noise, then
fitted by least squares (intervals value +- z stderr) and by MCMC (central posterior quantiles).

python bench/calibration.py [--datasets 100] [--moves stretch|de] [--json out/calibration.json]
"""

import argparse
import json
import time

import emcee
import jax
import numpy as np

jax.config.update("jax_cpu_enable_async_dispatch", False)  # as the command line runs

import brdffit  # noqa: E402
from brdffit import Prior

PRIOR = {"kd": Prior("uniform", 0.2, 0.8), "ks": Prior("log-uniform", 0.3, 3.0),
         "c3": Prior("uniform", 0.1, 0.6), "n": Prior("uniform", 1.3, 2.5)}
LEVELS = {"50 %": 0.6744897501960817, "90 %": 1.6448536269514722}


def draw(rng):
    out = {}
    for k, p in PRIOR.items():
        u = rng.uniform(*p.space_bounds)
        out[k] = float(p.to_natural(u))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--datasets", type=int, default=100)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--moves", choices=["de", "stretch"], default="de",
                    help="differential evolution (brdffit's default) or emcee's stretch move")
    ap.add_argument("--json")
    args = ap.parse_args()
    moves = None if args.moves == "de" else emcee.moves.StretchMove()
    rng = np.random.default_rng(2026)
    hits = {method: {lvl: {k: 0 for k in PRIOR} for lvl in LEVELS} for method in ("lsq", "mcmc")}
    widths = {method: {k: [] for k in PRIOR} for method in ("lsq", "mcmc")}
    times = {"lsq": 0.0, "mcmc": 0.0}
    used = 0
    for i in range(args.datasets):
        truth = draw(rng)
        m = brdffit.synthesize("mgo", pattern="hemisphere", samples=args.samples, noise=0.05, seed=i, params=truth)
        t0 = time.perf_counter()
        lsq = brdffit.fit(m, "blinn")
        t1 = time.perf_counter()
        post = brdffit.fit_mcmc(m, "blinn", lsq=lsq, priors=PRIOR, seed=i, max_steps=20000,
                               moves=moves)
        t2 = time.perf_counter()
        times["lsq"] += t1 - t0
        times["mcmc"] += t2 - t1
        used += 1
        samples = post.posterior.samples
        names = list(post.posterior.sample_names)
        for k in PRIOR:
            x = samples[:, names.index(k)]
            e = lsq.estimates[k]
            for lvl, z in LEVELS.items():
                tail = (1 - {"50 %": 0.5, "90 %": 0.9}[lvl]) / 2
                lo, hi = np.quantile(x, [tail, 1 - tail])
                hits["mcmc"][lvl][k] += lo <= truth[k] <= hi
                if e.stderr is not None:
                    hits["lsq"][lvl][k] += abs(e.value - truth[k]) <= z * e.stderr
            widths["mcmc"][k].append(float(np.quantile(x, 0.95) - np.quantile(x, 0.05)))
            widths["lsq"][k].append(2 * LEVELS["90 %"] * (e.stderr or np.nan))
        print(f"{i + 1}/{args.datasets}", flush=True, end="\r")
    table = {method: {lvl: {k: hits[method][lvl][k] / used for k in PRIOR} for lvl in LEVELS} for method in hits}
    result = {"datasets": used, "samples": args.samples, "moves": args.moves, "coverage": table,
              "median_width_90": {m_: {k: float(np.nanmedian(v)) for k, v in w.items()} for m_, w in widths.items()},
              "seconds_per_fit": {k: v / used for k, v in times.items()}}
    print()
    print("| method | interval | " + " | ".join(PRIOR) + " | seconds per fit |")
    print("|---|---|" + "---|" * len(PRIOR) + "---|")
    for method in ("lsq", "mcmc"):
        for lvl in LEVELS:
            cells = " | ".join(f"{table[method][lvl][k]:.2f}" for k in PRIOR)
            print(f"| {method} | {lvl} | {cells} | {result['seconds_per_fit'][method]:.3g} |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
