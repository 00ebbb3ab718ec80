"""Mitsuba 3's ``principled`` BSDF in reflection (Burley's Disney BRDF), without sheen, clearcoat, specular tint,
transmission, flatness or anisotropy; Blender's Principled BSDF takes the same parameters (GGX distribution).

    f = (1 - metallic) base_color / pi (f_diff + f_retro) + F D_GGX(alpha) G / (4 N.L N.V)      [1/sr]
    f_diff  = (1 - F_L / 2) (1 - F_V / 2),        F_x = (1 - N.x)^5
    f_retro = R_r (F_L + F_V + F_L F_V (R_r - 1)), R_r = 2 roughness (V.H)^2
    F = (1 - metallic) F_dielectric(V.H, eta) + metallic (base_color + (1 - base_color) (1 - V.H)^5)
    alpha = max(0.001, roughness^2); G the separable Smith GGX term G1(L) G1(V)

``eta`` is the interface's index (Mitsuba's ``eta``, Blender's IOR); Mitsuba's ``specular`` is the same through
eta = 2 / (1 - sqrt(0.08 specular)) - 1.

References:
    Burley, B. (2012). Physically-based shading at Disney. SIGGRAPH course notes.
    Mitsuba 3, src/bsdfs/principled.cpp and principledhelpers.h (the evaluation this module follows).
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp
from jax import Array

from ..._terms._burley import burley_factor
from ..._terms._fresnel import fresnel
from ..._terms._geometry import Geometry
from ..._terms._numerics import sin_squared
from ..._terms._schlick import schlick_weight
from ..._terms._smith import smith_over_cosines
from ._common import d_ggx

PARAMETERS = ("base_color", "metallic", "roughness", "eta")
DEFAULTS = {"metallic": 0.0, "eta": 1.5}
ALPHA_MIN = 0.001


def eta_of_specular(specular: Array) -> Array:
    """Mitsuba's ``specular`` -> eta: 2 / (1 - sqrt(0.08 specular)) - 1."""
    return 2.0 / (1.0 - jnp.sqrt(0.08 * specular)) - 1.0


def burley_diffuse(roughness: Array, geom: Geometry) -> Array:
    """Burley's diffuse factor f_diff + f_retro (brdffit._terms._burley): the BRDF is base_color / pi times it."""
    return burley_factor(geom.n_dot_l, geom.n_dot_e, geom.e_dot_h, roughness)


def principled_specular(p: Mapping[str, Array], geom: Geometry) -> Array:
    """The specular lobe F D G / (4 N.L N.V) [1/sr]."""
    q = {**DEFAULTS, **p}
    roughness, metallic, base = q["roughness"], q["metallic"], q["base_color"]
    alpha = jnp.maximum(ALPHA_MIN, roughness * roughness)
    a2 = alpha * alpha
    g_over = smith_over_cosines(geom.n_dot_l, geom.n_dot_e, a2 * sin_squared(geom.n_dot_l),
                                a2 * sin_squared(geom.n_dot_e), "trowbridge-reitz", False)
    w_h = schlick_weight(geom.e_dot_h)
    f = (1.0 - metallic) * fresnel(geom.e_dot_h, q["eta"]) + metallic * (base + (1.0 - base) * w_h)
    return f * d_ggx(geom.n_dot_h, alpha) * g_over / 4.0


def principled_brdf(p: Mapping[str, Array], geom: Geometry) -> Array:
    """Mitsuba 3 ``principled``'s BRDF [1/sr] of one channel; ``p`` holds :data:`PARAMETERS`."""
    q = {**DEFAULTS, **p}
    diffuse = (1.0 - q["metallic"]) * q["base_color"] / jnp.pi * burley_diffuse(q["roughness"], geom)
    return diffuse + principled_specular(q, geom)
