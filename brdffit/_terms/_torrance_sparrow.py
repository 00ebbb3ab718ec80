"""Torrance and Sparrow's Gaussian facet distribution (Torrance & Sparrow 1967).

References:
    Torrance, K. E. & Sparrow, E. M. (1967). Theory for off-specular reflection
    from roughened surfaces. JOSA 57(9), 1105-1114.
    Blinn, J. F. (1977). Models of light reflection for computer synthesized
    pictures. SIGGRAPH '77, 192-198 (D2 = exp(-(alpha c2)^2)).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import arccos_squared, clip


def d_gaussian(cos_nh: ArrayLike, c2: ArrayLike) -> Array:
    """Blinn's D2 = exp(-(alpha c2)^2), alpha = arccos(N.H) in radians; D2 = 1 at alpha = 0.

    Note on c2: the source page calls c2 "the standard deviation" and says
    large values are dull, but with this formula a *large* c2 is *shiny*.
    brdffit follows the formula; the Gaussian's standard deviation in alpha is
    1 / (c2 sqrt 2). Half-maximum angle beta: c2 = sqrt(ln 2) / beta.

    Domain: N.H in [0, 1] (clipped), c2 > 0. Finite gradient at N.H = 1, where
    arccos itself has an infinite derivative (alpha^2 is evaluated as a series there).
    """
    cos_nh, c2 = jnp.asarray(cos_nh), jnp.asarray(c2)
    alpha_sq = arccos_squared(clip(cos_nh, 0.0, 1.0))
    return jnp.exp(-alpha_sq * c2 * c2)
