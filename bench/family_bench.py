"""The run-time price of one program for a whole family (brdffit._models._family): each member fitted in its
own program and in the family's, first call (compilation included) and after compilation, in one process."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

MEMBERS = ("lambert+trowbridge-reitz+v-groove+fresnel", "trowbridge-reitz+v-groove", "lambert+gaussian+v-groove+fresnel",
           "lambert+phong-lobe", "lambert")


def _timed(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bench_family(repeats: int = 5, members: tuple[str, ...] = MEMBERS, presets: tuple[str, ...] | None = None) -> list[dict]:
    """Members of select's family (of ``presets``' candidates; select's default) on the 2000-sample mgo file,
    default residual (the noise model's passes)."""
    import brdffit
    from brdffit._analysis._select import candidates

    data = Path(__file__).resolve().parents[1] / "data_synthetic" / "mgo_blinn_hemisphere.csv"
    if not data.exists():
        return [{"case": "family skipped (no data_synthetic/ beside the package)"}]
    m = brdffit.load(data)
    shared = brdffit.families([brdffit.model(f) for f in (candidates(presets) if presets else candidates())])
    rows = []
    for form in members:
        runs = {}
        for label, family in (("own program", None), ("the family's program", shared[form])):
            def once(family=family):
                return brdffit.fit(m, form, check_energy=False, family=family)
            first, r = _timed(once)
            runs[label] = (first, statistics.median(_timed(once)[0] for _ in range(repeats)), r)
        (own_first, own_s, own_r), (fam_first, fam_s, fam_r) = runs.values()
        agree = max((abs(fam_r.params[k] - v) / max(abs(v), 1e-12) for k, v in own_r.params.items()), default=0.0)
        rows += [{"case": f"{form}, own program", "first_call_s": own_first, "seconds": own_s},
                 {"case": f"{form}, the family's program", "first_call_s": fam_first, "seconds": fam_s,
                  "x_own": fam_s / own_s, "agreement_with_own": agree}]
    return rows
