"""Bounded linear least squares for the amplitudes kd and ks, exactly and in closed form (a few flops a
solve, so that variable projection can call them for every trial of the nonlinear parameters)."""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp


def _bounded_linear_lsq(a, b, lower, upper):
    """argmin ||a beta - b|| with lower <= beta <= upper, for a few columns, by enumerating active sets.

    The unconstrained optimum on each face of the box is a candidate; the
    cheapest feasible candidate is the bounded optimum (the problem is convex).
    Worked on the k x k Gram matrix (closed form for one or two free columns), so each candidate is a few flops.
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
        free = [i for i, p in enumerate(pattern) if p == "free"]
        pinned = {i: jnp.asarray(lower[i] if p == "lower" else upper[i], a.dtype) for i, p in enumerate(pattern)
                  if p != "free"}
        rhs = [h[i] - sum((g[i, j] * v for j, v in pinned.items()), jnp.zeros((), a.dtype)) for i in free]
        if len(free) == 1:
            solved = [rhs[0] / g[free[0], free[0]]]
        elif len(free) == 2:  # closed form: the common case (kd and one ks) stays a few flops
            (i, j), (r0, r1) = free, rhs
            det = g[i, i] * g[j, j] - g[i, j] * g[j, i]
            solved = [(g[j, j] * r0 - g[i, j] * r1) / det, (g[i, i] * r1 - g[j, i] * r0) / det]
        elif free:  # three or more amplitudes (several lobes)
            sub = g[jnp.ix_(jnp.array(free), jnp.array(free))]
            solved = list(jnp.linalg.solve(sub, jnp.stack(rhs)))
        else:
            solved = []
        values = dict(zip(free, solved)) | pinned
        candidates.append(jnp.stack([values[i] for i in range(k)]))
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
