"""Beckmann's facet-slope distribution, peak-normalized as Blinn normalizes D1-D3.

References:
    Beckmann, P. & Spizzichino, A. (1963). The Scattering of Electromagnetic
    Waves from Rough Surfaces. Pergamon.
    Cook, R. L. & Torrance, K. E. (1982). A reflectance model for computer
    graphics. ACM TOG 1(1), 7-24 (D = exp(-tan^2 a / m^2) / (m^2 cos^4 a)).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip, sin_squared

# exp(-1000) / cos^4 underflows for every cos >= 1e-15 / m: the value there is 0 to the last bit.
_NEGLIGIBLE_EXPONENT = 1000.0
_NEGLIGIBLE_COS_M = 1e-15


def d_beckmann(cos_nh: ArrayLike, m: ArrayLike) -> Array:
    """D = exp(-tan^2(alpha) / m^2) / cos^4(alpha), peak-normalized (D = 1 at N.H = 1).

    m is the root-mean-square facet slope. D = pi m^2 D_Beckmann, with D_Beckmann the
    area-normalized distribution of Cook & Torrance (1982) and of Mitsuba 3's
    ``distribution="beckmann"`` with alpha = m: a renderer's amplitude absorbs the pi m^2.

    tan^2 is (1 - c)(1 + c) / c^2 (no cancellation near N.H = 1). Where the exponent is below
    -1000 the value underflows to 0 in every dtype, so it is 0 there exactly and so is its gradient
    (double-``where``: no 0 * inf from 1/c^4 at N.H = 0). Domain: N.H in [0, 1] (clipped), m > 0.
    """
    cos_nh, m = jnp.asarray(cos_nh), jnp.asarray(m)
    cos = clip(cos_nh, 0.0, 1.0)
    cos_m = cos * m
    vanishing = cos_m < _NEGLIGIBLE_COS_M
    safe_cos_m = jnp.where(vanishing, 1.0, cos_m)
    exponent = sin_squared(cos) / (safe_cos_m * safe_cos_m)
    vanishing = vanishing | (exponent > _NEGLIGIBLE_EXPONENT)
    safe_cos = jnp.where(vanishing, 1.0, cos)
    value = jnp.exp(-jnp.where(vanishing, 0.0, exponent)) / safe_cos**4
    return jnp.where(vanishing, 0.0, value)
