"""Least-squares fits, judged: the multi-start solve (brdffit._fit: variable projection, batches, the noise model's
passes) and then its judgments (the verdict, the stated errors, the exact refits of influential clusters, the basins).

For the 'absolute', 'relative', 'e1', 'ngan' and noise-model residuals the projected optimum is the
optimum; the log residuals are not linear in kd, ks, so a joint Levenberg-Marquardt polish over all
parameters follows.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Mapping, Sequence

import jax.numpy as jnp
import numpy as np

from .._data._channels import DEFAULT_PER_CHANNEL
from .._data._measurements import Measurements
from .._fit._assemble import _Layout, _layout, _results
from .._fit._batch import (
    _run_batch,
    batch_width,
    default_chunk_size,
    dispatch_ahead,
    in_groups,
    starts_at,
    usable_workers,
)
from .._fit._family import route
from .._fit._objective import _make_spec, channels_of, sample_directions
from .._fit._problem import common_quantity, padded_length
from .._fit._residuals import NOISE_MODEL, check_kind, default_kind
from .._fit._results import FitError, FitResult
from .._fit._solve import _start_grid
from .._models._family import Family
from .._models._model import Model
from .._models._names import model as make_model
from ._adequacy import judge
from ._noise_passes import noise_model_fits, weighted_by_floor
from ._uncertainty import METHODS as UNCERTAINTY_METHODS
from ._uncertainty import apply, decide

MAX_STEPS = 200
SEARCHES = ("grid", "quick", "thorough")


def settle(r: FitResult, lay: _Layout) -> FitResult:
    """``r`` (judged) with its stated errors: the robust ones unless the model describes the data and they are
    within chance of the textbook ones (brdffit._judge._uncertainty.decide)."""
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
    start: Mapping[str, float] | None = None,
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
    of deadlock in XLA's CPU runtime (:func:`brdffit._fit._batch.usable_workers`). On one thread the groups are
    pipelined: each group's search is dispatched before the group before it is judged, so that the device solves
    while the host judges (with JAX's asynchronous dispatch, the default in Python; the command line turns it off).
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
    cost, with its parameters and its cost against the fit's (brdffit._judge._basins), and the summary says so.

    ``start`` ({name: value}): every problem continues from these values instead of searching (``select`` refits a
    candidate that did not converge from the best candidate's optimum); names the model lacks are ignored, and its
    nonlinear parameters that ``start`` lacks start mid-range.

    ``family`` (a :class:`brdffit.Family`, e.g. from :func:`brdffit.family_of`): solve in the family's
    compiled program, which every member shares: fitting several members (``select`` does) compiles once. The
    result is the model's own.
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

    def solve(part: list[Measurements], ahead: list | None = None, before_judging=None) -> list[FitResult]:
        starts = None if start is None else starts_at(spec, [start] * len(part))
        if kind == NOISE_MODEL:
            return noise_model_fits(spec, part, fixed, cosine_weight, width, dtype, grid, groups, progress, via,
                                    method, starts=starts, ahead=ahead, before_judging=before_judging)
        raws = _run_batch(spec, part, fixed, cosine_weight, width, dtype, grid, groups, progress, via, starts=starts,
                          ahead=ahead)
        if before_judging is not None:
            before_judging()
        fits = _results(spec, part, raws, fixed, len(grid), layout, method)
        return [judge(x, r, raw.fitted[:len(x)]) for x, r, raw in zip(part, fits, raws)]

    def first_search(part: list[Measurements]) -> list:
        """A group's first search, dispatched: the device solves it while the host judges the group before."""
        weighted = weighted_by_floor(spec, part)[1] if kind == NOISE_MODEL else part
        return dispatch_ahead(spec, weighted, fixed, cosine_weight, width, dtype, grid, groups)

    pipelined = via is None and start is None and threads == 1 and len(ms) > width
    results = in_groups(solve, ms, width, threads, ahead=first_search if pipelined else None)
    results = [settle(r, layout) for r in results]
    refit = functools.partial(fit_many, model=m, residual=residual, fixed=fixed, bounds=bounds,
                              cosine_weight=cosine_weight, max_steps=max_steps, rtol=rtol, refine=refine,
                              chunk_size=chunk_size, dtype=dtype, per_channel=per_channel, family=family,
                              uncertainty="model", workers=workers)
    if uncertainty == "sandwich" and (len(ms) == 1 if exact_refits is None else exact_refits):
        from ._resample import refit_influential

        def warm_refit(jobs: list[Measurements], wholes: list[Measurements], parents: list[FitResult],
                       chunk: int) -> list[FitResult]:
            """Each subset by the whole's own path (the noise model's passes re-estimated on it), its first solve
            continued from the whole's optimum instead of searching, in the programs of the whole (padded to its
            samples and its channel grid's directions: already loaded)."""
            if via is not None:  # a family member's program has no continuation of its own: the default path
                return refit(jobs, chunk_size=chunk)
            starts = starts_at(spec, [p.params for p in parents])
            length = max(padded_length(len(w)) for w in wholes)
            directions = max(padded_length(len(w.by_direction(sample_directions)[0])) for w in wholes)
            if kind == NOISE_MODEL:
                return noise_model_fits(spec, jobs, fixed, cosine_weight, chunk, dtype, grid, groups, None,
                                        uncertainty="model", starts=starts, length=length, directions=directions)
            raws = _run_batch(spec, jobs, fixed, cosine_weight, chunk, dtype, grid, groups, starts=starts,
                              length=length, directions=directions)
            return _results(spec, jobs, raws, fixed, len(grid), layout, "model")

        results = refit_influential(ms, results, warm_refit, layout)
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
