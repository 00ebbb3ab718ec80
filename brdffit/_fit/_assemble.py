"""A solve's result as a FitResult: the estimates, their textbook covariance from the Jacobian, the cluster sandwich's
pieces (brdffit._fit._sandwich), the goodness-of-fit numbers and the solver's message in words. No judgment: which
errors are stated, and whether the model describes the data, are decided above (brdffit._judge)."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._data._channels import base_name
from .._data._measurements import Measurements
from ._noise import floor_scale
from ._objective import N_WORKING_MAX, Spec, _transforms
from ._residuals import LOG_KINDS
from ._results import FitResult, ParameterEstimate
from ._sandwich import Uncertainty, clusters_of, cr2_covariance, cr3_steps, jackknife_covariance, t_quantile_975
from ._solve import AGREE_RTOL, REFINE_STEPS, RESULT_NAMES, Solution
from ._stacked import TSQR_ROWS as TSQR_ROWS
from ._stacked import Sandwich, _triangular_factor, stacked_sandwiches
from ._transforms import Transform

_RESULT_MESSAGES = {
    "max_steps_reached": "the step limit was reached; raise max_steps or fix a parameter the data do not determine",
    "nonlinear_max_steps_reached": "the step limit was reached; raise max_steps or fix a parameter the data do not determine",
    "nonlinear_divergence": "the solver diverged; try --residual log or fix n",
    "nonfinite": "non-finite residuals appeared; check the data for zeros with the log residual, or fix n",
    "singular": "a singular linear system; a parameter is not determined: fix it with --fix",
    "nonfinite_input": "non-finite input; check the data",
}
CHI2_DOF_WARNING = 2.0  # with sigma given, a reduced chi^2 above this means the fit does not describe the data
POORLY_DETERMINED = 0.2  # stderr above this fraction of the value's distance from its lower bound
# for the amplitudes (kd, ks): stderr above half the value, i.e. the 95 % interval reaches zero (a spectral fit's
# dim channels have kd 0.01 +- 0.003: measured, not undetermined)
POORLY_DETERMINED_AMPLITUDE = 0.5

RELATIVE_RANGE = 1e4  # a relative RMSE means something for positive data within four decades (no exact zeros)


def _covariance(jac: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance from J by SVD (pseudo-inverse); also the singular values (for identifiability)."""
    if jac.shape[1] == 0:
        return np.zeros((0, 0)), np.zeros(0)
    # the SVD of R from J = QR: the same s and V, without computing U (for a tall J, the most of the work)
    r = _triangular_factor(jac) if jac.shape[0] > 2 * jac.shape[1] else jac
    _, s, vt = np.linalg.svd(r, full_matrices=False)
    tiny = s > s[0] * 1e-12 if s.size and s[0] > 0 else np.zeros_like(s, dtype=bool)
    inv = np.where(tiny, 1.0 / np.where(tiny, s, 1.0) ** 2, np.inf)
    with np.errstate(invalid="ignore"):
        cov = (vt.T * np.where(np.isfinite(inv), inv, 0.0)) @ vt * scale
        # directions with no information: infinite variance on the parameters they touch
        undetermined = (np.abs(vt[~tiny]) > 1e-6).any(axis=0) if (~tiny).any() else np.zeros(jac.shape[1], bool)
    cov[undetermined, :] = np.inf
    cov[:, undetermined] = np.inf
    return cov, s


def _scale_of(value: float, tr: Transform) -> float:
    """How far the value is from 'nothing': its distance from a finite lower bound (n - 1, c3, kd), else |value|."""
    return max(value - tr.lower if math.isfinite(tr.lower) else abs(value), 1e-300)


def _describe_code(code: int) -> str:
    name = RESULT_NAMES[code] if 0 <= code < len(RESULT_NAMES) else str(code)
    return _RESULT_MESSAGES.get(name, f"optimistix reported {name!r}")


@dataclasses.dataclass(frozen=True)
class _Layout:
    """What ``_result`` reads of a Spec, computed once per fit (in a batch of 200-sample problems, the Spec's and
    Model's computed properties, read per problem, were 45 % of the host's work after the solve)."""

    free_names: tuple[str, ...]
    all_names: tuple[str, ...]
    linear_names: frozenset[str]
    transforms: Mapping[str, Transform]
    kind: str
    quantity: str
    nonlinear: bool
    last_nonlinear: str  # the base name of the last nonlinear parameter (its ranges pick the starts)
    refine: int
    model_name: str
    components: str
    channels: tuple[str, ...]  # the labels of a joint fit, () for a plain one


@functools.lru_cache(maxsize=64)
def _layout(spec: Spec) -> _Layout:
    return _Layout(
        spec.free_names, spec.all_names, frozenset(e for nm, _, _ in spec.linear for e in spec.channels.names_of(nm)),
        _transforms(spec), spec.kind, spec.quantity, bool(spec.nonlinear),
        base_name(spec.nonlinear[-1][0]) if spec.nonlinear else "", spec.refine, spec.model.name,
        spec.model.components_form, spec.channels.labels if spec.channels.joint else ())


def unexplained_fraction(m: Measurements, quantity: str, f: np.ndarray) -> float:
    """rms(y - f) / rms(y) in the instrument's own units (its noise floor is constant there): the fraction of the
    measured signal a fit with predictions ``f`` leaves (predicting 0: 1)."""
    y = m.values_of(quantity)
    detector = floor_scale(m, quantity)
    signal = float(np.sqrt(np.mean((y / detector) ** 2)))
    return float(np.sqrt(np.mean(((y - f) / detector) ** 2))) / signal if signal else math.inf


def _covariance_scale(m: Measurements, raw: Solution, lay: _Layout) -> float:
    """What multiplies (J^T J)^-1: 1 with sigma, else the residuals' own variance."""
    if m.sigma is not None and lay.kind == "absolute":
        return 1.0
    r, dof = raw.residual[:len(m)], len(m) - len(lay.free_names)
    return float(np.sum(r * r)) / dof if dof > 0 else math.inf


def _results(spec: Spec, ms: Sequence[Measurements], raws: Sequence[Solution], fixed: Mapping[str, float],
             n_starts: int, lay: _Layout, uncertainty: str = "sandwich") -> list[FitResult]:
    """:func:`_result` of every problem, their covariances stacked where they can be (brdffit._fit._stacked)."""
    pre: list[Sandwich | None] = [None] * len(ms)
    if uncertainty != "model" and len(ms) > 1:
        pre = stacked_sandwiches([raw.jacobian for raw in raws], [raw.residual for raw in raws],
                                 [len(x) for x in ms], [_covariance_scale(x, raw, lay) for x, raw in zip(ms, raws)],
                                 [clusters_of(x) for x in ms])
    return [_result(spec, x, raw, fixed, n_starts, lay, uncertainty, p) for x, raw, p in zip(ms, raws, pre)]


def _result(spec: Spec, m: Measurements, raw: Solution, fixed: Mapping[str, float], n_starts: int,
            lay: _Layout, uncertainty: str = "sandwich", pre: Sandwich | None = None) -> FitResult:
    """The FitResult of one problem; ``lay`` is ``_layout(spec)``, taken once per batch (not a hash per problem);
    ``pre``: its covariances, computed with the batch's (:func:`_results`)."""
    names = lay.free_names
    n = len(m)
    r = raw.residual[:n]  # padding sits after the real samples
    jac = raw.jacobian[:n]
    estimate = raw.estimate
    rss = float(np.sum(r * r))
    k = len(names)
    dof = n - k
    has_sigma = m.sigma is not None and lay.kind == "absolute"
    if pre is not None:
        cov, singular_values = pre.cov, pre.singular_values
    else:
        cov, singular_values = _covariance(jac, _covariance_scale(m, raw, lay))
    transforms = lay.transforms
    t = t_quantile_975(dof) if not has_sigma else 1.959963984540054
    notes: list[str] = []
    estimates: dict[str, ParameterEstimate] = {}
    linear_names = lay.linear_names
    finite = bool(np.all(np.isfinite(estimate))) and math.isfinite(rss)
    for name in lay.all_names:
        if name in fixed:
            estimates[name] = ParameterEstimate(float(fixed[name]), None, None, fixed=True)
            continue
        i = names.index(name)
        value = float(estimate[i])
        var = float(cov[i, i]) if cov.size else math.nan
        se = math.sqrt(var) if math.isfinite(var) and var >= 0 else None
        tr = transforms[name]
        side = tr.at_bound(value)
        note = None
        ci = None
        if se is not None:
            ci = (max(value - t * se, tr.lower), min(value + t * se, tr.upper))
        if side is not None:
            bound = tr.lower if side == "lower" else tr.upper
            note = f"{name} sits at its {side} bound {bound:g}: the interval is one-sided"
            if base_name(name) == "n" and side == "upper" and bound == N_WORKING_MAX:
                note += (" (brdffit's working maximum for n: beyond it F0 > 0.9996). The data only bound n from below, "
                         "as for a metal, whose F is nearly 1; grazing-angle samples would constrain it")
            notes.append(note)
        elif se is None or se > (POORLY_DETERMINED_AMPLITUDE if name in linear_names else
                                  POORLY_DETERMINED) * _scale_of(value, tr):
            what = "undetermined" if se is None else f"poorly determined (stderr {se:.3g} on {value:.4g})"
            note = f"{name} is {what} by these data"
            if base_name(name) == "n" and value > 10:
                note += ": for a metal F is nearly 1 except at grazing angles, so only a lower bound is meaningful; " \
                        "grazing-angle samples (theta above 80 degrees) would constrain it"
            notes.append(note)
        estimates[name] = ParameterEstimate(value, se, ci, note=note)
    textbook = {k: e.stderr for k, e in estimates.items() if not e.fixed}
    if uncertainty == "model":
        robust_se, cl = {}, None
    else:  # the sandwich's covariance; resampling methods replace it after their refits (brdffit._judge._resample)
        cl = clusters_of(m)
        determined = np.isfinite(np.diag(cov)) if cov.size else np.zeros(0, bool)
        se_of = lambda c: {k: (math.sqrt(c[i, i]) if math.isfinite(c[i, i]) else None) for i, k in enumerate(names)}
        steps = leverage = None
        step_names, blind = (), ()
        if pre is not None:
            steps, leverage, step_names = pre.steps, pre.leverage, names
            robust_se = se_of(pre.robust)
        elif determined.any() and cl.count >= 2:
            steps, leverage, idx, blind_mask = cr3_steps(jac, r, cl, determined)
            step_names = tuple(names[i] for i in idx)
            blind = tuple(nm for nm, b in zip(step_names, blind_mask) if b)
            robust_se = se_of(jackknife_covariance(steps, idx, blind_mask, len(names)))
        else:
            robust_se = dict.fromkeys(names)
        unbiased_se = se_of(pre.cr2 if pre is not None else cr2_covariance(jac, r, cl, determined))
    unc = Uncertainty("model" if cl is None else "sandwich", 0 if cl is None else cl.count,
                      "" if cl is None else cl.by, textbook, robust_se, dof=0 if cl is None else cl.count - 1,
                      textbook_t=t, unbiased={} if cl is None else unbiased_se,
                      **({} if cl is None else dict(steps=steps, leverage=leverage, step_names=step_names, blind=blind)))
    if has_sigma and dof > 0 and rss / dof > CHI2_DOF_WARNING:
        notes.append(f"chi^2/dof = {rss / dof:.3g}: the model does not describe the data within their sigma "
                     "(a missing component, outliers, or sigma underestimated); the stated uncertainties are too small")
    code = int(raw.code)
    converged = finite and code == 0
    if not finite:
        message = "the fit produced non-finite values; check the data (zeros with the log residual?) or fix n"
    elif code != 0:
        message = _describe_code(code)
        y_all = m.values_of(lay.quantity)
        if lay.kind in LOG_KINDS and np.any(y_all <= 0):
            message += (f" ({int(np.sum(y_all <= 0))} values are zero or negative: a logarithmic residual magnifies "
                        "the noise at the floor; the default residual (floor-proportional) or e2 handles them)")
    else:
        message = f"converged in {int(raw.steps)} steps"
        if lay.nonlinear:
            message += (f"; {int(raw.search.agree)} of {min(lay.refine, n_starts)} starts (the best of {n_starts} grid "
                        f"points in each range of {lay.last_nonlinear}) ended their {REFINE_STEPS}-step search "
                        f"within {AGREE_RTOL:.1%} of the best cost")
            if int(raw.search.search_stride) > 1:
                message += f" in the search on a 1-in-{int(raw.search.search_stride)} subsample"
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.sqrt(np.diag(cov))
        corr = cov / np.outer(sd, sd)
    y = m.values_of(lay.quantity)
    diff = y - raw.fitted[:n]
    rmse = float(np.sqrt(np.mean(diff**2)))
    unexplained = unexplained_fraction(m, lay.quantity, raw.fitted[:n])
    rmse_rel = float(np.sqrt(np.mean((diff / np.where(y != 0, y, 1.0)) ** 2)))
    if has_sigma:
        aic, bic = rss + 2 * k, rss + k * math.log(n)
    else:
        aic = n * math.log(max(rss, 1e-300) / n) + 2 * k
        bic = n * math.log(max(rss, 1e-300) / n) + k * math.log(n)
    return FitResult(
        model=lay.model_name, method="lsq", converged=converged, message=message, estimates=estimates,
        n_samples=n, residual=lay.kind, rmse=rmse, rmse_rel=rmse_rel, unexplained=unexplained, cost=0.5 * rss,
        aic=aic, bic=bic, relative_meaningful=bool(np.all(y > 0) and y.max() <= RELATIVE_RANGE * y.min()),
        chi2_dof=(rss / dof if has_sigma and dof > 0 else None),
        correlation=corr, correlation_names=names, warnings=tuple(notes), quantity=lay.quantity,
        source=m.source, channels=lay.channels, components=lay.components,
        singular_values=tuple(singular_values.tolist()), n_starts=n_starts,
        steps=int(raw.steps), continuation=raw.continuation, fixed=dict(fixed), metadata=dict(m.metadata),
        uncertainty=unc, fitted=(m, {k: e.value for k, e in estimates.items()}, _read_only(raw.fitted[:n])),
    )


def _read_only(values) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out
