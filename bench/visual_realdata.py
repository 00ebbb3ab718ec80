"""Both verdicts and the visual select's choice on every real file in ../shared/realdata (or the folder given).

    python bench/visual_realdata.py [FOLDER] [--json bench/visual_realdata.json]

For each file: the default `blinn` fit (the statistical verdict; the visual one: p95 and mean ΔE_ITP, the noise
and resolution floors, each region's p95 against its bar, where the misfit shows), `lambert`'s visual verdict (a
model without a highlight must fail wherever the data have one), and `brdffit.select(m)` (the visual criterion: the
cheapest candidate whose misfit is not visible in any region, or the one with the lowest mean ΔE_ITP), each with
its wall time in this process (the first fit of each shape compiles, unless the cache has it).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import time
from pathlib import Path

import jax

import brdffit

FILES = ("cornell_garnet_red.astm", "cornell_krylon_blue.astm", "rgl_golden_paper_pgII.txt",
         "zemax_radiant_imaging_sphere.bsdf", "rgl_satin_rosaline_rgb.bsdf", "rgl_vch_golden_yellow_rgb.bsdf",
         "alta_cea_retro_3M_yellow.dat")


def _regions(v) -> dict:
    return {k: {"p95": round(x["p95"], 2), "threshold": round(x["threshold"], 2), "noise_floor": round(x["noise_floor"], 2),
                "resolution_floor": round(x["resolution_floor"], 2), "adequate": x["adequate"],
                "weight": round(x["weight"], 3)} for k, x in v.regions.items()}


def one(path: Path) -> dict:
    m = brdffit.load(path)
    t0 = time.perf_counter()
    r = brdffit.fit(m, "blinn")
    t_fit = time.perf_counter() - t0
    flat = brdffit.fit(m, "lambert").visual
    t0 = time.perf_counter()
    s = brdffit.select(m)
    t_select = time.perf_counter() - t0
    v, chosen = r.visual, s.fits[s.selected].visual
    return {"file": path.name, "samples": len(m), "fit_model": "blinn", "fit_seconds": round(t_fit, 1),
            "statistically_adequate": r.adequate, "unexplained": r.unexplained,
            "p95_delta_e": v.delta_e["p95"], "mean_delta_e": v.delta_e["mean"], "threshold": v.threshold,
            "noise_floor_p95": v.noise_floor["p95"], "resolution_floor_p95": v.resolution_floor["p95"],
            "reference": v.resolution_floor["reference"], "regions": _regions(v), "visually_adequate": v.adequate,
            "where": v.where, "noise_floor_sigma": v.noise_floor["sigma"], "scale": v.scale,
            "lambert": {"p95_delta_e": flat.delta_e["p95"], "mean_delta_e": flat.delta_e["mean"],
                        "visually_adequate": flat.adequate, "failing": [k for k, x in flat.regions.items()
                                                                        if not x["adequate"]]},
            "selected": s.selected, "select_verdict": s.verdict, "select_seconds": round(t_select, 1),
            "selected_mean_delta_e": None if chosen is None else chosen.delta_e["mean"],
            "selected_adequate": None if chosen is None else chosen.adequate,
            "select_fits": sum(1 for row in s.rows if row["status"] != "not evaluated")}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("folder", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared" / "realdata"))
    ap.add_argument("--json", default=str(Path(__file__).with_name("visual_realdata.json")))
    args = ap.parse_args()
    rows = []
    for name in FILES:
        path = Path(args.folder) / name
        if path.exists():
            rows.append(one(path))
            print(json.dumps(rows[-1]), flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    out = {"date": time.strftime("%Y-%m-%d"), "commit": commit, "machine": f"{platform.processor() or platform.machine()}, "
           f"jax {jax.__version__} on {jax.default_backend()}", "rows": rows}
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
