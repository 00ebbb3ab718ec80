"""A diffuse body under a rough (GGX) dielectric coat, as Mitsuba 3's ``roughplastic`` evaluates its diffuse part.

    f_diffuse = kd / pi * T(cos_i) T(cos_o) / (n^2 (1 - R_int))

T(mu) is the fraction of light at incidence cosine mu that the rough interface transmits (through a facet, 1 - F,
and not masked on the way in, Smith's G1 of the refracted direction); R_int is the interface's hemispherical
reflectance from inside, 2 * the mean of mu R(mu) over the table's cosines, R(mu) computed at the index 1/n
(total internal reflection included). Both are integrals over the visible normals of the GGX distribution
(Heitz & d'Eon 2014), taken as Mitsuba takes them so that the model equals the renderer's: a Gauss-Legendre
product rule on the unit square (32 x 32 nodes for T, 128 x 128 for R(mu), whose integrand has the kink of
total internal reflection), mapped to visible normals by the concentric disk warp, and T tabulated at 64 cosines
in [0, 1] and interpolated linearly between them. Everything is a smooth function of alpha and n between the
table's nodes, so the fit differentiates through it.

References:
    Weidlich, A. & Wilkie, A. (2007). Arbitrarily layered micro-facet surfaces. GRAPHITE '07.
    Heitz, E. & d'Eon, E. (2014). Importance sampling microfacet-based BSDFs using the distribution of visible
    normals. Computer Graphics Forum 33(4), 103-112.
    Shirley, P. & Chiu, K. (1997). A low distortion map between disk and square. Journal of Graphics Tools 2(3).
    Mitsuba 3, src/bsdfs/roughplastic.cpp and include/mitsuba/render/microfacet.h (eval_transmittance,
    eval_reflectance), the evaluation this module follows.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from ._fresnel import fresnel, fresnel_transmittance

TABLE_SIZE = 64  # the cosines at which T is tabulated, 0 (as 1e-6) to 1
TRANSMITTANCE_NODES = 32  # per axis of the unit square, for T (index > 1)
REFLECTANCE_NODES = 128  # per axis, for R at the index 1/n < 1


@functools.lru_cache(maxsize=4)
def _square_rule(size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The product Gauss-Legendre rule on [0, 1]^2 (``size`` nodes per axis, even): nodes u1, u2 and weights,
    flattened, as half the rule.

    A node and its mirror u1 -> 1 - u1 (the rule's nodes are symmetric) map to the disk points (x, y) and (-x, y),
    whose visible facets are mirror images across the plane of incidence (m_y -> -m_y, m_x and m_z the same): both
    integrands (T and R below) depend on m_y only through m_y^2, so the nodes with u1 < 1/2 carry the whole rule
    at twice their weights (the same sum, half the work)."""
    if size % 2:  # an odd rule's middle node is its own mirror: half of it would drop that node
        raise ValueError(f"the square rule's nodes per axis must be even, not {size}")
    x, w = np.polynomial.legendre.leggauss(size)
    u = 0.5 * x + 0.5
    half = size // 2
    u1, u2 = (a.ravel() for a in np.meshgrid(u[:half], u, indexing="ij"))
    return u1, u2, np.outer(2.0 * w[:half], w).ravel() * 0.25


def _table_cosines() -> np.ndarray:
    return np.maximum(1e-6, np.linspace(0.0, 1.0, TABLE_SIZE))


def _concentric_disk(u1: np.ndarray, u2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shirley & Chiu's map of the unit square onto the unit disk (the nodes never hit the centre)."""
    x, y = 2.0 * u1 - 1.0, 2.0 * u2 - 1.0
    steep = np.abs(x) < np.abs(y)
    r = np.where(steep, y, x)
    phi = 0.25 * math.pi * np.where(steep, x, y) / r
    phi = np.where(steep, 0.5 * math.pi - phi, phi)
    return r * np.cos(phi), r * np.sin(phi)


def _root(x: Array) -> Array:
    """sqrt(max(0, x)), its gradient 0 (not NaN) where x <= 0."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


def _visible_normals(mu: Array, alpha: Array, size: int) -> tuple[Array, Array, Array, Array]:
    """GGX normals visible from (sqrt(1 - mu^2), 0, mu), one per node of the square rule: (m_x, m_y, m_z, weight),
    each of shape (len(mu), nodes)."""
    u1, u2, weight = _square_rule(size)
    px, py0 = (jnp.asarray(a, alpha.dtype) for a in _concentric_disk(u1, u2))
    weight = jnp.asarray(weight, alpha.dtype)
    mu = mu[:, None]
    sin_i = jnp.sqrt(1.0 - mu * mu)
    stretched = jnp.sqrt((alpha * sin_i) ** 2 + mu * mu)
    cos_s = mu / stretched
    sin_s = alpha * sin_i / stretched
    s = 0.5 * (1.0 + cos_s)
    py = (1.0 - s) * jnp.sqrt(1.0 - px * px) + s * py0
    pz = _root(1.0 - px * px - py * py)
    inverse = 1.0 / (sin_s * py + cos_s * pz)
    slope_x = (cos_s * py - sin_s * pz) * inverse * alpha
    slope_y = px * inverse * alpha
    norm = jnp.sqrt(slope_x * slope_x + slope_y * slope_y + 1.0)
    return -slope_x / norm, -slope_y / norm, 1.0 / norm, weight


def _smith_g1(vx: Array, vy: Array, vz: Array, m_dot_v: Array, alpha: Array) -> Array:
    """Smith's separable GGX G1 of direction v for facet m, 0 where v sees the facet from behind."""
    visible = m_dot_v * vz > 0
    safe_z2 = jnp.where(visible, vz * vz, 1.0)
    tan_alpha_sq = alpha * alpha * (vx * vx + vy * vy) / safe_z2
    return jnp.where(visible, 2.0 / (1.0 + jnp.sqrt(1.0 + tan_alpha_sq)), 0.0)


def _per_value(integral, alpha: ArrayLike, n: ArrayLike) -> Array:
    """``integral(alpha, n)`` of scalars, for every (alpha, n) of the broadcast arrays, one after another (a value
    per channel needs no more memory than one)."""
    alpha, n = jnp.asarray(alpha), jnp.asarray(n)
    dtype = jnp.result_type(alpha, n, float)
    alpha, n = jnp.broadcast_arrays(alpha.astype(dtype), n.astype(dtype))
    if alpha.ndim == 0:
        return integral(alpha, n)
    out = jax.lax.map(lambda pair: integral(*pair), (alpha.ravel(), n.ravel()))
    return out.reshape(alpha.shape + out.shape[1:])


def _forward_derivative(integral):
    """``integral(alpha, n)`` whose derivative is computed in forward mode with its value (two tangents through the
    loop over the table's cosines), and only applied to the tangents after.

    A solver linearises its residual (``jax.linearize``): through the loop that keeps every node's intermediate
    values for the linear map, 128 x 128 nodes x 64 cosines of them for R_int; measured, R_int's linearisation
    and two tangents 285 ms against its forward Jacobian's 26 ms (and 5.6 ms for the value). With this rule the
    solver's linear map is the 2-column Jacobian, computed in its primal pass."""
    both = jax.jacfwd(lambda a, n: (integral(a, n),) * 2, argnums=(0, 1), has_aux=True)

    @jax.custom_jvp
    def wrapped(alpha, n):
        return integral(alpha, n)

    @wrapped.defjvp
    def wrapped_jvp(primals, tangents):
        (by_alpha, by_n), value = both(*primals)
        t_alpha, t_n = tangents
        return value, by_alpha * t_alpha + by_n * t_n

    return wrapped


def transmittance_table(alpha: ArrayLike, n: ArrayLike) -> Array:
    """T at the table's 64 cosines (the last axis), for GGX roughness alpha > 0 and index n > 1."""
    return _per_value(_transmittance_table_forward, alpha, n)


def internal_reflectance(alpha: ArrayLike, n: ArrayLike) -> Array:
    """R_int = 2 mean over the table's cosines of mu R(mu), R at the index 1/n (from inside the coat)."""
    return _per_value(_internal_reflectance_forward, alpha, n)


def _facets(mu: Array, alpha: Array, size: int) -> tuple[Array, ...]:
    """For one of the table's incidences mu and each node: sin_i, the visible facet (m_x, m_y, m_z), its weight and
    c = its cosine with the incidence."""
    mx, my, mz, weight = _visible_normals(mu[None], alpha, size)
    mx, my, mz = mx[0], my[0], mz[0]
    sin_i = jnp.sqrt(1.0 - mu * mu)
    return sin_i, mx, my, mz, weight, mx * sin_i + mz * mu


def _over_incidences(row, alpha: Array) -> Array:
    """``row(mu)`` for each of the table's cosines, one after another: a row of nodes stays in the cache, which
    makes the derivative ~5x cheaper than the whole table's at once (38 -> 7 ms for R_int's)."""
    return jax.lax.map(row, jnp.asarray(_table_cosines(), alpha.dtype))


def _transmittance_table(alpha: Array, n: Array) -> Array:
    def row(mu):
        sin_i, mx, my, mz, weight, c = _facets(mu, alpha, TRANSMITTANCE_NODES)
        cos_t = -_root(1.0 - (1.0 - c * c) / (n * n))
        scale = c / n + cos_t
        ox, oy, oz = mx * scale - sin_i / n, my * scale, mz * scale - mu / n
        g1 = _smith_g1(ox, oy, oz, cos_t, alpha)
        return jnp.sum(jnp.where(oz < 0, g1 * fresnel_transmittance(c, n), 0.0) * weight)

    return _over_incidences(row, alpha)


def _internal_reflectance(alpha: Array, n: Array) -> Array:
    def row(mu):
        sin_i, mx, my, mz, weight, c = _facets(mu, alpha, REFLECTANCE_NODES)
        ox, oy, oz = 2.0 * c * mx - sin_i, 2.0 * c * my, 2.0 * c * mz - mu
        g1 = _smith_g1(ox, oy, oz, c, alpha)
        return mu * jnp.sum(jnp.where(oz > 0, g1 * fresnel(c, 1.0 / n), 0.0) * weight)

    return 2.0 * jnp.mean(_over_incidences(row, alpha))


_transmittance_table_forward = _forward_derivative(_transmittance_table)
_internal_reflectance_forward = _forward_derivative(_internal_reflectance)


def interpolate(table: Array, cos: ArrayLike) -> Array:
    """The table's value at cos in [0, 1], linear between its nodes (as Mitsuba's lerp_gather); the table's leading
    axes broadcast against cos's."""
    x = jnp.clip(jnp.asarray(cos), 0.0, 1.0) * (TABLE_SIZE - 1)
    shape = jnp.broadcast_shapes(table.shape[:-1], x.shape)
    x = jnp.broadcast_to(x, shape)
    index = jnp.minimum(jnp.floor(x), TABLE_SIZE - 2).astype(jnp.int32)
    table = jnp.broadcast_to(table, shape + table.shape[-1:])
    low = jnp.take_along_axis(table, index[..., None], axis=-1)[..., 0]
    high = jnp.take_along_axis(table, index[..., None] + 1, axis=-1)[..., 0]
    return low + (x - index) * (high - low)


def rough_coat_factor(cos_i: ArrayLike, cos_o: ArrayLike, alpha: ArrayLike, n: ArrayLike) -> Array:
    """T(cos_i) T(cos_o) / (n^2 (1 - R_int)): the factor on Lambert's kd/pi under a rough GGX coat."""
    n = jnp.asarray(n)
    table = transmittance_table(alpha, n)
    return interpolate(table, cos_i) * interpolate(table, cos_o) / (n * n * (1.0 - internal_reflectance(alpha, n)))
