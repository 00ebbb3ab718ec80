"""Which error bars are stated: the robust ones (brdffit._fit._sandwich) unless the model describes the data and
they are within chance of the textbook ones (docs/conventions.md §5b); and the posterior's curvature adjustment
that carries them into MCMC."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from .._fit._sandwich import _Z975, Uncertainty, chance_inflation, t_quantile_975
from .._fit._sandwich import METHODS as METHODS


def stated(value: float, text_se: float | None, text_t: float, rob_se: float | None, dof: int,
           bounds: tuple[float, float]) -> tuple[float | None, tuple[float, float] | None]:
    """The stated (stderr, ci95) when the robust errors apply: never below the textbook ones, the half-width the
    larger of the textbook's and the robust one's with t at ``dof``, clipped to the parameter's bounds."""
    if text_se is None:
        return None, None
    if rob_se is None or not math.isfinite(rob_se):
        return None, None
    se = max(text_se, rob_se)
    half = max(text_t * text_se, t_quantile_975(dof) * rob_se)
    return se, (max(value - half, bounds[0]), min(value + half, bounds[1]))


def decide(u: Uncertainty, adequate: bool | None) -> Uncertainty:
    """Whether the robust errors are the stated ones. They are, unless the model describes the data *and* no
    parameter's robust variance exceeds the textbook one by more than chance allows with these few clusters
    (a correct model's robust variance over G clusters scatters like chi^2_{G-1}/(G-1) about the textbook one;
    stating it then would widen honest error bars by noise)."""
    if u.method == "model":
        return dataclasses.replace(u, applied=False, reason="the textbook errors are stated (uncertainty='model')")
    if u.clusters < 2:
        return dataclasses.replace(u, applied=False, reason=f"{u.clusters} cluster: no robust estimate; the textbook "
                                   "errors are stated and assume the model describes the data")
    tested = u.unbiased or u.robust
    ratios = [(tested[k] / t) ** 2 for k, t in u.textbook.items()
              if t is not None and t > 0 and tested.get(k) is not None and math.isfinite(tested[k])]
    worst = max(ratios, default=1.0)
    if any(v is None for k, v in tested.items() if u.textbook.get(k) is not None):
        worst = math.inf
    bound = chance_inflation(u.dof)
    if adequate is True and worst <= bound:
        return dataclasses.replace(u, applied=False, reason=(
            f"the model describes the data and the robust variances are within the chance spread of {u.clusters} "
            f"clusters (ratio at most {worst:.3g} <= {bound:.3g}): the textbook errors are stated"))
    why = ("the model does not describe the data" if adequate is False else
           "the fit was not judged" if adequate is None else
           f"the clusters scatter more than the noise allows (variance ratio {worst:.3g} > {bound:.3g})")
    return dataclasses.replace(u, applied=True, reason=f"{why}, so the robust errors are stated")


def apply(estimates: Mapping[str, Any], u: Uncertainty, bounds: Mapping[str, tuple[float, float]]):
    """The estimates with the stated errors of ``u`` (unchanged when ``u`` is not applied)."""
    if not u.applied:
        return dict(estimates)
    out = {}
    for k, e in estimates.items():
        if e.fixed or e.stderr is None:
            out[k] = e
            continue
        se, ci = stated(e.value, e.stderr, u.textbook_t, u.robust.get(k), u.dof, bounds[k])
        note = e.note
        if se is None and note is None:
            note = f"{k} is undetermined once the misfit is counted: one cluster alone determines it"
        out[k] = dataclasses.replace(e, stderr=se, ci95=ci, note=note)
    return out


def posterior_stretch(lsq, names, anchor=None) -> tuple[dict[str, float], dict[str, Any]]:
    """How much wider than the likelihood's the posterior of each parameter must be, and what the JSON says.

    When the least-squares fit states robust errors (the model does not describe the data), MCMC evaluates the
    likelihood at theta_hat + (theta - theta_hat) / s in sampling space, s = the stated 95 % half-width over the
    textbook one (1.96 textbook errors): the curvature adjustment of Ribatet, Cooley & Davison (2012, Statistica
    Sinica 22, 813-845; Pauli, Racugno & Ventura 2011, Statistica Sinica 21, 149-164) with a diagonal
    adjustment matrix, so that each parameter's posterior interval has the robust width near the optimum while
    keeping the likelihood's correlations and shape. When the model describes the data, s = 1: the plain posterior.
    ``anchor``: the least-squares fit of the MCMC's own likelihood, whose textbook errors are the likelihood's width
    (default ``lsq``); the target is ``lsq``'s stated interval."""
    u = lsq.uncertainty
    if u is None or not u.applied:
        return {}, {"kind": "none", "reason": "the least-squares errors are the textbook ones"
                    + ("" if u is None else f" ({u.reason})")}
    own = (anchor or lsq).uncertainty
    stretch = {}
    for k in names:
        t, rob, width = u.textbook.get(k), u.robust.get(k), None if own is None else own.textbook.get(k)
        if t is None or rob is None or width is None or not (
                t > 0 and width > 0 and math.isfinite(t) and math.isfinite(rob) and math.isfinite(width)):
            continue
        stretch[k] = max(1.0, max(u.textbook_t * t, t_quantile_975(u.dof) * rob) / (_Z975 * width))
    return stretch, {"kind": "curvature adjustment (Ribatet et al. 2012), diagonal", "stretch": stretch,
                     "reason": f"{u.reason}; the likelihood is evaluated at theta_hat + (theta - theta_hat) / s per "
                               "parameter, so that the posterior intervals have the robust width"}
