"""The exact Fresnel reflectance of unpolarized light at a conductor (complex index n - ik).

References:
    Born, M. & Wolf, E. (1999). Principles of Optics, 7th ed., section 14.2.
    Pharr, M., Jakob, W. & Humphreys, G. (2016). Physically Based Rendering, 3rd ed., 8.2.1
    (the a^2 + b^2 form used by pbrt and Mitsuba 3's ``fresnel_conductor``).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip, sin_squared


def _safe_sqrt(x: Array) -> Array:
    zero = x <= 0
    return jnp.where(zero, 0.0, jnp.sqrt(jnp.where(zero, 1.0, x)))


def fresnel_conductor(c: ArrayLike, n: ArrayLike, k: ArrayLike) -> Array:
    """F = (Rs + Rp) / 2 for the complex relative index n - ik, c = E.H the cosine of incidence.

    With s^2 = 1 - c^2, t = n^2 - k^2 - s^2, a^2 + b^2 = sqrt(t^2 + 4 n^2 k^2), a^2 - b^2 = t:

        Rs = ((a - c)^2 + b^2) / ((a + c)^2 + b^2)
        Rp = Rs ((a c - s^2)^2 + c^2 b^2) / ((a c + s^2)^2 + c^2 b^2)

    the sums-of-squares form of Rs and Rp (no cancellation: both are sums of non-negative terms),
    with a^2 and b^2 each taken from whichever of (w + t)/2 and 2 n^2 k^2 / (w - t) does not cancel.
    k = 0 gives :func:`brdffit.fresnel` (a = g); c = 0 gives 1; c = 1 gives ((n-1)^2 + k^2) / ((n+1)^2 + k^2).
    Aluminium at 550 nm is about n = 0.96, k = 6.69; gold at 600 nm n = 0.27, k = 2.78 (Mitsuba 3's tables).
    Domain: c in [0, 1] (clipped), n > 0, k >= 0.
    """
    c, n, k = jnp.asarray(c), jnp.asarray(n), jnp.asarray(k)
    c = clip(c, 0.0, 1.0)
    s_sq = sin_squared(c)
    t = (n - 1.0) * (n + 1.0) - k * k + c * c
    two_nk_sq = 2.0 * (n * k) ** 2
    w = _safe_sqrt(t * t + 2.0 * two_nk_sq)
    positive = t >= 0
    w_plus_t = w + jnp.abs(t)  # (w - |t|) / 2 cancels: it is 2 n^2 k^2 / (w + |t|)
    big = 0.5 * w_plus_t
    zero = two_nk_sq == 0  # (not w + |t| == 0: a tiny w would overflow the quotient's gradient)
    small = jnp.where(zero, 0.0, two_nk_sq / jnp.where(zero, 1.0, w_plus_t))
    a_sq = jnp.where(positive, big, small)
    b_sq = jnp.where(positive, small, big)
    a = _safe_sqrt(a_sq)
    rs_num, rs_den = (a - c) ** 2 + b_sq, (a + c) ** 2 + b_sq
    ac = a * c
    rp_num, rp_den = (ac - s_sq) ** 2 + c * c * b_sq, (ac + s_sq) ** 2 + c * c * b_sq
    corner = rs_den == 0  # c = 0 with n = 1, k = 0: the grazing value
    rs = jnp.where(corner, 1.0, rs_num / jnp.where(corner, 1.0, rs_den))
    rp_ratio = jnp.where(corner, 1.0, rp_num / jnp.where(corner, 1.0, rp_den))
    return 0.5 * rs * (1.0 + rp_ratio)
