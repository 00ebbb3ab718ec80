"""Least-squares fits with optimistix: multi-start variable projection (brdffit._fit._solve), honest
uncertainties from the Jacobian, the default noise model's passes, batches (brdffit._fit._batch).

For the 'absolute', 'relative', 'e1', 'ngan' and noise-model residuals the projected optimum is the
optimum; the log residuals are not linear in kd, ks, so a joint Levenberg-Marquardt polish over all
parameters follows.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from collections.abc import Mapping, Sequence

import jax.numpy as jnp
import numpy as np

from .._data._channels import DEFAULT_PER_CHANNEL, base_name
from .._data._measurements import Measurements
from .._models._family import Family
from .._models._model import Model
from .._models._model import model as make_model
from ._adequacy import judge
from ._batch import _run_batch, batch_width, default_chunk_size, in_groups, usable_workers
from ._family import route
from ._noise import floor_scale
from ._objective import N_WORKING_MAX, Spec, _make_spec, _transforms, channels_of
from ._problem import common_quantity
from ._residuals import LOG_KINDS, NOISE_MODEL, check_kind, default_kind
from ._results import FitError, FitResult, ParameterEstimate
from ._solve import AGREE_RTOL, REFINE_STEPS, RESULT_NAMES, Solution, _start_grid
from ._stacked import TSQR_ROWS as TSQR_ROWS
from ._stacked import Sandwich, _triangular_factor, stacked_sandwiches
from ._transforms import Transform
from ._uncertainty import METHODS as UNCERTAINTY_METHODS
from ._uncertainty import (
    Uncertainty,
    apply,
    clusters_of,
    cr2_covariance,
    cr3_steps,
    decide,
    jackknife_covariance,
    t_quantile_975,
)

MAX_STEPS = 200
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

SEARCHES = ("grid", "quick", "thorough")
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
    else:  # the sandwich's covariance; resampling methods replace it after their refits (brdffit._fit._resample)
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
        uncertainty=unc,
    )


def settle(r: FitResult, lay: _Layout) -> FitResult:
    """``r`` (judged) with its stated errors: the robust ones unless the model describes the data and they are
    within chance of the textbook ones (brdffit._fit._uncertainty.decide)."""
    if r.uncertainty is None:
        return r
    u = decide(r.uncertainty, r.adequate)
    bounds = {k: (tr.lower, tr.upper) for k, tr in lay.transforms.items()}
    return r.replace(uncertainty=u, estimates=apply(r.estimates, u, bounds))


# --- public API -----------------------------------------------------------------------------


def _parse_options(model, residual, fixed, bounds, ms: Sequence[Measurements]):
    m = make_model(model)
    has_sigma = all(x.sigma is not None for x in ms)
    kind = check_kind(residual) if residual is not None else default_kind(has_sigma)
    return m, kind, dict(fixed or {}), dict(bounds or {})


def fit_many(
    measurements: Sequence[Measurements],
    model: str | Model,
    *,
    residual: str | None = None,
    fixed: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    cosine_weight: bool = False,
    max_steps: int = MAX_STEPS,
    rtol: float = 1e-10,
    refine: int = 3,
    chunk_size: int | None = None,
    dtype=jnp.float64,
    per_channel: Sequence[str] = DEFAULT_PER_CHANNEL,
    throw: bool = False,
    progress=None,
    family: Family | None = None,
    uncertainty: str = "sandwich",
    n_boot: int = 200,
    seed: int = 0,
    exact_refits: bool | None = None,
    search: str = "grid",
    workers: int = 1,
) -> list[FitResult]:
    """Fit ``model`` to each of many measurement sets in one vmapped, sharded solve.

    Problems may have different sample counts (they are padded with zero
    weight). ``refine`` is how many starts Levenberg-Marquardt runs from: the best
    grid point in each of that many ranges of the last nonlinear parameter (n when
    fitted); 3 (the default) guards against a start in the wrong basin, at the
    cost of two more short runs on the search subsample.
    ``chunk_size`` (default: 64 problems on a CPU, 256 on an accelerator) bounds memory and the steps that a
    chunk's problems wait for its slowest; each chunk's batch axis is split over all JAX
    devices. ``workers`` threads (default 1; across several devices always 1) solve groups of whole chunks at
    once, one group's host work beside another's solve: faster on a CPU, the same results, but not proven free
    of deadlock in XLA's CPU runtime (:func:`brdffit._fit._batch.usable_workers`).
    Returns one FitResult per problem, in order.

    Data with several channels (a ``channel`` column: R, G, B or wavelengths)
    are fitted jointly: the parameters in ``per_channel`` (kd and ks by default;
    add 'n' for spectral data) get one value per channel, named 'kd[R]', the
    rest (roughness) are shared (brdffit._channels).

    ``uncertainty`` (docs/conventions.md §5b): 'sandwich' (the default), the cluster-robust CR3 covariance
    over the incidence directions, stated unless the model describes the data and it is within chance of the
    textbook one; 'jackknife' (delete one cluster) or 'bootstrap' (``n_boot`` resamples of the clusters, ``seed``),
    the refits of every problem run as one more batch; 'model', the textbook (Jacobian) errors alone. The
    textbook and robust errors and their ratio are in ``result.uncertainty`` whichever is stated.
    ``exact_refits``: refit the sandwich's influential clusters exactly, by the same default path (default: for
    a fit of one problem; a batch of many, and compare and select, which rank candidates by their residuals,
    state the linearised CR3 and say so).

    ``search`` (docs/conventions.md §5d): 'grid' (the default: the grid of starts, ``refine`` short runs, the
    best continued); 'quick', one start (the grid's best point: ``refine=1``), for batches where speed matters
    more than a rare missed basin; 'thorough', the default search and then every grid point (at most 64)
    continued to its own optimum in one more batch: ``result.basins`` lists every basin within 5 % of the best
    cost, with its parameters and its cost against the fit's (brdffit._fit._basins), and the summary says so.

    ``family`` (a :class:`brdffit.Family`, e.g. from :func:`brdffit.family_of`): solve in the family's
    compiled program, which every member shares: fitting several members (``select`` does) compiles once,
    each fit costs the whole family's evaluation. The result is the model's own.
    """
    ms = list(measurements)
    if not ms:
        return []
    m, kind, fixed, bounds = _parse_options(model, residual, fixed, bounds, ms)
    if uncertainty not in UNCERTAINTY_METHODS:
        raise ValueError(f"unknown uncertainty {uncertainty!r}; choose one of: {', '.join(UNCERTAINTY_METHODS)}")
    if search not in SEARCHES:
        raise ValueError(f"unknown search {search!r}; choose one of: {', '.join(SEARCHES)}")
    if search == "quick":
        refine = 1
    if chunk_size is None:
        chunk_size = default_chunk_size()
    if uncertainty == "bootstrap" and n_boot < 2:
        raise ValueError(f"n_boot = {n_boot}: the bootstrap needs at least 2 resamples (200 is the default)")
    if dtype in ("float32", np.float32):
        dtype = jnp.float32
    elif dtype in ("float64", np.float64):
        dtype = jnp.float64
    # the noise model's passes are weighted least squares: 'absolute' with the model's sigma
    spec = _make_spec(m, "absolute" if kind == NOISE_MODEL else kind, common_quantity(ms), fixed, bounds, max_steps,
                      rtol, refine, channels_of(ms, per_channel))
    grid, groups = _start_grid(spec)  # cached: building it costs more than a small fit
    via = None if family is None else route(spec, family, fixed, channels_of(ms, per_channel))
    method = "model" if uncertainty == "model" else "sandwich"
    layout = _layout(spec)
    threads = usable_workers(workers)
    if progress is not None and threads > 1:
        progress = _serialised(progress)
    width = batch_width(len(ms), chunk_size)

    def solve(part: list[Measurements]) -> list[FitResult]:
        if kind == NOISE_MODEL:
            from ._noise_passes import noise_model_fits

            return noise_model_fits(spec, part, fixed, cosine_weight, width, dtype, grid, groups, progress, via,
                                    method)
        raws = _run_batch(spec, part, fixed, cosine_weight, width, dtype, grid, groups, progress, via)
        fits = _results(spec, part, raws, fixed, len(grid), layout, method)
        return [judge(x, r, raw.fitted[:len(x)]) for x, r, raw in zip(part, fits, raws)]

    results = in_groups(solve, ms, width, threads)
    results = [settle(r, layout) for r in results]
    refit = functools.partial(fit_many, model=m, residual=residual, fixed=fixed, bounds=bounds,
                              cosine_weight=cosine_weight, max_steps=max_steps, rtol=rtol, refine=refine,
                              chunk_size=chunk_size, dtype=dtype, per_channel=per_channel, family=family,
                              uncertainty="model", workers=workers)
    if uncertainty == "sandwich" and (len(ms) == 1 if exact_refits is None else exact_refits):
        from ._resample import refit_influential

        results = refit_influential(ms, results, refit, layout)
    elif uncertainty in ("jackknife", "bootstrap"):
        from ._resample import resample

        results = resample(ms, results, refit, uncertainty, n_boot, seed, layout)
    if search == "thorough":
        from ._basins import basins

        results = [r.replace(basins=basins(spec, x, r, fixed, cosine_weight, chunk_size, dtype), search=search)
                   for x, r in zip(ms, results)]
    elif search == "quick":
        results = [r.replace(search=search) for r in results]
    if dtype == jnp.float32:
        results = [_float32_check(r) for r in results]
    if throw:
        failed = [f"{r.source}: {r.message}" for r in results if not r.converged]
        if failed:
            raise FitError("; ".join(failed))
    return results


def _serialised(callback):
    """``callback`` called from one thread at a time (the workers' groups report their progress)."""
    lock = threading.Lock()

    def call(*args):
        with lock:
            return callback(*args)

    return call


def _float32_check(r: FitResult) -> FitResult:
    """A float32 fit says when single precision limits it (stderr below float32 resolution)."""
    eps = float(np.finfo(np.float32).eps)
    # the data's own resolution: the textbook error (a robust one, inflated by the misfit, would hide it)
    textbook = r.uncertainty.textbook if r.uncertainty is not None else {}
    weak = [k for k, e in r.estimates.items() if not e.fixed and textbook.get(k, e.stderr) is not None
            and textbook.get(k, e.stderr) < 30 * eps * abs(e.value)]
    if not weak:
        return r
    msg = (f"float32: the statistical uncertainty of {', '.join(weak)} is below ~30 float32 ulps; "
           "rounding limits this fit — refit in float64 for the last digits")
    return r.replace(warnings=r.warnings + (msg,))
