"""``fit(..., objective='visual')``: a likelihood fit refitted for what shows (docs/conventions.md section 5e).

The likelihood fit is what a scientist wants; a renderer engineer wants the fit that minimises the visible misfit.
This starts at the likelihood fit's optimum (the same model, the same scene) and minimises the scene-weighted
squared ΔE_ITP components (brdffit._fit._visual_objective), with the verdict's own radiance, colour and weights.
The statistical verdict is judged again at the new parameters, and the visual verdict against the likelihood
fit's noise floor, so that the two fits meet the same bar.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .._data._colour import colour_kind, to_xyz
from .._data._measurements import Measurements
from .._data._scene import Scene
from .._fit._assemble import unexplained_fraction
from .._fit._results import FitResult, ParameterEstimate
from .._fit._sandwich import clusters_of, t_quantile_975
from .._fit._visual_objective import VisualProblem, solve_visual, stderr_of
from .._models._names import model as make_model
from ._adequacy import judge
from ._visual import REFERENCE_WHITE, _matrix, directions, radiance_ictcp, scale_of, solid_angle_weights

OBJECTIVES = ("likelihood", "visual")
UNDETERMINED = ("not determined by the visual objective: at a bound, or one of many channels whose colour ΔE sees "
                "(31 wavelengths make 3 colour coordinates: metamers trade their amplitudes)")
_CHANNEL = re.compile(r"\[[^\]]*\]$")


def visual_problem(m: Measurements, r: FitResult, scene: Scene | None = None) -> VisualProblem:
    """The directions of ``m`` that ``scene`` shows, as the visual verdict weighs and colours them."""
    scene = scene or Scene.everything()
    labels = tuple(r.channels) if r.channels else ("",)
    index, geometry = directions(m)
    factor = scale_of(m, r)["factor"]
    to_brdf = 1.0 if m.quantity == "brdf" else 1.0 / m.cos_theta_i
    measured = _matrix(m.value * to_brdf * factor, index, r.channel_index(m), len(geometry), len(labels))
    complete = np.all(np.isfinite(measured), axis=1)
    weight = np.zeros(len(geometry))
    weight[complete] = solid_angle_weights(geometry[complete], scene)
    keep = weight > 0
    cos_dir = np.zeros(len(geometry))
    cos_dir[index] = m.cos_theta_i
    cluster = np.zeros(len(geometry), dtype=np.int64)
    cluster[index] = clusters_of(m).labels(len(m))
    kind = colour_kind(labels) if len(labels) > 1 else None
    return VisualProblem(geometry[keep], radiance_ictcp(measured[keep], labels, cos_dir[keep]), np.sqrt(weight[keep]),
                         REFERENCE_WHITE * math.pi * cos_dir[keep] * factor,
                         None if kind is None else to_xyz(np.eye(len(labels)), labels), cluster[keep])


def refit_visually(m: Measurements, r: FitResult, scene: Scene | None = None) -> FitResult:
    """``r`` (a likelihood fit of ``m``) refitted by the visual objective, with its sandwich errors, its statistical
    verdict at the new parameters and (by the caller) its visual verdict."""
    mod = make_model(r.components or r.model)
    bounds = mod.bounds
    free = [k for k, e in r.estimates.items() if not e.fixed]
    problem = visual_problem(m, r, scene)
    sol = solve_visual(mod, problem, r.params, free, {k: bounds[_CHANNEL.sub("", k)] for k in free},
                       mod.param_names, tuple(r.channels))
    errors = stderr_of(sol)
    t = t_quantile_975(max(sol.clusters - 1, 1))
    estimates = {}
    for name, e in r.estimates.items():
        if e.fixed:
            estimates[name] = e
            continue
        value, se = sol.values[name], errors[name]
        lo, hi = bounds[_CHANNEL.sub("", name)]
        ci = None if se is None else (max(lo, value - t * se), min(hi, value + t * se))
        estimates[name] = ParameterEstimate(value, se, ci, note=None if se is not None else UNDETERMINED)
    out = r.replace(estimates=estimates, converged=sol.converged, residual="visual",
                    message=f"visual objective: {sol.message} (from the likelihood fit's optimum)",
                    cost=sol.cost, aic=math.nan, bic=math.nan, chi2_dof=None, correlation=None, correlation_names=(),
                    steps=sol.steps, uncertainty=None, visual=None, energy=None,
                    warnings=tuple(w for w in r.warnings if "albedo" not in w) + (
                        f"errors: the CR3 sandwich of the visual objective over {sol.clusters} clusters",))
    f = np.asarray(out.predict(m))
    y = m.values_of(r.quantity)
    out = out.replace(rmse=float(np.sqrt(np.mean((y - f) ** 2))), unexplained=unexplained_fraction(m, r.quantity, f))
    return judge(m, out, f)
