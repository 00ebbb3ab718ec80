"""Trowbridge and Reitz's ellipsoidal facet distribution, in Blinn's form.

References:
    Trowbridge, T. S. & Reitz, K. P. (1975). Average irregularity representation
    of a rough surface for ray reflection. JOSA 65(5), 531-536.
    Blinn, J. F. (1977). Models of light reflection for computer synthesized
    pictures. SIGGRAPH '77, 192-198 (D3).
    Walter, B. et al. (2007). Microfacet models for refraction through rough
    surfaces. EGSR '07 (the same distribution as "GGX").
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip, sin_squared


def d_trowbridge_reitz(cos_nh: ArrayLike, c3: ArrayLike) -> Array:
    """Blinn's D3 = (c3^2 / ((N.H)^2 (c3^2 - 1) + 1))^2, peak-normalized (D3 = 1 at N.H = 1).

    c3 is the eccentricity of the ellipsoidal facets: 0 for a mirror, 1 for a
    fully diffuse lobe (D3 = 1 everywhere). D3 = pi c3^2 D_GGX(alpha_GGX = c3),
    with D_GGX the area-normalized GGX distribution of Walter et al. (2007):
    a renderer's GGX alpha is c3 and its amplitude absorbs the pi c3^2.
    Half maximum at beta with c3^2 = (cos^2 beta - 1) / (cos^2 beta - sqrt 2).

    Evaluated as (c3^2 / (c^2 c3^2 + (1 - c)(1 + c)))^2: every term is
    non-negative, so there is no cancellation near N.H = 1 or c3 -> 0.
    Domain: N.H in [0, 1] (clipped), 0 < c3 <= 1.
    """
    cos_nh, c3 = jnp.asarray(cos_nh), jnp.asarray(c3)
    cos = clip(cos_nh, 0.0, 1.0)
    c3_sq = c3 * c3
    ratio = c3_sq / (cos * cos * c3_sq + sin_squared(cos))
    return ratio * ratio


def d_trowbridge_reitz_aniso(h: ArrayLike, c3_u: ArrayLike, c3_v: ArrayLike) -> Array:
    """Anisotropic Trowbridge-Reitz (GGX), peak-normalized: D = 1 / (hx^2/c3_u^2 + hy^2/c3_v^2 + hz^2)^2.

    ``h`` is the half vector (..., 3) in the local frame: tangent = x axis (phi = 0, where the
    roughness is c3_u), bitangent = y (c3_v), normal = z. D = pi c3_u c3_v D_GGX(alpha_u = c3_u,
    alpha_v = c3_v), Mitsuba 3's anisotropic ``roughconductor``; D equals D3 when c3_u = c3_v.
    Every term of the denominator is non-negative: no cancellation. Domain: |h| = 1, hz >= 0,
    0 < c3_u, c3_v <= 1.
    """
    h = jnp.asarray(h)
    return _d_aniso(h[..., 0], h[..., 1], clip(h[..., 2], 0.0, 1.0), jnp.asarray(c3_u), jnp.asarray(c3_v))


def _d_aniso(h_x: Array, h_y: Array, h_z: Array, c3_u: Array, c3_v: Array) -> Array:
    s = (h_x / c3_u) ** 2 + (h_y / c3_v) ** 2 + h_z * h_z
    return 1.0 / (s * s)
