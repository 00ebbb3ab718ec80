"""Model-form spread: how far the key parameters move when the residual or the model's form changes.

The part of the uncertainty that no likelihood captures (docs/conventions.md §5b): the same data fitted with
other residual kinds (what "close" means) and with the model's shadowing and Fresnel terms swapped for their
alternatives (v-groove / Smith, exact Fresnel / Schlick), each a reasonable reading of the same surface.
When the stated interval is narrower than this spread, the choice of form matters more than the noise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

from .._data._channels import base_name
from .._data._measurements import Measurements
from .._fit._residuals import NOISE_MODEL
from .._fit._results import FitResult
from .._judge._lsq import fit_many
from .._models._parameters import lobe_base

KINDS = ("absolute", "e1", "e2")  # besides the fit's own; E1/E2 of Low et al. 2012
SWAPS = {"v-groove": "smith", "smith": "v-groove", "fresnel": "schlick", "schlick": "fresnel"}


@dataclasses.dataclass(frozen=True)
class Spread:
    """Each variant's key parameters; ``rows`` are (variant, converged, {name: value}, unexplained)."""

    keys: tuple[str, ...]
    rows: tuple[tuple[str, bool, dict, float], ...]

    def ranges(self) -> dict[str, tuple[float, float]]:
        out = {}
        for k in self.keys:
            vals = [p[k] for _, ok, p, _ in self.rows if ok and k in p and math.isfinite(p[k])]
            if vals:
                out[k] = (min(vals), max(vals))
        return out

    def describe(self, result: FitResult) -> str:
        parts = []
        for k, (lo, hi) in self.ranges().items():
            e = result.estimates.get(k)
            half = None if e is None or e.ci95 is None else 0.5 * (e.ci95[1] - e.ci95[0])
            tail = "" if half is None else (f", {0.5 * (hi - lo) / half:.2g}x the stated 95 % half-width" if half > 0 else "")
            parts.append(f"{k} {lo:.4g}-{hi:.4g}{tail}")
        return "across residuals and model forms: " + "; ".join(parts) if parts else "no variant converged"


def variants(components: str) -> list[str]:
    """The model with each shadowing or Fresnel component swapped for its alternative, one at a time."""
    parts = components.split("+")
    out = []
    for i, p in enumerate(parts):
        if p in SWAPS and SWAPS[p] not in parts:
            out.append("+".join(parts[:i] + [SWAPS[p]] + parts[i + 1:]))
    return out


def model_form_spread(m: Measurements, result: FitResult, kinds: Sequence[str] = KINDS,
                      models: Sequence[str] | None = None) -> Spread:
    """Refit ``m`` as ``result`` was, with each other residual kind and each model variant (``models``, default
    :func:`variants` of the fit's model), and collect the key (nonlinear, non-amplitude) parameters."""
    keys = tuple(k for k, e in result.estimates.items() if not e.fixed and lobe_base(base_name(k)) not in ("kd", "ks"))
    form = result.components or result.model
    options = dict(fixed=dict(result.fixed), uncertainty="model")
    rows = [(f"{result.model}, {result.residual} (the fit)", result.converged,
             {k: result.params[k] for k in keys}, result.unexplained)]
    for kind in kinds:
        if kind == result.residual:
            continue
        r = fit_many([m], form, residual=kind, **options)[0]
        rows.append((f"{result.model}, {kind}", r.converged, {k: r.params[k] for k in keys if k in r.params},
                     r.unexplained))
    own = None if result.residual == NOISE_MODEL else result.residual
    for other in (variants(form) if models is None else models):
        r = fit_many([m], other, residual=own, **options)[0]
        rows.append((other, r.converged, {k: r.params[k] for k in keys if k in r.params}, r.unexplained))
    return Spread(keys, tuple(rows))
