"""The jitted solve of one problem (or a vmapped batch): basin search on a grid of starts, short
Levenberg-Marquardt runs, Gauss-Newton continuation on all the data, the log residual's polish, the
Jacobian. Result codes are optimistix's, mapped to brdffit's own list through optimistix's public
RESULTS members."""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._data._channels import base_name
from .._programs import QUICK_COMPILE, program
from .._pytrees import pytree, static
from ._objective import (
    Spec,
    _cost,
    _full_residual,
    _projected,
    _residual_and_fit,
    _transforms,
    grid_of,
    held_residual,
)
from ._problem import Data
from ._residuals import LOG_KINDS

# Steps of each start's short run; the best continues up to max_steps. A vmapped batch runs as many as its slowest
# problem: 8 against 16 took fit_many's search 0.97 -> 0.72 ms a problem (256 x 200 samples), and every one of 1500
# varied problems (blinn and torrance-sparrow on mgo and aluminium) that converged reached the same optimum (to 2e-15).
REFINE_STEPS = 8
# A short run agrees with the best when it ended within this fraction of the best's cost (converged or not: after
# REFINE_STEPS a run in the same basin may still be converging; distinct basins differ by percents)
AGREE_RTOL = 1e-3
# Tolerance of the short runs; the continuation uses the fit's rtol. They only rank basins: 1e-3 against 1e-5
# gave the same optima on 12 real and synthetic fits (to 2e-10) and more starts that agree, in 25 % less time.
SEARCH_RTOL = 1e-3
SEARCH_SAMPLES = 512  # the basin search (grid, short runs) uses a strided subsample of at most this many
# optimistix's outcomes, by position: brdffit's integer result codes (0 = successful)
RESULT_NAMES = ("successful", "max_steps_reached", "nonlinear_max_steps_reached", "nonlinear_divergence", "singular",
                "breakdown", "stagnation", "nonfinite", "nonfinite_input", "conlim")
DIVERGED = RESULT_NAMES.index("nonlinear_divergence")


@pytree
class Search:
    """Where the basin search left one problem: the continuation's start (and what the message reports)."""

    u_start: jax.Array  # the best start, unconstrained
    search_steps: jax.Array
    agree: jax.Array  # how many of the short runs ended within AGREE_RTOL of the best's cost
    search_stride: jax.Array  # the search ran on every k-th sample


@pytree
class Solution:
    """What the jitted solve returns for one problem (in a batch, every array has a leading axis)."""

    estimate: jax.Array  # the free parameters in natural units, in Spec.free_names order
    code: jax.Array  # an index into RESULT_NAMES (0: successful)
    steps: jax.Array
    residual: jax.Array  # the weighted residual at the estimate, padding included (after the real samples)
    jacobian: jax.Array  # d residual / d estimate
    fitted: jax.Array  # the model at every sample
    search: Search
    continuation: str = static(default="")  # the solver that finished it (set on the host)


def result_code(result) -> jax.Array:
    """An optimistix RESULTS value as an integer index into RESULT_NAMES (len(RESULT_NAMES): another outcome)."""
    import optimistix as optx  # here, not at import: a warm run loads its programs and never traces them

    code = jnp.array(len(RESULT_NAMES))
    for i in reversed(range(len(RESULT_NAMES))):
        code = jnp.where(result == getattr(optx.RESULTS, RESULT_NAMES[i]), i, code)
    return code


def _solver(spec: Spec, dtype, rtol: float | None = None, solver: str = "LevenbergMarquardt"):
    """The optimistix ``solver`` (by name) at the fit's tolerance (or a looser one), never tighter than a few ulps
    of ``dtype``: in float32 the default 1e-10 cannot be met, and undamped Gauss-Newton would then step to the limit."""
    import optimistix as optx

    rtol = spec.rtol if rtol is None else max(rtol, spec.rtol)
    rtol = max(rtol, 4 * float(jnp.finfo(dtype).eps))
    return getattr(optx, solver)(rtol=rtol, atol=rtol)


def _run_from(spec: Spec, data: Data, geom, fixed, u0, steps, rtol=None, solver: str = "LevenbergMarquardt"):
    """Variable-projection least squares from u0: (u, optimistix result code, cost, steps)."""
    import optimistix as optx

    def residual(u, _):
        r = _projected(spec, data, geom, fixed, u)[1]
        held = held_residual(spec, fixed, u, u0)
        return r if held is None else jnp.concatenate([r, held])

    sol = optx.least_squares(residual, _solver(spec, data.y.dtype, rtol, solver), u0, max_steps=steps, throw=False)
    return sol.value, result_code(sol.result), _cost(spec, data, geom, fixed, sol.value), sol.stats["num_steps"]


def _search(spec: Spec, data: Data, geom, fixed, starts, groups):
    """Grid of starts -> short LM runs from the best point in each range of the last parameter (lax.map)
    -> the lowest cost: (u, steps, agree, stride). For more than SEARCH_SAMPLES samples the grid and the
    short runs use a strided subsample."""
    sub, sub_geom, stride = _search_subsample(data, geom)
    # The grid only ranks the starts, so it is evaluated in float32 (float64 fits too): in a batch of 200-sample
    # problems 0.28 -> 0.18 ms a problem, the same best start on 256 of 256 (costs to 4e-5 relative); the short
    # runs and the continuation stay in the fit's precision.
    grid_costs = _grid_costs(spec, sub, sub_geom, fixed, starts)
    grid_costs = jnp.where(jnp.isfinite(grid_costs), grid_costs, jnp.inf)
    # the best grid point within each group of the last parameter's values (n, when it is
    # fitted): diverse starts, so a metal's large-n basin is tried even when a small-n one looks better
    best_starts = jnp.stack([jnp.argmin(jnp.where(groups == g, grid_costs, jnp.inf)) for g in range(spec.refine)])
    # Short runs from each of the best grid points (a start that wanders off cannot hold a whole
    # vmapped batch in lockstep for max_steps); they only rank the basins, so a loose tolerance
    # (SEARCH_RTOL) ends them sooner. Levenberg-Marquardt, not Gauss-Newton: on 300 varied problems
    # Gauss-Newton short runs ended in a worse basin 7 (blinn) and 11 (torrance-sparrow) times, by up
    # to 8 % in cost. (Vmapping them instead of lax.map was measured slower, batched and alone: all run as long
    # as the slowest; one 2000-sample fit 5.9 against 4.0 ms, compile 7.1 against 4.5 s.)
    short = min(REFINE_STEPS, spec.max_steps)
    us, _, costs, steps = jax.lax.map(
        lambda u0: _run_from(spec, sub, sub_geom, fixed, u0, short, SEARCH_RTOL), starts[best_starts])
    costs = jnp.where(jnp.isfinite(costs), costs, jnp.inf)
    best = jnp.argmin(costs)  # lowest cost wins, converged or not: it then continues
    agree = jnp.sum(costs <= costs[best] * (1 + AGREE_RTOL))  # on the search subsample when subsampled
    return us[best], steps[best], agree, jnp.array(stride)


def _finish(spec: Spec, data: Data, geom, fixed, u, n_steps, agree, stride, scaled: Data | None = None,
            on_grid: tuple[Data, jax.Array] | None = None):
    """The search's best start continues on all the data at the fit's tolerance with ``spec.continuation``
    -> polish (log residuals) -> Jacobian: the :class:`Solution` ``_lsq._result`` reads.

    The continuation starts inside the basin, where undamped Gauss-Newton needs fewer and cheaper steps
    than Levenberg-Marquardt (measured: 11 steps against 19, 0.13 against 0.25 ms a step on 2000
    samples). It is not safeguarded, so a continuation that fails, or ends above its start's cost, returns
    a failure code, and the host continues that problem again from the same start with
    ``continuation=LevenbergMarquardt`` (``_run_batch``).

    ``scaled``: the same data in the solvers' units (:func:`scale_free`), where the continuation runs; the
    Jacobian and the residual are in the data's own. ``on_grid``: the same data laid out on their
    (channels x directions) grid and its directions (brdffit._fit._objective.grid_layout), where the continuation
    runs instead: the model once per direction, each channel's amplitudes from matrix products; the same
    residuals, reordered."""
    scaled = data if scaled is None else scaled
    where, where_geom = (scaled, geom) if on_grid is None else (scale_free(on_grid[0], SOLVER_SCALE),
                                                                grid_of(spec, on_grid[1]))
    code = jnp.array(0)
    u_start, search_steps = u, n_steps
    if spec.nonlinear:
        start_cost = _cost(spec, where, where_geom, fixed, u)
        short = min(REFINE_STEPS, spec.max_steps)
        u, code, end_cost, more = _run_from(spec, where, where_geom, fixed, u, max(spec.max_steps - short, 1),
                                          solver=spec.continuation)
        code = jnp.where((code == 0) & ~(end_cost <= start_cost * (1 + 16 * jnp.finfo(u.dtype).eps)), DIVERGED, code)
        n_steps = n_steps + more
    params, _ = _projected(spec, data, geom, fixed, u)
    names = spec.free_names
    estimate = jnp.stack([params[n] for n in names]) if names else jnp.zeros((0,), data.y.dtype)

    if spec.kind in LOG_KINDS and names:  # not linear in kd, ks: a joint polish
        import optimistix as optx

        transforms = _transforms(spec)
        z0 = jnp.stack([transforms[n].to_unconstrained(estimate[i]) for i, n in enumerate(names)])

        def unpack(z):
            return {**fixed, **{n: transforms[n].to_natural(z[i]) for i, n in enumerate(names)}}

        sol = optx.least_squares(lambda z, _: _full_residual(spec, data, geom, unpack(z)), _solver(spec, data.y.dtype), z0,
                                 max_steps=spec.max_steps, throw=False)
        polished = unpack(sol.value)
        estimate = jnp.stack([polished[n] for n in names])
        code = jnp.where(code == 0, result_code(sol.result), code)
        n_steps = n_steps + sol.stats["num_steps"]

    def with_free(th):
        return {**fixed, **{n: th[i] for i, n in enumerate(names)}}

    def natural_residual(th):  # (the residual, and as the auxiliary the residual and the model itself)
        r, f = _residual_and_fit(spec, data, geom, with_free(th))
        return r, (r, f)

    if names:  # one trace of the model for the Jacobian, the residual and the fit (three before; 153 fewer operations)
        jac, (r, fitted) = jax.jacfwd(natural_residual, has_aux=True)(estimate)
    else:
        _, (r, fitted) = natural_residual(estimate)
        jac = jnp.zeros((r.size, 0), r.dtype)
    return Solution(estimate, code, n_steps, r, jac, fitted, Search(u_start, search_steps, agree, stride))


# The cost of predicting zero, per sample, in the units the solvers see: that of data with a signal-to-noise ratio of
# 100. Levenberg-Marquardt's damping starts at 1 in absolute units; at this scale it is small beside J^T J, as it was
# for the real files in their own units. Measured: with 1 (cost 1 at zero) the VCH file's blinn fit reached the step
# limit (over-damped steps) and landed elsewhere; with 1e4 all seven real files' default fits are unchanged (<= 6e-8).
SOLVER_SCALE = 1e4


def scale_free(data: Data, per_sample: float = 1.0) -> Data:
    """``data`` with its weights scaled so that predicting zero costs ``per_sample`` a sample: a common factor
    (every optimum, ranking and bounded kd, ks the same) that makes the problem the solvers see independent of the
    units of sigma and of the values, so that their tolerances are relative to the problem, not to its units. With
    sigma x 1e25 the costs had been near 1e-50, LM's (absolute) damping made every step shorter than atol, and it
    stopped where it started (kd 0.635 against 0.605)."""
    zero = jnp.sum((data.weight / data.linear_divisor * data.y) ** 2)
    usable = (zero > 0) & jnp.isfinite(zero)
    target = per_sample * jnp.sum(data.weight > 0)
    return dataclasses.replace(data, weight=data.weight * jnp.sqrt(target / jnp.where(usable, zero, 1.0)))


def _solve_one(spec: Spec, data: Data, fixed, starts, groups, on_grid=None):
    """One problem: the search for the basin, then the finish on all the data (on their grid, if given)."""
    geom = data.geometry  # once per problem, outside the solver loops
    scaled = scale_free(data, SOLVER_SCALE)
    if spec.nonlinear:
        u, steps, agree, stride = _search(spec, scaled, geom, fixed, starts, groups)
    else:
        u, steps, agree, stride = jnp.zeros((0,), data.y.dtype), jnp.array(0), jnp.array(1), jnp.array(1)
    return _finish(spec, data, geom, fixed, u, steps, agree, stride, scaled, on_grid)


def _continue_one(spec: Spec, data: Data, fixed, search: Search, on_grid=None):
    """The finish alone, from a search already done (the fallback's second pass, the noise model's later passes)."""
    return _finish(spec, data, data.geometry, fixed, search.u_start, search.search_steps, search.agree,
                   search.search_stride, scale_free(data, SOLVER_SCALE), on_grid)


def _search_or_continue(spec: Spec, data: Data, fixed, starts, groups, search: Search, searching, on_grid=None):
    """:func:`_solve_one` where ``searching`` (traced), else :func:`_continue_one` from ``search``: both in one
    program, which a process loads once (for a 31-channel file's solver, 0.15-0.25 s a program loaded)."""
    geom = data.geometry
    scaled = scale_free(data, SOLVER_SCALE)
    given = (search.u_start, search.search_steps, search.agree, search.search_stride)
    if spec.nonlinear:
        def searched():
            return tuple(jnp.asarray(x).astype(g.dtype) for x, g in
                         zip(_search(spec, scaled, geom, fixed, starts, groups), given))

        u, steps, agree, stride = jax.lax.cond(searching, searched, lambda: given)
    else:
        u = given[0]
        steps, agree, stride = (jnp.where(searching, x, g).astype(g.dtype) for x, g in zip((0, 1, 1), given[1:]))
    return _finish(spec, data, geom, fixed, u, steps, agree, stride, scaled, on_grid)


def _grid_costs(spec: Spec, data: Data, geom, fixed, starts):
    """The cost of each start, in float32, on :func:`scale_free` data (which keeps any sigma's costs within
    float32's range)."""
    lo_data, lo_geom, lo_fixed, lo_starts = to_float32((scale_free(data), geom, fixed, starts))
    return jax.vmap(lambda u: _cost(spec, lo_data, lo_geom, lo_fixed, u))(lo_starts)


def to_float32(tree):
    """Every floating leaf (NumPy or JAX, traced or not) as float32; the others as they are."""
    return jax.tree_util.tree_map(lambda x: x.astype(jnp.float32) if jnp.issubdtype(x.dtype, jnp.floating) else x,
                                  tree)


def _search_subsample(data: Data, geom):
    """Every k-th sample, k chosen so that at most SEARCH_SAMPLES remain (the data themselves when fewer);
    returns (data, geometry, k)."""
    n = data.y.shape[0]
    stride = -(-n // SEARCH_SAMPLES)
    if stride == 1:
        return data, geom, 1
    take = lambda x: x[::stride] if jnp.ndim(x) and x.shape[0] == n else x  # noqa: E731
    return jax.tree_util.tree_map(take, data), jax.tree_util.tree_map(take, geom), stride


def _solution_structure(spec, *arrays) -> Solution:
    """The container of every solve's result (a Program rebuilds it around the exported program's leaves)."""
    return Solution(*(0,) * 6, Search(*(0,) * 4))


@program(_solution_structure)
def _solve_batch(spec: Spec, data: Data, fixed, starts, groups):
    return jax.vmap(lambda d, f: _solve_one(spec, d, f, starts, groups))(data, fixed)


@program(_solution_structure, cpu_options=QUICK_COMPILE)
def _solve_single(spec: Spec, data: Data, fixed, search, starts, groups, searching, on_grid=None):
    """One problem without the batch vmap, searching or continuing from ``search`` as ``searching`` says (one
    program for both): the same numbers as the batch's, about half the tracing and compile time.
    ``on_grid``: its data on their channel grid (no batch axis), where the continuation runs."""
    one = jax.tree_util.tree_map(lambda x: x[0], (data, fixed, search))
    return jax.tree_util.tree_map(lambda x: x[None], _search_or_continue(spec, *one[:2], starts, groups, one[2],
                                                                         searching, on_grid))


@program(_solution_structure)
def _continue_batch(spec: Spec, data: Data, fixed, search):
    return jax.vmap(lambda d, f, s: _continue_one(spec, d, f, s))(data, fixed, search)


@functools.lru_cache(maxsize=64)
def _start_grid(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """z-space starts (the product of each free nonlinear parameter's start values, inside its bounds),
    and for each start its group: which of ``spec.refine`` contiguous ranges of the last parameter it is in.

    A per-channel parameter (n per wavelength) starts every channel at the same value: one axis, not one per channel.
    """
    transforms = {base_name(n): tr for n, tr in spec.nonlinear}
    axes = list(start_axes(spec).values())
    if not axes:
        return np.zeros((1, 0)), np.zeros(1, dtype=np.int32)  # fresh each call: nothing to share
    grid = np.array(list(itertools.product(*axes)), dtype=float)
    grid = grid[:, [list(transforms).index(base_name(n)) for n, _ in spec.nonlinear]]
    last = len(axes[-1])
    groups = ((np.tile(np.arange(last), len(grid) // last) * min(spec.refine, last)) // last).astype(np.int32)
    grid.setflags(write=False)  # shared by every fit with this spec (lru_cache)
    groups.setflags(write=False)
    return grid, groups


def start_axes(spec: Spec) -> dict[str, list[float]]:
    """Each free nonlinear parameter's (base name's) start values, unconstrained: its starts inside its bounds."""
    params = {p.name: p for p in spec.model.parameters}
    axes = {}
    for name, tr in {base_name(n): tr for n, tr in spec.nonlinear}.items():
        vals = [v for v in params[name].starts if tr.lower < v < tr.upper]
        if not vals:  # user bounds exclude every default start: spread starts over the bounded range
            hi = tr.upper if math.isfinite(tr.upper) else tr.lower + 10 * max(abs(tr.lower), 1.0)
            vals = list(np.linspace(tr.lower, hi, 6)[1:-1])
        axes[name] = [float(tr.to_unconstrained(v)) for v in vals]
    return axes
