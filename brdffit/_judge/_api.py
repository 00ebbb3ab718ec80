"""``fit``: one entry for both methods, above least squares and MCMC (neither imports the other)."""

from __future__ import annotations

import math

from .._data._measurements import Measurements
from .._data._scene import Scene
from .._fit._results import Deferred, FitResult
from .._models._energy import energy
from .._models._model import Model
from .._models._names import model as make_model
from ._lsq import fit_many
from ._mcmc import fit_mcmc
from ._visual import visual_verdict
from ._visual_fit import OBJECTIVES, refit_visually

METHODS = {"lsq": lambda m, model, **o: fit_many([m], model, **o)[0], "mcmc": fit_mcmc}


def fit(
    measurements: Measurements,
    model: str | Model,
    method: str = "lsq",
    **options,
) -> FitResult:
    """Fit one measurement set. ``method``: 'lsq' (:func:`brdffit.fit_many`) or 'mcmc' (:func:`brdffit.fit_mcmc`).

    Options for 'lsq': residual (brdffit._fit._residuals.KINDS; default 'absolute' when the data have
    sigma, else the 'floor-proportional' noise model), fixed {name: value}, bounds {name: (lo, hi)},
    cosine_weight, max_steps, rtol, refine, dtype, per_channel, throw.

    ``scene`` (a :class:`brdffit.Scene`): fit only the directions the scene shows, and judge the visual
    verdict (``result.visual``, ΔE_ITP) with its weights; without it, over the whole measured hemisphere.

    ``visual`` (default True): judge the visual verdict, when ``result.visual`` is first read (the command line,
    the JSON and the reports read it); ``select`` judges its candidates itself, against one floor.

    ``objective`` (docs/conventions.md section 5e): 'likelihood' (the default) or 'visual', the likelihood fit
    refitted to minimise the scene-weighted squared ΔE_ITP components (brdffit._judge._visual_fit), with the
    cluster-robust sandwich of that estimator as its errors; its visual verdict meets the likelihood fit's bar.

    ``check_energy`` (default True): the fitted model's directional albedo over theta_i (``result.energy``, made
    when first read); a fit that reflects more than it receives anywhere says so in its warnings.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose 'lsq' or 'mcmc'")
    check = options.pop("check_energy", True)
    judge_visually = options.pop("visual", True)
    scene = options.pop("scene", None)
    objective = options.pop("objective", "likelihood")
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; choose one of: {', '.join(OBJECTIVES)}")
    if objective == "visual" and method != "lsq":
        raise ValueError("objective 'visual' is a least-squares fit: use method 'lsq'")
    if scene is not None:
        measurements = in_scene(measurements, scene)
    r = METHODS[method](measurements, model, **options)
    if objective == "visual":
        likelihood = with_visual(measurements, r, scene)
        r = refit_visually(measurements, likelihood, scene)
        r = with_energy(r) if check else r
        floor = None if likelihood.visual is None else likelihood.visual.noise_floor
        return with_visual(measurements, r, scene, floor=floor) if judge_visually else r
    r = with_energy(r) if check else r
    return with_visual(measurements, r, scene) if judge_visually else r


def in_scene(m: Measurements, scene: Scene) -> Measurements:
    """The samples of ``m`` that ``scene`` shows; an error naming the file when there are fewer than 8."""
    inside = scene.contains(m)
    if int(inside.sum()) < 8:
        raise ValueError(f"{m.source}: only {int(inside.sum())} samples lie in the scene ({scene.name}); need at least 8")
    return m if inside.all() else m.select(inside)


def with_visual(m: Measurements, r: FitResult, scene: Scene | None = None, floor: dict | None = None) -> FitResult:
    """``r`` with its visual verdict on ``m`` within ``scene`` (brdffit._judge._visual; ``floor``: a noise floor to
    judge it against, e.g. the best candidate's, instead of its own), judged when ``visual`` is first read."""
    return r.replace(visual=Deferred(lambda: visual_verdict(m, r, scene, floor=floor)))


def with_energy(r: FitResult) -> FitResult:
    """``r`` with its albedo over theta_i, made when ``energy`` (or ``warnings``, which then carry a warning when it
    exceeds 1) is first read; not for a fit that has no finite answer."""
    if not all(math.isfinite(v) for v in r.params.values()):
        return r
    per = {c: r.channel_params(c) for c in r.channels} if r.channels else {"": r.params}
    return r.replace(energy=Deferred(lambda: energy(make_model(r.components or r.model), per)))
