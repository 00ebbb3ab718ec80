"""Choose the cheapest model a scene requires: among the presets, their component subsets, and their Schlick
variants, the cheapest (by operation count, then parameter count) that is good enough within the scene's
angular domain.

Good enough, by ``criterion``: 'visual' (the default), visually adequate — in every region (highlight,
off-specular, grazing) its misfit's p95 ΔE_ITP is within one JND, the measurement's own noise floor or what the
data's own model-free reference resolves there (brdffit._judge._visual); 'statistical', its unexplained fraction
rms(y - f) / rms(y) in the instrument's units (a constant noise floor there: BRDF x cos(theta_o)) within a
tolerance of the best candidate's. The cost is XLA's operation count of the candidate's BRDF
(brdffit._analysis._compare.evaluation_cost_flops): the same file always gives the same selection and table."""

from __future__ import annotations

import dataclasses
import itertools
import math

from .._data._measurements import Measurements
from .._data._scene import Scene
from .._fit._results import FitResult
from .._judge._adequacy import TRY_SECOND_LOBE
from .._judge._api import fit, in_scene, with_energy, with_visual
from .._judge._visual_fit import refit_visually
from .._models._family import families
from .._models._model import COMPONENTS, PRESETS, Distribution
from .._models._names import model as make_model
from ._compare import evaluation_cost_flops

CRITERIA = ("visual", "statistical")


SELECT_PRESETS = ("phong", "blinn-phong", "torrance-sparrow", "blinn")  # the source page's four: the default
RENDERER_PRESETS = SELECT_PRESETS + ("ggx",)  # and GGX-Smith, for a renderer's choice (presets=RENDERER_PRESETS)
FALLBACK_PRESETS = ("ggx", "cook-torrance", "roughplastic")  # tried by the visual criterion when nothing cheaper is
BETTER_DIFFUSE = ("minnaert",)  # the diffuse terms the visual criterion's ladder tries in place of Lambert
# relative: mean ΔE_ITP this close are one misfit (the VCH file's lambert and minnaert under two Phong lobes, both
# fitted by the visual objective: 15.273147414 against 15.273147408), and the cheaper candidate is the closest
SAME_MEAN = 1e-6
VISUAL_REFITS = 2  # the closest candidates (by mean ΔE) refitted by the visual objective when none is adequate,
# and the ladder's richest form (the most parameters): the visual objective lowers a flexible model's mean the most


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
    """What ``select`` chose and why: the selected component form, the criterion, the verdict in words, the
    candidates' table (``rows``) and their fits; ``summary()`` and ``to_json()``."""

    selected: str
    criterion: str
    tolerance: float
    scene: Scene | None
    threshold: float | None  # the statistical criterion's bar on the unexplained fraction
    best: FitResult
    rows: tuple[dict, ...]
    fits: dict
    verdict: str  # the choice in words, and what it misses by when nothing is good enough

    @property
    def max_theta(self) -> float | None:
        return None if self.scene is None else self.scene.max_theta_o

    def to_json(self) -> dict:
        return {"selected": self.selected, "criterion": self.criterion, "verdict": self.verdict,
                "objective": "visual" if self.fits[self.selected].residual == "visual" else "likelihood",
                "tolerance": self.tolerance, "scene": None if self.scene is None else self.scene.to_json(),
                "threshold_unexplained": self.threshold,
                "best": {"model": self.best.model, "unexplained": self.best.unexplained, "rmse_rel": self.best.rmse_rel,
                         "p95_delta_e": None if self.best.visual is None else self.best.visual.delta_e["p95"]},
                "cost": "operations per sample of the BRDF (XLA cost analysis: flops + 20 per transcendental + 1)",
                "candidates": list(self.rows)}

    def summary(self) -> str:
        lines = [f"selected: {self.selected} ({self.criterion} criterion) — {self.verdict}"]
        for row in self.rows:
            if row["status"] != "not evaluated":
                lines.append(f"  {row['model']:<45} {row['status']:<18} {row['reason']}")
        return "\n".join(lines)


def _cost_key(form: str, costs: dict[str, float]) -> tuple:
    return (round(costs[form], 3), len(make_model(form).param_names), form.count("+"), form)


def _lowest_mean(forms, fits: dict[str, FitResult], costs: dict[str, float]) -> str:
    """The candidate with the lowest scene-weighted mean ΔE_ITP, the cheapest of those within SAME_MEAN of it: a
    Lambert term and Minnaert's at k_m = 1 fitted to one optimum differ by rounding, not by a misfit."""
    lowest = min(_mean(fits[f]) for f in forms)
    return min((f for f in forms if _mean(fits[f]) <= lowest * (1 + SAME_MEAN)), key=lambda f: _cost_key(f, costs))


def _p95(r: FitResult) -> float:
    return r.visual.delta_e["p95"] if r.converged and r.visual is not None else math.inf


def _mean(r: FitResult) -> float:
    """The scene-weighted mean ΔE_ITP: what ranks candidates when none is adequate (a p95 can be won by a model
    without a highlight, whose misfit is confined to the few percent of the scene where the highlight lies)."""
    return r.visual.delta_e["mean"] if r.converged and r.visual is not None else math.inf


def _visually_adequate(r: FitResult) -> bool:
    return bool(r.converged and r.visual is not None and r.visual.adequate)


def select(measurements: Measurements, tolerance: float = 0.01, max_theta: float | None = None, *,
           scene: Scene | None = None, criterion: str = "visual", residual: str | None = None,
           costs: dict[str, float] | None = None, presets: tuple[str, ...] = SELECT_PRESETS,
           programs: str = "family", diffuse: tuple[str, ...] = BETTER_DIFFUSE) -> Selection:
    """The cheapest candidate that is good enough for the scene (``scene``, or ``max_theta``: theta_i and
    theta_o within it; the whole measured hemisphere without either).

    ``criterion='visual'``: the cheapest visually adequate candidate. The presets are fitted first; when none is
    adequate, the best with each of the ``diffuse`` terms in place of Lambert (Minnaert's limb darkening by default;
    add ``eon`` or ``burley`` for a renderer's rough diffuse), its two-lobe form (with each diffuse) and the
    renderer presets (ggx, cook-torrance, roughplastic) are tried; when none of those is either, the two closest
    by mean ΔE and the richest of the ladder are fitted again by the visual objective, and the cheapest adequate or
    else the one with the lowest scene-weighted mean ΔE is returned with a sentence saying where it misses and by
    how much. A candidate that did not converge is fitted again from the best preset's optimum, not dropped (its row
    says so). Otherwise the candidates are tried from the cheapest up, stopping at the first adequate one.
    ``criterion='statistical'``: the cheapest whose unexplained fraction is within ``tolerance`` of the best
    candidate's (the presets, and the best's two-lobe form when it leaves structured residuals around the mirror
    direction, set the bar).

    ``costs`` (operations per sample by component form) replaces the counted ones. ``presets`` are the families
    considered (the source page's four by default; ``RENDERER_PRESETS`` adds GGX with Smith shadowing).
    ``programs``: 'family' (default) fits the one-lobe candidates and lambert in one compiled program
    (:class:`brdffit.Family`), 'own' compiles each candidate's own (faster per fit, ~5 s to compile each).
    """
    if programs not in ("family", "own"):
        raise ValueError(f"programs must be 'family' or 'own', not {programs!r}")
    from .._models._diffuse import Diffuse

    wrong = [d for d in diffuse if d == "lambert" or not issubclass(COMPONENTS.get(d, type), Diffuse)]
    if wrong:
        names = ", ".join(n for n, c in COMPONENTS.items() if issubclass(c, Diffuse) and n != "lambert")
        raise ValueError(f"select: {', '.join(wrong)} is not a diffuse term to try in place of Lambert; choose from {names}")
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, not {tolerance}")
    if scene is not None and max_theta is not None:
        raise ValueError("give a scene or max_theta, not both")
    if max_theta is not None:
        scene = Scene.within(max_theta)
    data = measurements if scene is None else in_scene(measurements, scene)
    unknown = [p for p in presets if p not in PRESETS]
    if unknown or not presets:
        raise ValueError(f"select: unknown preset(s) {', '.join(unknown) or '(none given)'}; choose from {', '.join(PRESETS)}")
    forms = candidates(tuple(presets))
    costs = dict(costs) if costs else {}
    for f in forms:
        costs.setdefault(f, evaluation_cost_flops(f))
    fits: dict[str, FitResult] = {}
    # one compiled program for the candidates, their components switched at run time (brdffit._models._family)
    shared = families([make_model(f) for f in forms]) if programs == "family" else {}

    reference_floor = None  # every candidate is judged against the best preset's noise floor, not its own
    judged: set[str] = set()
    anchor: list[FitResult] = []  # the best preset's fit, once known: where a failed candidate starts again
    rescued: dict[str, str] = {}

    def unjudged(form: str) -> FitResult:
        if form not in fits:  # the chosen one's energy, below
            fits[form] = fit(data, form, residual=residual, check_energy=False, family=shared.get(form),
                             exact_refits=False, scene=scene, visual=False)
        if not fits[form].converged and anchor and form not in rescued:
            first = fits[form]
            again = fit(data, form, residual=residual, check_energy=False, exact_refits=False, scene=scene,
                        visual=False, start=anchor[0].params, family=shared.get(form))
            rescued[form] = (f"fitted again from {anchor[0].components or anchor[0].model}'s optimum after "
                             f"'{first.message}'" + ("" if again.converged else f": {again.message}"))
            fits[form] = again
        return fits[form]

    def fitted(form: str) -> FitResult:  # and judged visually, against the reference floor once there is one
        if form not in judged:
            fits[form] = with_visual(data, unjudged(form), scene, floor=reference_floor)
            judged.add(form)
        return fits[form]

    def add(form: str) -> None:
        if form not in forms:
            forms.append(form)
            costs.setdefault(form, evaluation_cost_flops(form))

    preset_forms = [make_model(p).components_form for p in presets]
    best_form = min(preset_forms, key=lambda f: unjudged(f).unexplained if unjudged(f).converged else math.inf)
    best = fitted(best_form)  # judged against its own floor, which then serves every candidate
    if best.converged:
        anchor.append(best)
    reference_floor = None if best.visual is None else best.visual.noise_floor
    threshold = None
    selected, verdict = None, ""
    if criterion == "statistical":
        two = second_lobe(best)
        if two is not None:  # one lobe leaves structured residuals around the mirror direction: try two
            add(two)
            if fitted(two).converged and fitted(two).unexplained < best.unexplained:
                best = fitted(two)
        threshold = best.unexplained + tolerance
        good = lambda r: r.converged and r.unexplained <= threshold  # noqa: E731
    else:
        good = _visually_adequate
        if not any(good(fitted(f)) for f in preset_forms):
            lowest = min((fitted(f) for f in preset_forms), key=_mean)
            two = second_lobe(lowest) or _two_lobe(lowest)
            better = [_with_diffuse(f, d) for f in (lowest.components or lowest.model, two) if f for d in diffuse]
            extra = [form for form in (better[:len(diffuse)] + [two] + better[len(diffuse):]) if form] + [
                make_model(p).components_form for p in FALLBACK_PRESETS]
            for form in extra:
                add(form)
            if not any(good(fitted(f)) for f in extra):
                tried = [f for f in forms if f in fits]
                closest = sorted(tried, key=lambda f: (_mean(fits[f]), _cost_key(f, costs)))[:VISUAL_REFITS]
                richest = max(extra, key=lambda f: (len(make_model(f).param_names), -_mean(fits[f])))
                closest += [richest] if richest not in closest and fits[richest].converged else []
                for form in closest:
                    _fit_for_what_shows(data, form, fits, rescued, scene, reference_floor)
                adequate = [f for f in closest if _visually_adequate(fits[f])]
                selected = (min(adequate, key=lambda f: _cost_key(f, costs)) if adequate else
                            _lowest_mean(closest, fits, costs))
                r = fits[selected]
                how = " (fitted by the visual objective)" if r.residual == "visual" else ""
                verdict = (f"visually adequate once fitted for what shows: {selected}{how}, the closest by likelihood"
                           if _visually_adequate(r) else
                           "no candidate is visually adequate on this scene: the closest (the lowest weighted mean "
                           f"ΔE_ITP, {_mean(r):.3g}), " + selected + how +
                           (f", misses {r.visual.where}" if r.visual is not None else " has no visual verdict") +
                           "; a richer model (a measured BRDF, or more lobes) is needed to hide the misfit")
        best = min((r for r in fits.values()), key=_mean)
    order = sorted(forms, key=lambda f: _cost_key(f, costs))
    if selected is None:
        selected = next((f for f in order if good(fitted(f))), None)
        if selected is None:  # the statistical bar is met by its best at least; only a failed fit leaves none
            selected = best.components or best.model
        r = fits[selected]
        verdict = ("visually adequate in every region (" + ", ".join(
                       f"{k} p95 {v['p95']:.3g} <= {v['threshold']:.3g}" for k, v in r.visual.regions.items()) +
                   "), the cheapest that is" if criterion == "visual" else
                   f"unexplained {r.unexplained:.4g} <= {threshold:.4g} (best {best.unexplained:.4g} [{best.model}] + "
                   f"tolerance {tolerance:g}), the cheapest that is")
    for form in list(fits):  # every fitted candidate's row shows its visual verdict, whichever the criterion
        fitted(form)
    rows = [_row(form, fits.get(form), form == selected, good, costs, selected, criterion, threshold, rescued.get(form))
            for form in order]
    fits[selected] = with_energy(fits[selected])
    return Selection(selected, criterion, tolerance, scene, threshold, best, tuple(rows), fits, verdict)


def _fit_for_what_shows(data, form: str, fits: dict, rescued: dict, scene, floor) -> None:
    """The ladder's last rung: the closest candidate refitted by the visual objective (brdffit._judge._visual_fit),
    kept when its mean ΔE_ITP is lower, against the same noise floor."""
    likelihood = fits[form]
    if not likelihood.converged:
        return
    visual = with_visual(data, refit_visually(data, likelihood, scene), scene, floor=floor)
    if visual.converged and _mean(visual) < _mean(likelihood):
        fits[form] = visual
        rescued[form] = (f"fitted for what shows: the visual objective from the likelihood optimum, mean ΔE_ITP "
                         f"{_mean(likelihood):.3g} -> {_mean(visual):.3g}")


def _with_diffuse(form: str, diffuse: str) -> str | None:
    """``form`` with the ``diffuse`` term in place of Lambert (a better diffuse, the ladder's next rung: real paints
    darken towards grazing light and view); None without a Lambert term."""
    m = make_model(form)
    if m.diffuse is None or m.diffuse.name != "lambert":
        return None
    return "+".join([diffuse] + [c.name for c in m.components if c is not m.diffuse])


def _two_lobe(r: FitResult) -> str | None:
    m = make_model(r.components or r.model)
    if len(m.lobes) != 1:
        return None
    return m.components_form + "+" + "+".join(c.name for c in m.lobes[0].components)


def _row(form, r, chosen, good, costs, selected, criterion, threshold, rescued=None) -> dict:
    row = {"model": form, "cost_flops_per_sample": costs[form], "n_params": len(make_model(form).param_names),
           "unexplained": None if r is None else r.unexplained, "rmse_rel": None if r is None else r.rmse_rel,
           "converged": None if r is None else r.converged, "adequate": None if r is None else r.adequate,
           "p95_delta_e": None if r is None or r.visual is None else r.visual.delta_e["p95"],
           "mean_delta_e": None if r is None or r.visual is None else r.visual.delta_e["mean"],
           "regions": None if r is None or r.visual is None else {
               k: {"p95": v["p95"], "threshold": v["threshold"], "adequate": v["adequate"]}
               for k, v in r.visual.regions.items()},
           "visually_adequate": None if r is None or r.visual is None else r.visual.adequate,
           "refit": rescued}
    measure = ("" if r is None else f"p95 ΔE_ITP {_p95(r):.3g}, mean {_mean(r):.3g}" if criterion == "visual"
               else f"unexplained {r.unexplained:.4g}")
    if rescued:
        measure += f" ({rescued})"
    if chosen:
        row.update(status="selected", reason=measure)
    elif r is not None and not good(r):
        why = f"did not converge ({r.message})" if not r.converged else (
            f"{measure}; visible {r.visual.where}" if criterion == "visual" and r.visual is not None
            else f"{measure} > {threshold:.4g}" if threshold is not None else measure)
        row.update(status="not good enough", reason=why)
    else:
        ratio = f"{costs[form] / costs[selected]:.2g}x the operations of {selected}"
        row.update(status="not needed" if r is not None else "not evaluated",
                   reason=(f"{measure}; " if measure else "") + ratio)
    return row
