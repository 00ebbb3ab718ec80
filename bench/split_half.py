"""Do the stated error bars cover how much the answer moves? The split-half check on real files.

Each file is fitted whole and as two halves by the default path (``brdffit fit FILE --model MODEL``: no
sigma in these files, so the noise model): alternate incidence angles, or, for a file with one incidence,
alternate 30-degree sectors of outgoing azimuth phi_o - phi_i. For each key parameter
z = |A - B| / sqrt(sA^2 + sB^2) with s = the stated 95 % half-width / 1.96; honest error bars give z <= 3.

    python bench/split_half.py [FILES...] [--model blinn] [--uncertainty sandwich] [--json out/split_half.json]

Without FILES: every file in ../shared/realdata that brdffit reads.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

import brdffit

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
KEYS = ("c3", "n", "c2", "shininess", "m")


def halves(m: brdffit.Measurements) -> tuple[brdffit.Measurements, brdffit.Measurements, str]:
    """The two halves: alternate incidences, or alternate 30-degree azimuth sectors for one incidence."""
    groups = m.incidence_groups
    if len(groups) >= 2:
        a = np.concatenate(groups[0::2])
        b = np.concatenate(groups[1::2])
        return m.select(np.sort(a)), m.select(np.sort(b)), "alternate incidences"
    sector = np.floor(np.mod(m.phi_o - m.phi_i + 1e-9, 360.0) / 30.0).astype(int)
    return m.select(sector % 2 == 0), m.select(sector % 2 == 1), "alternate 30-degree sectors of phi_o - phi_i"


def _sd(e) -> float | None:
    if e.ci95 is None:
        return None
    return 0.5 * (e.ci95[1] - e.ci95[0]) / 1.959963984540054


def check(path: str, model: str, uncertainty: str) -> dict:
    m = brdffit.load(path)
    a, b, how = halves(m)
    t0 = time.perf_counter()
    full = brdffit.fit(m, model, uncertainty=uncertainty)
    t_full = time.perf_counter() - t0
    fa = brdffit.fit(a, model, uncertainty=uncertainty)
    fb = brdffit.fit(b, model, uncertainty=uncertainty)
    rows = {}
    for k in KEYS:
        if k not in full.estimates:
            continue
        ea, eb, ef = fa.estimates[k], fb.estimates[k], full.estimates[k]
        sa, sb = _sd(ea), _sd(eb)
        z = (abs(ea.value - eb.value) / math.hypot(sa, sb)) if sa is not None and sb is not None and (sa or sb) else None
        half = None if ef.ci95 is None else 0.5 * (ef.ci95[1] - ef.ci95[0])
        rows[k] = {"full": ef.value, "full_ci95": ef.ci95, "half_width_rel": None if half is None else half / abs(ef.value),
                   "A": ea.value, "B": eb.value, "sA": sa, "sB": sb, "z": z,
                   "inflation": (full.uncertainty.inflation.get(k) if full.uncertainty else None)}
    return {"file": Path(path).name, "model": model, "uncertainty": uncertainty, "split": how,
            "samples": len(m), "halves": [len(a), len(b)], "clusters": full.uncertainty.clusters if full.uncertainty else None,
            "adequate": full.adequate, "seconds_full": t_full, "params": rows,
            "converged": [full.converged, fa.converged, fb.converged]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--model", default="blinn")
    ap.add_argument("--uncertainty", default="sandwich")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    files = args.files or sorted(str(p) for p in REALDATA.glob("*") if p.name != "README.md")
    out = []
    for f in files:
        try:
            res = check(f, args.model, args.uncertainty)
        except (brdffit.MeasurementError, ValueError) as e:
            print(f"{Path(f).name}: skipped ({e})", file=sys.stderr)
            continue
        out.append(res)
        for k, row in res["params"].items():
            z = "—" if row["z"] is None else f"{row['z']:.2f}"
            hw = "—" if row["half_width_rel"] is None else f"{100 * row['half_width_rel']:.3g} %"
            print(f"{res['file']:>36} {k:>4} full {row['full']:.5g} (±{hw}, x{row['inflation'] or float('nan'):.3g}) "
                  f"A {row['A']:.5g} B {row['B']:.5g}  z {z}  [{res['clusters']} clusters, {res['seconds_full']:.1f} s]",
                  flush=True)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
