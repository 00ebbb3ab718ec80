"""Burley's (Disney) diffuse reflection, as Mitsuba 3's ``principled`` evaluates it.

    f = kd / pi * [(1 - F_L / 2)(1 - F_E / 2) + R_r (F_L + F_E + F_L F_E (R_r - 1))]
    F_x = (1 - N.x)^5,   R_r = 2 r_d (E.H)^2

The first factor darkens the surface towards grazing light and view (0.25 of Lambert with both on the
horizon); the retro-reflection term R_r, from the roughness r_d in [0, 1], brightens it where light and
view come back together at grazing. r_d = 0 is not Lambert: the darkening stays.

References:
    Burley, B. (2012). Physically-based shading at Disney. SIGGRAPH course notes (section 5.3).
    Burley, B. (2015). Extending the Disney BRDF to a BSDF with integrated subsurface scattering (the split
    into f_diff and f_retro). Mitsuba 3, src/bsdfs/principledhelpers.h.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._schlick import schlick_weight


def burley_factor(n_dot_l: ArrayLike, n_dot_e: ArrayLike, e_dot_h: ArrayLike, r_d: ArrayLike) -> Array:
    """f_diff + f_retro, the factor on Lambert's kd/pi (a polynomial: finite gradients everywhere)."""
    f_l, f_e = schlick_weight(n_dot_l), schlick_weight(n_dot_e)
    retro = 2.0 * jnp.asarray(r_d) * jnp.asarray(e_dot_h) ** 2
    return (1.0 - 0.5 * f_l) * (1.0 - 0.5 * f_e) + retro * (f_l + f_e + f_l * f_e * (retro - 1.0))
