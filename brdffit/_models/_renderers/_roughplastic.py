"""Mitsuba 3's ``roughplastic`` BSDF with the GGX distribution: a diffuse body under a rough dielectric coat.

    f = kd / pi * T(cos_i) T(cos_o) / (n^2 (1 - R_int)) + ks F(L.H, n) D_GGX(alpha) G1(L) G1(V) / (4 N.L N.V)

kd is Mitsuba's ``diffuse_reflectance``, ks its ``specular_reflectance``, alpha (brdffit's ``c3``) its ``alpha``
and n its ``int_ior / ext_ior``; T and R_int are the rough interface's transmittance and internal reflectance
(brdffit._terms._rough_coat), ``nonlinear`` false (the internal reflections do not involve kd).

Reference:
    Mitsuba 3, src/bsdfs/roughplastic.cpp (the evaluation this module follows).
"""

from __future__ import annotations

from jax import Array

from ..._terms._fresnel import fresnel
from ..._terms._geometry import Geometry
from ..._terms._numerics import sin_squared
from ..._terms._rough_coat import rough_coat_factor
from ..._terms._smith import smith_over_cosines
from ._common import d_ggx


def roughplastic_diffuse(alpha: Array, n: Array, geom: Geometry) -> Array:
    """The diffuse part per unit kd [1/sr]."""
    return rough_coat_factor(geom.n_dot_l, geom.n_dot_e, alpha, n) / 3.141592653589793


def roughplastic_specular(alpha: Array, n: Array, geom: Geometry) -> Array:
    """The coat's reflection per unit ks, F D G / (4 N.L N.V) [1/sr], Smith's G separable as Mitsuba's."""
    a2 = alpha * alpha
    g_over = smith_over_cosines(geom.n_dot_l, geom.n_dot_e, a2 * sin_squared(geom.n_dot_l),
                                a2 * sin_squared(geom.n_dot_e), "trowbridge-reitz", False)
    return fresnel(geom.e_dot_h, n) * d_ggx(geom.n_dot_h, alpha) * g_over / 4.0
