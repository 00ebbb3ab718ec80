"""Phong's cosine-power highlight (Phong 1975) and Blinn's half-vector form of it.

References:
    Phong, B. T. (1975). Illumination for computer generated pictures.
    Communications of the ACM 18(6), 311-317.
    Blinn, J. F. (1977). Models of light reflection for computer synthesized
    pictures. SIGGRAPH '77, 192-198 (D1 = (N.H)^n).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip, power


def d_phong(cos_nh: ArrayLike, shininess: ArrayLike) -> Array:
    """Blinn's D1 = (N.H)^shininess, peak-normalized (D1 = 1 at N.H = 1).

    Domain: N.H in [0, 1] (clipped), shininess >= 0. At N.H = 0 the value is
    0 (1 when shininess = 0) and the gradients are finite.
    Half-maximum angle beta: shininess = -ln 2 / ln cos(beta).
    """
    cos_nh, shininess = jnp.asarray(cos_nh), jnp.asarray(shininess)
    return power(clip(cos_nh, 0.0, 1.0), shininess)


def phong_lobe(cos_re: ArrayLike, shininess: ArrayLike) -> Array:
    """Phong's original lobe (R.E)^shininess with R the mirror of L about N; 0 behind R."""
    return power(clip(jnp.asarray(cos_re), 0.0, 1.0), jnp.asarray(shininess))
