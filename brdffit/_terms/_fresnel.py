"""The exact Fresnel reflectance of unpolarized light at a dielectric interface.

References:
    Cook, R. L. & Torrance, K. E. (1982). A reflectance model for computer
    graphics. ACM TOG 1(1), 7-24 (the form in c = E.H and g used here).
    Blinn, J. F. (1977). Models of light reflection for computer synthesized
    pictures. SIGGRAPH '77, 192-198.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip


def fresnel(c: ArrayLike, n: ArrayLike) -> Array:
    """F = 1/2 (g-c)^2/(g+c)^2 [1 + (c(g+c)-1)^2 / (c(g-c)+1)^2], g^2 = n^2 + c^2 - 1.

    c = E.H = L.H is the cosine of the angle of incidence on the facet, n the
    relative refractive index (real). F = 1 at c = 0 (grazing) for every n > 1;
    F((n-1)^2/(n+1)^2) at c = 1; n = 1.5 gives 0.04, n = 200 gives 0.980.

    g - c is evaluated as (n - 1)(n + 1) / (g + c), which does not cancel as
    n -> 1. At the corner c = 0, n = 1 (where the limit depends on the path)
    F is 1, the grazing value. Domain: c in [0, 1] (clipped), n >= 1.
    """
    c, n = jnp.asarray(c), jnp.asarray(n)
    c = clip(c, 0.0, 1.0)
    n_sq_minus_1 = (n - 1.0) * (n + 1.0)
    g_sq = n_sq_minus_1 + c * c
    corner = g_sq <= 0
    g = jnp.sqrt(jnp.where(corner, 1.0, g_sq))
    g_plus_c = g + c
    g_minus_c = n_sq_minus_1 / g_plus_c
    perpendicular = (g_minus_c / g_plus_c) ** 2
    parallel_over_perpendicular = ((c * g_plus_c - 1.0) / (c * g_minus_c + 1.0)) ** 2
    value = 0.5 * perpendicular * (1.0 + parallel_over_perpendicular)
    return jnp.where(corner, 1.0, value)


def fresnel_transmittance(c: ArrayLike, n: ArrayLike) -> Array:
    """1 - F, the fraction transmitted, as 2 c g [1 / (g + c)^2 + n^2 / (n^2 c + g)^2] (the s and p parts,
    4 c g / (g + c)^2 and 4 n^2 c g / (n^2 c + g)^2, averaged): no cancellation near grazing, where F -> 1.

    0 where g^2 = n^2 + c^2 - 1 <= 0 (total internal reflection for n < 1, and the corner c = 0, n = 1)."""
    c, n = jnp.asarray(c), jnp.asarray(n)
    c = clip(c, 0.0, 1.0)
    g_sq = (n - 1.0) * (n + 1.0) + c * c
    corner = g_sq <= 0
    g = jnp.sqrt(jnp.where(corner, 1.0, g_sq))
    n_sq = n * n
    value = 2.0 * c * g * (1.0 / (g + c) ** 2 + n_sq / (n_sq * c + g) ** 2)
    return jnp.where(corner, 0.0, value)
