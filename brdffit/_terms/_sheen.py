"""The sheen of fabrics: Estevez & Kulla's "Charlie" distribution of fibres, with the smooth visibility term of
Neubelt & Pettineo, as MaterialX's ``sheen_bsdf`` (mode conty_kulla) evaluates it.

    f_sheen = ks_s * D(theta_h) / (4 (N.L + N.E - N.L N.E)),   D = (2 + 1/r) sin(theta_h)^(1/r) / (2 pi)

r in (0, 1]: small r puts the fibres' reflection at grazing half-vectors (the rim of a velvet), r = 1 spreads it.
No Fresnel or shadowing term (both 1). glTF's KHR_materials_sheen uses the same D with a fitted visibility term;
the two agree within a few percent except towards grazing.

References:
    Estevez, A. C. & Kulla, C. (2017). Production friendly microfacet sheen BRDF. SIGGRAPH course notes.
    Neubelt, D. & Pettineo, M. (2013). Crafting a next-gen material pipeline for The Order: 1886. SIGGRAPH course.
    MaterialX, libraries/pbrlib/genglsl/lib/mx_microfacet_sheen.glsl (the evaluation this module follows).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import sin_squared


def d_charlie(n_dot_h: ArrayLike, r: ArrayLike) -> Array:
    """(2 + 1/r) (sin theta_h)^(1/r) / (2 pi), for r > 0; 0 at theta_h = 0 with finite gradients (the double-where
    pattern: the logarithm never sees 0)."""
    r = jnp.asarray(r)
    sin2 = sin_squared(jnp.asarray(n_dot_h))
    positive = sin2 > 0
    power = jnp.exp((0.5 / r) * jnp.log(jnp.where(positive, sin2, 1.0)))
    return (2.0 + 1.0 / r) * jnp.where(positive, power, 0.0) / (2.0 * math.pi)


def sheen_visibility(n_dot_l: ArrayLike, n_dot_e: ArrayLike) -> Array:
    """1 / (4 (N.L + N.E - N.L N.E)): finite unless light and view are both on the horizon (+inf there, with a zero
    gradient)."""
    n_dot_l, n_dot_e = jnp.asarray(n_dot_l), jnp.asarray(n_dot_e)
    denominator = 4.0 * (n_dot_l + n_dot_e - n_dot_l * n_dot_e)
    zero = denominator <= 0
    return jnp.where(zero, jnp.inf, 1.0 / jnp.where(zero, 1.0, denominator))
