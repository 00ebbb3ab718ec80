"""Least-squares fits with optimistix: variable projection, multi-start, honest uncertainties, batches.

Nonlinear parameters (roughness, n) are fitted in an unconstrained space
(brdffit._transforms); kd and ks enter linearly and are solved exactly, within
their bounds, for every trial of the nonlinear ones (variable projection,
Golub & Pereyra 1973). The projected cost is evaluated on a grid of starts over
roughness and n (vmapped), Levenberg-Marquardt runs from the best few, and the
best converged one wins. For the 'absolute' and
'relative' residuals that is the optimum; the 'log' residual is not linear in
kd, ks, so a joint Levenberg-Marquardt polish over all parameters follows.

Batches of problems are vmapped, chunked, and sharded over every JAX device
with jax.sharding (the batch axis split across a one-dimensional mesh).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import types
from typing import Mapping, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jax.sharding import NamedSharding, PartitionSpec

from ._channels import DEFAULT_PER_CHANNEL, Channels, base_name
from ._adequacy import judge
from ._measurements import Measurements
from ._models import Model, model as make_model
from ._problem import Data, common_quantity, pack, padded_length
from ._noise import MAX_PASSES, NoiseModel, estimate as estimate_noise, floor_scale, log_likelihood_terms
from ._residuals import LOG_KINDS, NOISE_MODEL, check_kind, default_kind, residual
from ._results import FitError, FitResult, ParameterEstimate
from ._transforms import Transform

MAX_STEPS = 200
_RESULT_MESSAGES = {
    "max_steps_reached": "the step limit was reached; raise max_steps or fix a parameter the data do not determine",
    "nonlinear_max_steps_reached": "the step limit was reached; raise max_steps or fix a parameter the data do not determine",
    "nonlinear_divergence": "the solver diverged; try --residual log or fix n",
    "nonfinite": "non-finite residuals appeared; check the data for zeros with the log residual, or fix n",
    "singular": "a singular linear system; a parameter is not determined: fix it with --fix",
    "nonfinite_input": "non-finite input; check the data",
}
_RESULT_NAMES = list(optx.RESULTS._name_to_item)
_DIVERGED = _RESULT_NAMES.index("nonlinear_divergence")


class Spec(eqx.Module):
    """Everything static about a fit: one compilation per Spec and array shape."""

    model: Model = eqx.field(static=True)
    kind: str = eqx.field(static=True)
    quantity: str = eqx.field(static=True)
    nonlinear: tuple[tuple[str, Transform], ...] = eqx.field(static=True)
    linear: tuple[tuple[str, float, float], ...] = eqx.field(static=True)
    fixed: tuple[str, ...] = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    refine: int = eqx.field(static=True, default=3)
    channels: Channels = eqx.field(static=True, default=Channels())
    # the solver that takes the best start to convergence on all the data (see _finish)
    continuation: type = eqx.field(static=True, default=optx.GaussNewton)

    @property
    def all_names(self) -> tuple[str, ...]:
        """Every parameter in model order, per-channel ones once per channel ('kd[R]', ...)."""
        return self.channels.expand(self.model.param_names, self.fixed)

    @property
    def free_names(self) -> tuple[str, ...]:
        free = {n for n, _ in self.nonlinear} | {e for n, _, _ in self.linear for e in self.channels.names_of(n)}
        return tuple(n for n in self.all_names if n in free)


def _bounded_linear_lsq(a, b, lower, upper):
    """argmin ||a beta - b|| with lower <= beta <= upper, for k <= 2 columns, by enumerating active sets.

    The unconstrained optimum on each face of the box is a candidate; the
    cheapest feasible candidate is the bounded optimum (the problem is convex).
    Worked on the 2x2 Gram matrix in closed form, so each candidate is a few flops.
    """
    k = a.shape[1]
    if k == 0:
        return jnp.zeros((0,), a.dtype)
    # sums of products, not a.T @ a: XLA fuses these reductions, a tall-skinny dot it does not (measured
    # 89 against 148 us for 2048 samples)
    cols = [a[:, i] for i in range(k)]
    gram = jnp.stack([jnp.stack([jnp.sum(ci * cj) for cj in cols]) for ci in cols])
    h = jnp.stack([jnp.sum(ci * b) for ci in cols])
    return _bounded_lsq_from_gram(gram, h, lower, upper)


def _bounded_lsq_from_gram(gram, h, lower, upper):
    """:func:`_bounded_linear_lsq` from the normal equations' Gram matrix and right-hand side."""
    k = gram.shape[0]
    a = gram  # only its dtype is used below
    ridge = 1e-13 * jnp.trace(gram) + jnp.finfo(a.dtype).tiny
    g = gram + ridge * jnp.eye(k, dtype=a.dtype)
    lo, hi = jnp.array(lower, a.dtype), jnp.array(upper, a.dtype)
    candidates = []
    for pattern in itertools.product(("free", "lower", "upper"), repeat=k):
        if any(p == "upper" and not math.isfinite(upper[i]) for i, p in enumerate(pattern)):
            continue
        pinned = [lower[i] if p == "lower" else upper[i] for i, p in enumerate(pattern) if p != "free"]
        free = [i for i, p in enumerate(pattern) if p == "free"]
        if len(free) == k == 2:
            det = g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]
            beta = jnp.stack([g[1, 1] * h[0] - g[0, 1] * h[1], g[0, 0] * h[1] - g[1, 0] * h[0]]) / det
        elif len(free) == 1:
            i = free[0]
            rest = [j for j in range(k) if j != i]
            rhs = h[i] - sum(g[i, j] * v for j, v in zip(rest, pinned))
            solved = rhs / g[i, i]
            beta = jnp.stack([solved if j == i else jnp.asarray(pinned[0], a.dtype) for j in range(k)])
        else:
            beta = jnp.asarray(pinned, a.dtype)
        candidates.append(beta)
    betas = jnp.stack(candidates)
    tol = 1e-12 * (1.0 + jnp.abs(betas))
    feasible = jnp.all((betas >= lo - tol) & (betas <= hi + tol), axis=1)
    betas = jnp.clip(betas, lo, hi)
    costs = jnp.einsum("ci,ij,cj->c", betas, gram, betas) - 2.0 * betas @ h
    return betas[jnp.argmin(jnp.where(feasible, costs, jnp.inf))]


def _per_channel_with_shared_lsq(aa, ab, bb, ay, by, p_bounds, s_bounds):
    """argmin over p (one per channel) and a shared s of sum_c ||a_c p_c + b_c s - y_c||^2, p and s in their bounds.

    ``aa`` ... ``by``: (C,), each channel's sums of products of its weighted columns a_c, b_c and data y_c
    (a_c . a_c, a_c . b_c, b_c . b_c, a_c . y_c, b_c . y_c). For fixed s each
    p_c is its own clipped 1-D solution, so the cost is a convex piecewise quadratic in s whose pieces
    change where some p_c reaches a bound. Candidates: those breakpoints, the bounds of s, and the
    stationary point of every piece (clipped into it); the cheapest is the bounded optimum.
    """
    pl, pu = p_bounds
    sl, su = s_bounds
    tiny = jnp.finfo(aa.dtype).tiny
    aa_safe = jnp.maximum(aa, tiny)
    big = 1e300

    def p_of(s):
        return jnp.clip((ay - ab * s) / aa_safe, pl, pu)

    def cost(s):
        p = p_of(s)
        return jnp.sum(aa * p * p + 2 * ab * p * s + bb * s * s - 2 * ay * p - 2 * by * s)

    has_ab = jnp.abs(ab) > tiny
    ab_safe = jnp.where(has_ab, ab, 1.0)
    breaks = jnp.concatenate([jnp.where(has_ab, (ay - bound * aa) / ab_safe, big) for bound in (pl, pu)])
    edges = jnp.sort(jnp.concatenate([jnp.array([-big, big], aa.dtype), breaks]))
    lo, hi = edges[:-1], edges[1:]
    mid = jnp.where(lo <= -big, hi - 1.0 - jnp.abs(hi), jnp.where(hi >= big, lo + 1.0 + jnp.abs(lo), 0.5 * (lo + hi)))
    u = (ay[None, :] - ab[None, :] * mid[:, None]) / aa_safe[None, :]  # each piece's unclipped p_c
    free = (u > pl) & (u < pu)
    kappa = jnp.where(u <= pl, pl, pu)
    alpha = jnp.sum(jnp.where(free, bb - ab * ab / aa_safe, bb), 1)
    beta = jnp.sum(jnp.where(free, by - ab * ay / aa_safe, by - kappa * ab), 1)
    stationary = jnp.clip(beta / jnp.maximum(alpha, tiny), lo, hi)
    candidates = jnp.clip(jnp.concatenate([stationary, breaks, jnp.array([sl, min(su, big)], aa.dtype)]), sl,
                          min(su, big))
    costs = jax.vmap(cost)(candidates)
    s = candidates[jnp.argmin(jnp.where(jnp.isfinite(costs), costs, jnp.inf))]
    return p_of(s), s


def _natural(spec: Spec, u, fixed):
    return {**fixed, **{n: tr.to_natural(u[i]) for i, (n, tr) in enumerate(spec.nonlinear)}}


def _projected(spec: Spec, data: Data, geom, fixed, u):
    """Nonlinear parameters -> (all parameters with kd, ks solved exactly, weighted linear residual).

    In a joint fit of several channels kd and ks are solved per channel (the
    samples of the other channels weighted out): the problem is block-diagonal.
    With kd per channel and ks shared (a white highlight) it is solved exactly
    by :func:`_per_channel_with_shared_lsq`.
    """
    return project_natural(spec, data, geom, fixed, _natural(spec, u, fixed))


def linear_gram_logdet(spec: Spec, data: Data, geom, params):
    """sum over channels of log det of the weighted normal matrix of the linear parameters (kd, ks) at
    ``params``' nonlinear values: the Laplace (here exact, Gaussian) volume factor of integrating them out."""
    basis = spec.model.linear_basis(spec.channels.per_sample(params, data.channel), geom, spec.quantity)
    names = [n for n, _, _ in spec.linear]
    if not names:
        return jnp.zeros((), data.y.dtype)
    wc = jnp.stack([basis[n] for n in names], axis=1) * (data.weight / data.linear_divisor)[:, None]
    n_ch = max(len(spec.channels.labels), 1)
    gram = jax.ops.segment_sum(wc[:, :, None] * wc[:, None, :], data.channel, num_segments=n_ch)
    ridge = 1e-13 * jnp.trace(gram, axis1=1, axis2=2)[:, None, None] * jnp.eye(len(names), dtype=wc.dtype)
    return jnp.sum(jnp.linalg.slogdet(gram + ridge)[1])


def project_natural(spec: Spec, data: Data, geom, fixed, params):
    """:func:`_projected` from the nonlinear parameters in natural units (``params`` includes ``fixed``)."""
    basis = spec.model.linear_basis(spec.channels.per_sample(params, data.channel), geom, spec.quantity)
    offset = sum((fixed[n] * basis[n] for n in basis if n in fixed), jnp.zeros_like(data.y))
    w = data.weight / data.linear_divisor
    names = [n for n, _, _ in spec.linear]
    if not names:
        return params, w * (data.y - offset)
    cols = jnp.stack([basis[n] for n in names], axis=1)
    lower, upper = [lo for _, lo, _ in spec.linear], [hi for _, _, hi in spec.linear]
    split = [spec.channels.is_per_channel(n) for n in names]
    if any(split) and not all(split):  # one per-channel, one shared (kd per channel, a white ks)
        labels = spec.channels.labels
        i, j = split.index(True), split.index(False)
        sums = [jax.ops.segment_sum(u * v * w * w, data.channel, num_segments=len(labels)) for u, v in
                ((cols[:, i], cols[:, i]), (cols[:, i], cols[:, j]), (cols[:, j], cols[:, j]),
                 (cols[:, i], data.y - offset), (cols[:, j], data.y - offset))]
        per, shared = _per_channel_with_shared_lsq(*sums, (lower[i], upper[i]), (lower[j], upper[j]))
        params.update({f"{names[i]}[{c}]": per[k] for k, c in enumerate(labels)})
        params[names[j]] = shared
        fit = offset + cols[:, i] * per[data.channel] + cols[:, j] * shared
    elif all(split):
        labels = spec.channels.labels
        # each channel's normal equations by segment sums: O(N k^2), not O(channels N k) as with masks
        wc = cols * w[:, None]
        wy = (data.y - offset) * w
        n_ch = len(labels)
        gram = jax.ops.segment_sum(wc[:, :, None] * wc[:, None, :], data.channel, num_segments=n_ch)
        h = jax.ops.segment_sum(wc * wy[:, None], data.channel, num_segments=n_ch)
        betas = jax.vmap(lambda g, hh: _bounded_lsq_from_gram(g, hh, lower, upper))(gram, h)
        params.update({f"{n}[{c}]": betas[j, i] for i, n in enumerate(names) for j, c in enumerate(labels)})
        fit = offset + jnp.sum(cols * betas[data.channel], axis=1)
    else:
        beta = _bounded_linear_lsq(cols * w[:, None], (data.y - offset) * w, lower, upper)
        params.update({n: beta[i] for i, n in enumerate(names)})
        fit = offset + cols @ beta
    return params, w * (data.y - fit)


def _evaluate(spec: Spec, data: Data, geom, params):
    """The model at every sample; ``params`` may hold per-channel names."""
    return spec.model.evaluate(spec.channels.per_sample(params, data.channel), geom, spec.quantity)


def _full_residual(spec: Spec, data: Data, geom, params):
    f = _evaluate(spec, data, geom, params)
    return data.weight * residual(spec.kind, f, data.y, data.divisor, data.eps)


def _solver(spec: Spec, dtype, rtol: float | None = None, kind: type = optx.LevenbergMarquardt):
    """``kind`` at the fit's tolerance (or a looser one), never tighter than a few ulps of ``dtype``: in
    float32 the default 1e-10 cannot be met, and undamped Gauss-Newton would then step to the limit."""
    rtol = spec.rtol if rtol is None else max(rtol, spec.rtol)
    rtol = max(rtol, 4 * float(jnp.finfo(dtype).eps))
    return kind(rtol=rtol, atol=rtol)


def _cost(spec: Spec, data: Data, geom, fixed, u):
    r = _projected(spec, data, geom, fixed, u)[1]
    return jnp.sum(r * r)


def _refine(spec: Spec, data: Data, geom, fixed, u0, steps, rtol=None, kind=optx.LevenbergMarquardt):
    """Variable-projection least squares from u0: (u, optimistix result code, cost, steps)."""
    sol = optx.least_squares(lambda u, _: _projected(spec, data, geom, fixed, u)[1],
                             _solver(spec, data.y.dtype, rtol, kind), u0, max_steps=steps, throw=False)
    return sol.value, sol.result._value, _cost(spec, data, geom, fixed, sol.value), sol.stats["num_steps"]


def _search(spec: Spec, data: Data, geom, fixed, starts, groups):
    """Grid of starts -> short LM runs from the best point in each range of the last parameter (lax.map)
    -> the lowest cost: (u, steps, agree, stride). For more than SEARCH_SAMPLES samples the grid and the
    short runs use a strided subsample."""
    sub, sub_geom, stride = _search_subsample(data, geom)
    grid_costs = jax.vmap(lambda u: _cost(spec, sub, sub_geom, fixed, u))(starts)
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
    us, codes, costs, steps = jax.lax.map(
        lambda u0: _refine(spec, sub, sub_geom, fixed, u0, short, SEARCH_RTOL), starts[best_starts])
    costs = jnp.where(jnp.isfinite(costs), costs, jnp.inf)
    best = jnp.argmin(costs)  # lowest cost wins, converged or not: it then continues
    agree = jnp.sum((codes == 0) & (costs <= costs[best] * (1 + 1e-6)))  # on the search subsample when subsampled
    return us[best], steps[best], agree, jnp.array(stride)


def _finish(spec: Spec, data: Data, geom, fixed, u, n_steps, agree, stride):
    """The search's best start continues on all the data at the fit's tolerance with ``spec.continuation``
    -> polish (log residual) -> Jacobian and the outputs ``_result`` reads.

    The continuation starts inside the basin, where undamped Gauss-Newton needs fewer and cheaper steps
    than Levenberg-Marquardt (measured: 11 steps against 19, 0.13 against 0.25 ms a step on 2000
    samples). It is not safeguarded, so a continuation that fails, or ends above its start's cost, returns
    a failure code, and the host continues that problem again from the same start with
    ``continuation=LevenbergMarquardt`` (``_run_batch``)."""
    code = jnp.array(0)
    u_start, search_steps = u, n_steps
    if spec.nonlinear:
        start_cost = _cost(spec, data, geom, fixed, u)
        short = min(REFINE_STEPS, spec.max_steps)
        u, code, end_cost, more = _refine(spec, data, geom, fixed, u, max(spec.max_steps - short, 1),
                                          kind=spec.continuation)
        code = jnp.where((code == 0) & ~(end_cost <= start_cost * (1 + 16 * jnp.finfo(u.dtype).eps)), _DIVERGED, code)
        n_steps = n_steps + more
    params, _ = _projected(spec, data, geom, fixed, u)
    names = spec.free_names
    theta = jnp.stack([params[n] for n in names]) if names else jnp.zeros((0,), data.y.dtype)

    if spec.kind == "log" and names:
        transforms = _transforms(spec)
        z0 = jnp.stack([transforms[n].to_unconstrained(theta[i]) for i, n in enumerate(names)])

        def unpack(z):
            return {**fixed, **{n: transforms[n].to_natural(z[i]) for i, n in enumerate(names)}}

        sol = optx.least_squares(lambda z, _: _full_residual(spec, data, geom, unpack(z)), _solver(spec, data.y.dtype), z0,
                                 max_steps=spec.max_steps, throw=False)
        polished = unpack(sol.value)
        theta = jnp.stack([polished[n] for n in names])
        code = jnp.where(code == 0, sol.result._value, code)
        n_steps = n_steps + sol.stats["num_steps"]

    def with_free(th):
        return {**fixed, **{n: th[i] for i, n in enumerate(names)}}

    def natural_residual(th):
        return _full_residual(spec, data, geom, with_free(th))

    r = natural_residual(theta)
    jac = jax.jacfwd(natural_residual)(theta) if names else jnp.zeros((r.size, 0), r.dtype)
    fitted = _evaluate(spec, data, geom, with_free(theta))
    return dict(theta=theta, code=code, steps=n_steps, agree=agree, residual=r, jacobian=jac, fitted=fitted,
                search_stride=stride, u_start=u_start, search_steps=search_steps)


def _solve_one(spec: Spec, data: Data, fixed, starts, groups):
    """One problem: the search for the basin, then the finish on all the data."""
    geom = data.geometry  # once per problem, outside the solver loops
    if spec.nonlinear:
        u, steps, agree, stride = _search(spec, data, geom, fixed, starts, groups)
    else:
        u, steps, agree, stride = jnp.zeros((0,), data.y.dtype), jnp.array(0), jnp.array(1), jnp.array(1)
    return _finish(spec, data, geom, fixed, u, steps, agree, stride)


def _continue_one(spec: Spec, data: Data, fixed, search):
    """The finish alone, from a search already done (the fallback's second pass)."""
    return _finish(spec, data, data.geometry, fixed, search["u_start"], search["search_steps"], search["agree"],
                   search["search_stride"])


def _search_subsample(data: Data, geom):
    """Every k-th sample, k chosen so that at most SEARCH_SAMPLES remain (the data themselves when fewer);
    returns (data, geometry, k)."""
    n = data.y.shape[0]
    stride = -(-n // SEARCH_SAMPLES)
    if stride == 1:
        return data, geom, 1
    take = lambda x: x[::stride] if jnp.ndim(x) and x.shape[0] == n else x  # noqa: E731
    return jax.tree_util.tree_map(take, data), jax.tree_util.tree_map(take, geom), stride


@functools.lru_cache(maxsize=64)
def _transforms(spec: Spec) -> Mapping[str, Transform]:
    out = {n: tr for n, tr in spec.nonlinear}
    out.update({e: Transform(lo, hi) for n, lo, hi in spec.linear for e in spec.channels.names_of(n)})
    return types.MappingProxyType(out)  # cached and shared: read-only


@functools.partial(jax.jit, static_argnums=0)
def _solve_batch(spec: Spec, data: Data, fixed, starts, groups):
    return jax.vmap(lambda d, f: _solve_one(spec, d, f, starts, groups))(data, fixed)


@functools.partial(jax.jit, static_argnums=0)
def _solve_single(spec: Spec, data: Data, fixed, starts, groups):
    """One problem without the batch vmap: the same numbers, about half the tracing and compile time."""
    one = jax.tree_util.tree_map(lambda x: x[0], (data, fixed))
    return jax.tree_util.tree_map(lambda x: x[None], _solve_one(spec, *one, starts, groups))


@functools.partial(jax.jit, static_argnums=0)
def _continue_batch(spec: Spec, data: Data, fixed, search):
    return jax.vmap(lambda d, f, s: _continue_one(spec, d, f, s))(data, fixed, search)


@functools.partial(jax.jit, static_argnums=0)
def _continue_single(spec: Spec, data: Data, fixed, search):
    one = jax.tree_util.tree_map(lambda x: x[0], (data, fixed, search))
    return jax.tree_util.tree_map(lambda x: x[None], _continue_one(spec, *one))


# --- set-up outside jit ----------------------------------------------------------------------


def _channels_for(m: Model, channels: Channels) -> Channels:
    """The per-channel parameters that ``m`` has: the default amplitudes (kd, ks) apply where the model has
    them (a candidate without a lobe has no ks to split); any other name must be a parameter of ``m``."""
    if not channels.joint:
        return channels
    unknown = set(channels.per_channel) - set(m.param_names) - set(DEFAULT_PER_CHANNEL)
    if unknown:
        raise ValueError(f"per-channel parameter(s) {', '.join(sorted(unknown))} are not parameters of {m.name} "
                         f"({', '.join(m.param_names)})")
    return dataclasses.replace(channels, per_channel=tuple(p for p in channels.per_channel if p in m.param_names))


def _make_spec(m: Model, kind: str, quantity: str, fixed: Mapping[str, float], bounds: Mapping[str, tuple],
               max_steps: int, rtol: float, refine: int = 3, channels: Channels = Channels()) -> Spec:
    return _cached_spec(m, kind, quantity, tuple(sorted((k, float(v)) for k, v in fixed.items())),
                        tuple(sorted((k, tuple(map(float, v))) for k, v in bounds.items())), max_steps, rtol,
                        refine, channels)


@functools.lru_cache(maxsize=64)  # a Spec is immutable; building one costs as much as a fifth of a small fit
def _cached_spec(m: Model, kind: str, quantity: str, fixed_items: tuple, bounds_items: tuple,
                 max_steps: int, rtol: float, refine: int, channels: Channels) -> Spec:
    fixed, bounds = dict(fixed_items), dict(bounds_items)
    unknown = set(fixed) | set(bounds)
    unknown -= set(m.param_names)
    if unknown:
        raise ValueError(f"model {m.name} has no parameter(s) {', '.join(sorted(unknown))}; "
                         f"its parameters are {', '.join(m.param_names)}")
    channels = _channels_for(m, channels)
    nonlinear, linear = [], []
    for p in m.parameters:
        if p.name in fixed:
            if not p.contains(float(fixed[p.name])):
                raise ValueError(f"fixed {p.name} = {fixed[p.name]} is outside its domain "
                                 f"[{p.lower}, {p.upper}]")
            continue
        lo, hi = bounds.get(p.name, (p.lower, p.upper))
        lo, hi = max(float(lo), p.lower), min(float(hi), p.upper)
        if not lo < hi:
            raise ValueError(f"bounds for {p.name} ({lo}, {hi}) are empty within its domain [{p.lower}, {p.upper}]")
        if p.linear:
            linear.append((p.name, lo, hi))
        elif p.name == "n":
            tr = Transform(lo, min(hi, N_WORKING_MAX), kind="reflectance")
            nonlinear += [(e, tr) for e in channels.names_of(p.name)]
        else:
            nonlinear += [(e, Transform(lo, hi)) for e in channels.names_of(p.name)]
    if refine < 1:
        raise ValueError(f"refine must be >= 1, not {refine}")
    return Spec(m, kind, quantity, tuple(nonlinear), tuple(linear), tuple(sorted(fixed)), max_steps, rtol, refine,
                channels)


@functools.lru_cache(maxsize=64)
def _start_grid(spec: Spec) -> tuple[np.ndarray, np.ndarray]:
    """z-space starts (the product of each free nonlinear parameter's start values, inside its bounds),
    and for each start its group: which of ``spec.refine`` contiguous ranges of the last parameter it is in.

    A per-channel parameter (n per wavelength) starts every channel at the same value: one axis, not one per channel.
    """
    params = {p.name: p for p in spec.model.parameters}
    transforms = {base_name(n): tr for n, tr in spec.nonlinear}
    axes = []
    for name, tr in transforms.items():
        vals = [v for v in params[name].starts if tr.lower < v < tr.upper]
        if not vals:  # user bounds exclude every default start: spread starts over the bounded range
            hi = tr.upper if math.isfinite(tr.upper) else tr.lower + 10 * max(abs(tr.lower), 1.0)
            vals = list(np.linspace(tr.lower, hi, 6)[1:-1])
        axes.append([float(tr.to_unconstrained(v)) for v in vals])
    if not axes:
        return np.zeros((1, 0)), np.zeros(1, dtype=np.int32)  # fresh each call: nothing to share
    grid = np.array(list(itertools.product(*axes)), dtype=float)
    grid = grid[:, [list(transforms).index(base_name(n)) for n, _ in spec.nonlinear]]
    last = len(axes[-1])
    groups = ((np.tile(np.arange(last), len(grid) // last) * min(spec.refine, last)) // last).astype(np.int32)
    grid.setflags(write=False)  # shared by every fit with this spec (lru_cache)
    groups.setflags(write=False)
    return grid, groups


def _to32(tree):
    return jax.tree_util.tree_map(lambda x: np.asarray(x, np.float32) if np.issubdtype(np.asarray(x).dtype, np.floating)
                                  else x, tree)


def _mesh_sharding():
    devices = jax.devices()
    mesh = jax.sharding.Mesh(np.array(devices), ("batch",))
    return NamedSharding(mesh, PartitionSpec("batch")), len(devices)


def _run_batch(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
               chunk_size: int, dtype, grid: np.ndarray, groups: np.ndarray, progress=None) -> list[dict]:
    """Solve every problem; those whose Gauss-Newton continuation failed continue again, from the same
    start, with Levenberg-Marquardt (a second, smaller compilation, paid only when some problem needs it)."""
    raws = _run_chunks(spec, ms, fixed, cosine_weight, chunk_size, dtype, (grid, groups), progress=progress)
    for raw in raws:
        raw["continuation"] = spec.continuation.__name__
    retry = [i for i, raw in enumerate(raws) if int(raw["code"]) != 0 or not np.all(np.isfinite(raw["theta"]))]
    if spec.continuation is optx.LevenbergMarquardt or not retry:
        return raws
    safe = dataclasses.replace(spec, continuation=optx.LevenbergMarquardt)
    # chunks of RETRY_CHUNK (the last padded with copies): one more batch shape, compiled once, not one per count
    retry_chunk = 1 if len(ms) == 1 else min(chunk_size, RETRY_CHUNK)
    picked = retry + [retry[-1]] * (-len(retry) % retry_chunk)
    searches = [{k: raws[i][k] for k in ("u_start", "search_steps", "agree", "search_stride")} for i in picked]
    again = _run_chunks(safe, [ms[i] for i in picked], fixed, cosine_weight, retry_chunk, dtype, searches=searches)
    for i, raw in zip(retry, again):
        raw["continuation"] = f"LevenbergMarquardt (after GaussNewton: {_RESULT_NAMES[int(raws[i]['code'])]})"
        raws[i] = raw
    return raws


def _run_chunks(spec: Spec, ms: Sequence[Measurements], fixed: Mapping[str, float], cosine_weight: bool,
                chunk_size: int, dtype, grid_and_groups=None, searches: Sequence[dict] | None = None,
                progress=None) -> list[dict]:
    """Chunks of problems through the jitted solver: the whole solve from the start grid, or (given
    ``searches``, one per problem) only the finish from each problem's search result."""
    sharding, n_dev = _mesh_sharding()
    out: list[dict] = []
    length = padded_length(max(len(m) for m in ms))
    # every chunk has the same size (a multiple of the device count), so all share one compilation
    chunk = -(-min(chunk_size, len(ms)) // n_dev) * n_dev
    for lo in range(0, len(ms), chunk):
        part = list(ms[lo:lo + chunk])
        n_real = len(part)
        part += [part[-1]] * (chunk - n_real)  # padding problems, dropped below
        data = pack(part, spec.kind, spec.quantity, cosine_weight, length=length, dtype=dtype, channels=spec.channels)
        fixed_arr = {k: np.full((len(part),), v, dtype=np.dtype(dtype)) for k, v in fixed.items()}
        if searches is None:
            grid, groups = grid_and_groups
            rest = (np.asarray(grid, dtype=np.dtype(dtype)), groups)  # NumPy: jit transfers it with the call
            solve = _solve_single if len(part) == 1 else _solve_batch
        else:
            block = list(searches[lo:lo + chunk])
            block += [block[-1]] * (chunk - n_real)
            rest = ({k: np.stack([b[k] for b in block]) for k in block[0]},)
            solve = _continue_single if len(part) == 1 else _continue_batch
        if n_dev > 1:
            data, fixed_arr = jax.device_put((data, fixed_arr), sharding)
        if dtype == jnp.float32:
            # single precision end to end: with x64 on, optimistix's own constants would promote to float64
            with jax.enable_x64(False):
                data, fixed_arr, first = _to32((data, fixed_arr, rest[0]))
                raw = jax.device_get(solve(spec, data, fixed_arr, first, *rest[1:]))
        else:
            raw = jax.device_get(solve(spec, data, fixed_arr, *rest))
        out += [{k: np.asarray(v[i]) for k, v in raw.items()} for i in range(n_real)]
        if progress is not None:
            progress(n_real)
    return out


# --- results --------------------------------------------------------------------------------


def _t_quantile_975(dof: int) -> float:
    """Student t 97.5 % quantile by the Cornish-Fisher expansion (error < 1e-3 for dof >= 3)."""
    z = 1.959963984540054
    if dof <= 0:
        return math.inf
    v = float(dof)
    return z + (z**3 + z) / (4 * v) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2) + (
        3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)


def _covariance(jac: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Covariance from J by SVD (pseudo-inverse); also the singular values (for identifiability)."""
    if jac.shape[1] == 0:
        return np.zeros((0, 0)), np.zeros(0)
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    tiny = s > s[0] * 1e-12 if s.size and s[0] > 0 else np.zeros_like(s, dtype=bool)
    inv = np.where(tiny, 1.0 / np.where(tiny, s, 1.0) ** 2, np.inf)
    with np.errstate(invalid="ignore"):
        cov = (vt.T * np.where(np.isfinite(inv), inv, 0.0)) @ vt * scale
        # directions with no information: infinite variance on the parameters they touch
        undetermined = (np.abs(vt[~tiny]) > 1e-6).any(axis=0) if (~tiny).any() else np.zeros(jac.shape[1], bool)
    cov[undetermined, :] = np.inf
    cov[:, undetermined] = np.inf
    return cov, s


N_WORKING_MAX = 1e4  # n beyond this is indistinguishable (F0 > 0.9996): the fit's upper bound for n
REFINE_STEPS = 16  # steps of each start's first run; the best continues up to max_steps
SEARCH_RTOL = 1e-5  # tolerance of the short runs; the continuation uses the fit's rtol
RETRY_CHUNK = 32  # the batch size of the Levenberg-Marquardt second pass (about 5 % of varied problems need it)
CLEARLY_BETTER = 1.25  # the floor-weighted fit replaces an inadequate weighted one if it leaves 1/1.25 of its misfit
SEARCH_SAMPLES = 512  # the basin search (grid, short runs) uses a strided subsample of at most this many
CHI2_DOF_WARNING = 2.0  # with sigma given, a reduced chi^2 above this means the fit does not describe the data
POORLY_DETERMINED = 0.2  # stderr above this fraction of the value's distance from its lower bound
# for the amplitudes (kd, ks): stderr above half the value, i.e. the 95 % interval reaches zero (a spectral fit's
# dim channels have kd 0.01 +- 0.003: measured, not undetermined)
POORLY_DETERMINED_AMPLITUDE = 0.5


def _scale_of(value: float, tr: Transform) -> float:
    """How far the value is from 'nothing': its distance from a finite lower bound (n - 1, c3, kd), else |value|."""
    return max(value - tr.lower if math.isfinite(tr.lower) else abs(value), 1e-300)


def _describe_code(code: int) -> str:
    name = _RESULT_NAMES[code] if 0 <= code < len(_RESULT_NAMES) else str(code)
    return _RESULT_MESSAGES.get(name, f"optimistix reported {name!r}")


def _result(spec: Spec, m: Measurements, raw: dict, fixed: Mapping[str, float], n_starts: int) -> FitResult:
    names = spec.free_names
    n = len(m)
    r = raw["residual"][:n]  # padding sits after the real samples
    jac = raw["jacobian"][:n]
    theta = raw["theta"]
    rss = float(np.sum(r * r))
    k = len(names)
    dof = n - k
    has_sigma = m.sigma is not None and spec.kind == "absolute"
    scale = 1.0 if has_sigma else (rss / dof if dof > 0 else math.inf)
    cov, singular_values = _covariance(jac, scale)
    transforms = _transforms(spec)
    t = _t_quantile_975(dof) if not has_sigma else 1.959963984540054
    notes: list[str] = []
    estimates: dict[str, ParameterEstimate] = {}
    finite = bool(np.all(np.isfinite(theta))) and math.isfinite(rss)
    for name in spec.all_names:
        if name in fixed:
            estimates[name] = ParameterEstimate(float(fixed[name]), None, None, fixed=True)
            continue
        i = names.index(name)
        value = float(theta[i])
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
        elif se is None or se > (POORLY_DETERMINED_AMPLITUDE if base_name(name) in ("kd", "ks") else
                                  POORLY_DETERMINED) * _scale_of(value, tr):
            what = "undetermined" if se is None else f"poorly determined (stderr {se:.3g} on {value:.4g})"
            note = f"{name} is {what} by these data"
            if base_name(name) == "n" and value > 10:
                note += ": for a metal F is nearly 1 except at grazing angles, so only a lower bound is meaningful; " \
                        "grazing-angle samples (theta above 80 degrees) would constrain it"
            notes.append(note)
        estimates[name] = ParameterEstimate(value, se, ci, note=note)
    if has_sigma and dof > 0 and rss / dof > CHI2_DOF_WARNING:
        notes.append(f"chi^2/dof = {rss / dof:.3g}: the model does not describe the data within their sigma "
                     "(a missing component, outliers, or sigma underestimated); the stated uncertainties are too small")
    code = int(raw["code"])
    converged = finite and code == 0
    if not finite:
        message = "the fit produced non-finite values; check the data (zeros with the log residual?) or fix n"
    elif code != 0:
        message = _describe_code(code)
        y_all = m.values_of(spec.quantity)
        if spec.kind in LOG_KINDS and np.any(y_all <= 0):
            message += (f" ({int(np.sum(y_all <= 0))} values are zero or negative: a logarithmic residual magnifies "
                        "the noise at the floor; the default residual (floor-proportional) or e2 handles them)")
    else:
        message = f"converged in {int(raw['steps'])} steps"
        if spec.nonlinear:
            message += (f"; {int(raw['agree'])} of {min(spec.refine, n_starts)} starts (the best of {n_starts} grid "
                        f"points in each range of {base_name(spec.nonlinear[-1][0])}) reached the same optimum")
            if int(raw["search_stride"]) > 1:
                message += f" in the search on a 1-in-{int(raw['search_stride'])} subsample"
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.sqrt(np.diag(cov))
        corr = cov / np.outer(sd, sd)
    y = m.values_of(spec.quantity)
    diff = y - raw["fitted"][:n]
    rmse = float(np.sqrt(np.mean(diff**2)))
    detector = floor_scale(m, spec.quantity)  # the instrument's own units: its noise floor is constant there
    signal = float(np.sqrt(np.mean((y / detector) ** 2)))
    unexplained = float(np.sqrt(np.mean((diff / detector) ** 2))) / signal if signal else math.inf
    rmse_rel = float(np.sqrt(np.mean((diff / np.where(y != 0, y, 1.0)) ** 2)))
    if has_sigma:
        aic, bic = rss + 2 * k, rss + k * math.log(n)
    else:
        aic = n * math.log(max(rss, 1e-300) / n) + 2 * k
        bic = n * math.log(max(rss, 1e-300) / n) + k * math.log(n)
    return FitResult(
        model=spec.model.name, method="lsq", converged=converged, message=message, estimates=estimates,
        n_samples=n, residual=spec.kind, rmse=rmse, rmse_rel=rmse_rel, unexplained=unexplained, cost=0.5 * rss, aic=aic, bic=bic,
        chi2_dof=(rss / dof if has_sigma and dof > 0 else None),
        correlation=corr, correlation_names=names, warnings=tuple(notes), quantity=spec.quantity,
        source=m.source, channels=spec.channels.labels if spec.channels.joint else (),
        extra={"components": spec.model.components_form, "singular_values": singular_values.tolist(),
               "n_starts": n_starts, "steps": int(raw["steps"]), "continuation": raw["continuation"],
               "fixed": dict(fixed),
               "metadata": dict(m.metadata)},
    )


# --- public API -----------------------------------------------------------------------------


def _parse_options(model, residual, fixed, bounds, ms: Sequence[Measurements]):
    m = make_model(model)
    has_sigma = all(x.sigma is not None for x in ms)
    kind = check_kind(residual) if residual is not None else default_kind(has_sigma)
    return m, kind, dict(fixed or {}), dict(bounds or {})


def channels_of(ms: Sequence[Measurements], per_channel: Sequence[str] = DEFAULT_PER_CHANNEL) -> Channels:
    """The channels of a joint fit: every problem must have the same channel labels."""
    labels = {x.channels for x in ms}
    if len(labels) > 1:
        raise ValueError("the problems in one batch have different channels (" +
                         "; ".join(f"{x.source}: {', '.join(x.channels) or 'none'}" for x in ms[:3]) +
                         "): fit them in separate batches, or one channel at a time")
    return Channels(labels.pop(), tuple(per_channel))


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
    chunk_size: int = 256,
    dtype=jnp.float64,
    per_channel: Sequence[str] = DEFAULT_PER_CHANNEL,
    throw: bool = False,
    progress=None,
) -> list[FitResult]:
    """Fit ``model`` to each of many measurement sets in one vmapped, sharded solve.

    Problems may have different sample counts (they are padded with zero
    weight). ``refine`` is how many starts Levenberg-Marquardt runs from: the best
    grid point in each of that many ranges of the last nonlinear parameter (n when
    fitted); 3 (the default) guards against a start in the wrong basin, at the
    cost of two more short runs on the search subsample.
    ``chunk_size`` bounds memory; each chunk's batch axis is split over all JAX
    devices. Returns one FitResult per problem, in order.

    Data with several channels (a ``channel`` column: R, G, B or wavelengths)
    are fitted jointly: the parameters in ``per_channel`` (kd and ks by default;
    add 'n' for spectral data) get one value per channel, named 'kd[R]', the
    rest (roughness) are shared (brdffit._channels).
    """
    ms = list(measurements)
    if not ms:
        return []
    m, kind, fixed, bounds = _parse_options(model, residual, fixed, bounds, ms)
    if dtype in ("float32", np.float32):
        dtype = jnp.float32
    elif dtype in ("float64", np.float64):
        dtype = jnp.float64
    # the noise model's passes are weighted least squares: 'absolute' with the model's sigma
    spec = _make_spec(m, "absolute" if kind == NOISE_MODEL else kind, common_quantity(ms), fixed, bounds, max_steps,
                      rtol, refine, channels_of(ms, per_channel))
    grid, groups = _start_grid(spec)  # cached: building it costs more than a small fit
    if kind == NOISE_MODEL:
        results = _noise_model_fits(spec, ms, fixed, cosine_weight, chunk_size, dtype, grid, groups, progress)
    else:
        raws = _run_batch(spec, ms, fixed, cosine_weight, chunk_size, dtype, grid, groups, progress)
        results = [_result(spec, x, raw, fixed, len(grid)) for x, raw in zip(ms, raws)]
        results = [judge(x, r) for x, r in zip(ms, results)]
    if dtype == jnp.float32:
        results = [_float32_check(r) for r in results]
    if throw:
        failed = [f"{r.source}: {r.message}" for r in results if not r.converged]
        if failed:
            raise FitError("; ".join(failed))
    return results


def _in_units_of(m: Measurements, sigma: np.ndarray, quantity: str) -> np.ndarray:
    """sigma computed in ``quantity`` units, converted to the units of ``m``'s own values."""
    if m.quantity == quantity:
        return sigma
    return sigma * m.cos_theta_i if m.quantity == "intensity" else sigma / m.cos_theta_i


def _noise_model_fits(spec: Spec, ms: Sequence[Measurements], fixed, cosine_weight, chunk_size, dtype, grid, groups,
                      progress) -> list[FitResult]:
    """Weighted least squares alternating with the noise model's estimate (brdffit._noise) until it settles.

    Pass 0 weights by the floor alone (least squares in the detector's units); each later pass weights by
    the noise model estimated from the previous pass's residuals and predictions, every pass a full
    multi-start fit (the weights can move the basin)."""
    labels = spec.channels.labels if spec.channels.joint else ("all",)
    floors = [floor_scale(x, spec.quantity) for x in ms]
    # pass 0: the floor alone (a constant detector noise), so the first fit is least squares in detector units
    plain = [x.replace(sigma=_in_units_of(x, s, spec.quantity)) for x, s in zip(ms, floors)]
    index = [spec.channels.index_of(x.channel, len(x)) for x in ms]
    raws = _run_batch(spec, plain, fixed, cosine_weight, chunk_size, dtype, grid, groups, progress)
    unweighted = list(raws)
    weighted, used, first = list(plain), [None] * len(ms), [None] * len(ms)
    todo = list(range(len(ms)))
    for n_pass in range(1, MAX_PASSES + 1):
        fresh = {}
        for i in todo:
            f = raws[i]["fitted"][:len(ms[i])]
            fresh[i] = estimate_noise(ms[i].values_of(spec.quantity) - f, f, floors[i], index[i], labels, n_pass)
            first[i] = first[i] or fresh[i]
        todo = [i for i in todo if not fresh[i].close_to(used[i])]
        if not todo or n_pass == MAX_PASSES:
            break
        for i in todo:
            used[i] = fresh[i]
            f = raws[i]["fitted"][:len(ms[i])]
            sigma = _in_units_of(ms[i], used[i].sigma(f, floors[i], index[i]), spec.quantity)
            weighted[i] = plain[i].replace(sigma=sigma)
        again = _run_batch(spec, [weighted[i] for i in todo], fixed, cosine_weight, chunk_size, dtype, grid, groups)
        for i, raw in zip(todo, again):
            raws[i] = raw
    results = []
    for i, x in enumerate(weighted):
        noise = dataclasses.replace(used[i], settled=i not in todo)
        r = judge(ms[i], _with_noise(spec, x, _result(spec, x, raws[i], fixed, len(grid)), noise))
        if r.adequate is False:
            # The model does not describe the data, so no weighting is 'right'; the weighted fit trades the
            # highlight's energy for the many dim samples. Keep it only if it also reproduces the signal
            # (measured on the Cornell paints: 43-51 % unexplained weighted, 4-7 % with the floor alone).
            # without sigma: its covariance scales by the floor-weighted residuals' own variance
            plain_fit = _result(spec, plain[i].replace(sigma=None), unweighted[i], fixed, len(grid))
            if plain_fit.unexplained < r.unexplained / CLEARLY_BETTER:
                sigma = _in_units_of(ms[i], first[i].sigma(unweighted[i]["fitted"][:len(x)], floors[i], index[i]),
                                     spec.quantity)
                kept = _with_noise(spec, plain[i].replace(sigma=sigma), plain_fit,
                                   dataclasses.replace(first[i], applied=False))
                note = (f"the noise-model-weighted fit leaves {100 * r.unexplained:.3g} % of the signal unexplained "
                        f"(c.f. {100 * plain_fit.unexplained:.3g} % weighted by the floor alone): the floor-weighted "
                        "fit, which reproduces the measured signal, is reported; its uncertainties treat the misfit "
                        "as noise")
                r = judge(ms[i], kept.replace(warnings=kept.warnings + (note,)))
        results.append(r)
    return results


def _with_noise(spec: Spec, x: Measurements, r: FitResult, noise: NoiseModel) -> FitResult:
    """``r`` as a fit under the noise model: its name, the likelihood with the estimated sigma in AIC/BIC."""
    rss = float(np.sum(((x.values_of(spec.quantity) - r.predict(x)) / x.sigma_of(spec.quantity)) ** 2))
    k = r.n_params + noise.n_params
    m2ll = rss + log_likelihood_terms(x.sigma_of(spec.quantity))  # -2 log L with the estimated sigma
    notes = r.warnings + (() if noise.settled else (
        f"the noise model had not settled after {MAX_PASSES} passes (a and b still changing by more than 2 %): "
        "the weights, and so the uncertainties, are approximate",))
    return r.replace(residual=NOISE_MODEL, noise=noise, aic=m2ll + 2 * k, bic=m2ll + k * math.log(len(x)),
                     warnings=notes, message=r.message + f"; noise model estimated in {noise.passes} pass{'es' if noise.passes > 1 else ''}")


def _float32_check(r: FitResult) -> FitResult:
    """A float32 fit says when single precision limits it (stderr below float32 resolution)."""
    eps = float(np.finfo(np.float32).eps)
    weak = [k for k, e in r.estimates.items() if not e.fixed and e.stderr is not None
            and e.stderr < 30 * eps * abs(e.value)]
    if not weak:
        return r
    msg = (f"float32: the statistical uncertainty of {', '.join(weak)} is below ~30 float32 ulps; "
           "rounding limits this fit — refit in float64 for the last digits")
    return r.replace(warnings=r.warnings + (msg,))


def fit(
    measurements: Measurements,
    model: str | Model,
    method: str = "lsq",
    **options,
) -> FitResult:
    """Fit one measurement set. ``method``: 'lsq' (here) or 'mcmc' (brdffit._mcmc).

    Options for 'lsq': residual ('absolute' | 'relative' | 'log'; default absolute when the
    data have sigma, else relative), fixed {name: value}, bounds {name: (lo, hi)},
    cosine_weight, max_steps, rtol, refine, dtype, per_channel, throw.
    """
    if method == "lsq":
        return fit_many([measurements], model, **options)[0]
    if method == "mcmc":
        from ._mcmc import fit_mcmc

        return fit_mcmc(measurements, model, **options)
    raise ValueError(f"unknown method {method!r}; choose 'lsq' or 'mcmc'")
