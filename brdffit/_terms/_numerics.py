"""Small numerically careful helpers shared by the terms."""

from __future__ import annotations

import math

import jax.numpy as jnp
from jax import Array


def sin_squared(cos: Array) -> Array:
    """1 - cos^2 as (1 - cos)(1 + cos): exact subtraction, no cancellation near cos = 1."""
    return (1.0 - cos) * (1.0 + cos)


def power(base: Array, exponent: Array) -> Array:
    """base ** exponent for base in [0, 1], exponent >= 0, with 0 ** 0 = 1.

    Double-``where``: the logarithm only ever sees a positive base, so the
    gradient with respect to the exponent is finite (zero) at base = 0.
    """
    zero = base == 0
    inside = jnp.exp(exponent * jnp.log(jnp.where(zero, 1.0, base)))
    return jnp.where(zero, jnp.where(exponent == 0, 1.0, 0.0), inside)


# arccos(1 - u)^2 = 2 sum_k (2u)^k / (k^2 C(2k, k)), from arcsin(x)^2 = 1/2 sum (2x)^2k / (k^2 C(2k, k)).
_ACOS_SQ_COEFFS = tuple(2.0 * 2.0**k / (k * k * math.comb(2 * k, k)) for k in range(1, 10))
_ACOS_SERIES_BELOW = 1e-2  # term ratio ~u/2: nine terms reach 1e-19 relative here


def arccos_squared(cos: Array) -> Array:
    """arccos(cos)^2 with a finite derivative at cos = 1 (where arccos' is infinite).

    Near cos = 1 a power series in u = 1 - cos (d/du = 2 there); elsewhere
    atan2(sqrt((1 - c)(1 + c)), c), evaluated on a safe argument (double-``where``).
    """
    u = 1.0 - cos
    near = u < _ACOS_SERIES_BELOW
    u_near = jnp.where(near, u, 0.0)
    series = jnp.zeros_like(u)
    for coeff in reversed(_ACOS_SQ_COEFFS):
        series = (series + coeff) * u_near
    cos_far = jnp.where(near, 0.0, cos)
    alpha = jnp.arctan2(jnp.sqrt(sin_squared(cos_far)), cos_far)
    return jnp.where(near, series, alpha * alpha)


def clip(x: Array, lower: float, upper: float) -> Array:
    """Clamp to [lower, upper] keeping the full gradient *at* the bounds.

    ``jnp.clip`` halves the gradient where x equals a bound exactly (a tie in
    min/max), which would halve dD/d(N.H) exactly at the specular peak.
    """
    return jnp.where(x > upper, upper, jnp.where(x < lower, lower, x))
