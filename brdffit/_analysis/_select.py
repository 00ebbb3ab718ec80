"""Choose the cheapest model a scene requires: among the presets, their component subsets, and
their Schlick variants, the cheapest (by measured evaluation cost, then parameter count) whose
error within the scene's angular domain is at most the best candidate's plus a tolerance.

The error is the unexplained fraction rms(y - f) / rms(y) in the instrument's units (a constant noise
floor there: BRDF x cos(theta_o)): unlike a relative RMSE it means the same with exact zeros, negative
noise and eight decades of range, and it weighs the samples by the signal a renderer reproduces."""

from __future__ import annotations

import dataclasses
import itertools
import math

from .._data._measurements import Measurements
from .._fit._adequacy import TRY_SECOND_LOBE
from .._fit._api import fit, with_energy
from .._fit._results import FitResult
from .._models._family import families
from .._models._model import COMPONENTS, PRESETS, Distribution
from .._models._model import model as make_model
from ._compare import evaluation_cost_ns

COST_RESOLUTION = 1.15  # measured costs within 15 % of each other count as equal (timing noise)


SELECT_PRESETS = ("phong", "blinn-phong", "torrance-sparrow", "blinn")  # the source page's four: the default
RENDERER_PRESETS = SELECT_PRESETS + ("ggx",)  # and GGX-Smith, for a renderer's choice (presets=RENDERER_PRESETS)


def candidates(presets: tuple[str, ...] = SELECT_PRESETS) -> list[str]:
    """Component forms: every subset of each preset that keeps its lobe, lambert alone, and Schlick for
    Fresnel. (Cook-Torrance's Beckmann lobe is within a few percent of the Gaussian and of GGX at these
    roughnesses, and conductors need grazing data to tell: fit those by name or add them to ``presets``.)"""
    forms = {"lambert"}
    for form in (PRESETS[p] for p in presets):
        parts = form.split("+")
        lobe = next(p for p in parts if issubclass(COMPONENTS[p], Distribution))
        optional = [p for p in parts if p != lobe]
        for k in range(len(optional) + 1):
            for extra in itertools.combinations(optional, k):
                chosen = set(extra) | {lobe}
                forms.add(make_model("+".join(chosen)).components_form)
                if "fresnel" in chosen:
                    forms.add(make_model("+".join((chosen - {"fresnel"}) | {"schlick"})).components_form)
    return sorted(forms)


def second_lobe(r: FitResult) -> str | None:
    """The two-lobe form of ``r``'s model (its lobe repeated: a coat over a base) when the verdict on ``r``
    found structured residuals around the mirror direction; None otherwise, or when it already has two."""
    m = make_model(r.components or r.model)
    if len(m.lobes) != 1 or r.adequate is not False or not any(TRY_SECOND_LOBE in w for w in r.warnings):
        return None
    return m.components_form + "+" + "+".join(c.name for c in m.lobes[0].components)


@dataclasses.dataclass(frozen=True)
class Selection:
    selected: str
    tolerance: float
    max_theta: float | None
    threshold: float
    best: FitResult
    rows: tuple[dict, ...]
    fits: dict

    def to_json(self) -> dict:
        return {"selected": self.selected, "tolerance": self.tolerance, "max_theta": self.max_theta,
                "threshold_unexplained": self.threshold,
                "best": {"model": self.best.model, "unexplained": self.best.unexplained, "rmse_rel": self.best.rmse_rel},
                "candidates": list(self.rows)}

    def summary(self) -> str:
        lines = [f"selected: {self.selected} (unexplained within {self.threshold:.4g} = best {self.best.unexplained:.4g} "
                 f"[{self.best.model}] + tolerance {self.tolerance:g})"]
        for row in self.rows:
            if row["status"] != "not evaluated":
                lines.append(f"  {row['model']:<45} {row['status']:<14} {row['reason']}")
        return "\n".join(lines)


def _cost_key(form: str, costs: dict[str, float]) -> tuple:
    c = costs[form]
    return (round(math.log(c) / math.log(COST_RESOLUTION)), len(make_model(form).param_names), form.count("+"), form)


def select(measurements: Measurements, tolerance: float = 0.01, max_theta: float | None = None, *,
           residual: str | None = None, costs: dict[str, float] | None = None,
           presets: tuple[str, ...] = SELECT_PRESETS, programs: str = "family") -> Selection:
    """The cheapest candidate whose unexplained fraction is within ``tolerance`` of the best candidate's.

    The presets are fitted first (the best of them sets the bar); when the best leaves structured
    residuals around the mirror direction its two-lobe form is fitted too, and sets the bar if it is
    better. The other candidates are then tried from the cheapest up, stopping at the first that meets
    the bar, so no model richer than needed is fitted. ``costs`` (ns per sample by component form)
    replaces the measured costs. ``presets`` are the families considered (the source page's four by
    default; ``RENDERER_PRESETS`` adds GGX with Smith shadowing, ~30 % more fits). ``programs``: 'family'
    (default) fits the one-lobe candidates and lambert in one compiled program (:class:`brdffit.Family`), 'own'
    compiles each candidate's own (3-8x faster per fit, ~5 s to compile each; README, "family").
    """
    if programs not in ("family", "own"):
        raise ValueError(f"programs must be 'family' or 'own', not {programs!r}")
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, not {tolerance}")
    scene = measurements if max_theta is None else measurements.within(max_theta)
    if len(scene) < 8:
        raise ValueError(f"{measurements.source}: only {len(scene)} samples have theta_i and theta_o <= {max_theta}; "
                         "need at least 8")
    unknown = [p for p in presets if p not in PRESETS]
    if unknown or not presets:
        raise ValueError(f"select: unknown preset(s) {', '.join(unknown) or '(none given)'}; choose from {', '.join(PRESETS)}")
    forms = candidates(tuple(presets))
    costs = dict(costs) if costs else {f: evaluation_cost_ns(f) for f in forms}
    fits: dict[str, FitResult] = {}
    # one compiled program for the candidates, their components switched at run time (brdffit._models._family)
    shared = families([make_model(f) for f in forms]) if programs == "family" else {}

    def fitted(form: str) -> FitResult:
        if form not in fits:  # the chosen one's energy, below
            fits[form] = fit(scene, form, residual=residual, check_energy=False, family=shared.get(form),
                             exact_refits=False)
        return fits[form]

    best = min((fitted(make_model(p).components_form) for p in presets), key=lambda r: r.unexplained if r.converged else math.inf)
    two = second_lobe(best)
    if two is not None:  # one lobe leaves structured residuals around the mirror direction: try two
        forms.append(two)
        costs.setdefault(two, evaluation_cost_ns(two))
        if fitted(two).converged and fitted(two).unexplained < best.unexplained:
            best = fitted(two)
    threshold = best.unexplained + tolerance
    order = sorted(forms, key=lambda f: _cost_key(f, costs))
    selected = None
    for form in order:
        r = fitted(form)
        if r.converged and r.unexplained <= threshold:
            selected = form
            break
    rows = []
    sel_cost = costs[selected]
    for form in order:
        r = fits.get(form)
        row = {"model": form, "cost_ns_per_sample": costs[form], "n_params": len(make_model(form).param_names),
               "unexplained": None if r is None else r.unexplained, "rmse_rel": None if r is None else r.rmse_rel,
               "converged": None if r is None else r.converged}
        if form == selected:
            row.update(status="selected", reason=f"unexplained {r.unexplained:.4g} <= {threshold:.4g}, the cheapest that is")
        elif r is not None and (not r.converged or r.unexplained > threshold):
            why = f"did not converge ({r.message})" if not r.converged else f"unexplained {r.unexplained:.4g} > {threshold:.4g}"
            row.update(status="too inaccurate", reason=why)
        else:
            extra = f"unexplained {r.unexplained:.4g}; " if r is not None else ""
            row.update(status="not needed" if r is not None else "not evaluated",
                       reason=f"{extra}{costs[form] / sel_cost:.2g}x the cost of {selected}, which is within tolerance")
        rows.append(row)
    fits[selected] = with_energy(fits[selected])
    return Selection(selected, tolerance, max_theta, threshold, best, tuple(rows), fits)
