"""A diffuse body under a smooth dielectric coat, as Mitsuba 3's ``plastic`` evaluates it away from the mirror
direction (its specular reflection is a delta there, which no goniometer sample sees).

    f = kd / pi * (1 - F(cos_i, n)) (1 - F(cos_o, n)) / (n^2 (1 - F_dr,int(n)))

Light is refracted in through the coat (1 - F at the incidence), scattered by a Lambertian body of albedo kd,
refracted out (1 - F at the view, the 1/n^2 of the radiance's change of solid angle), and the light the
interface reflects back inside is scattered again: the geometric series 1 / (1 - F_dr,int) with F_dr,int the
interface's hemispherical reflectance from inside (Mitsuba's ``nonlinear`` = false: the series does not
involve kd, so f stays linear in kd). F_dr,int is the rational fit Mitsuba evaluates, which it attributes to
Egan & Hilgeman (1973).

References:
    Weidlich, A. & Wilkie, A. (2007). Arbitrarily layered micro-facet surfaces. GRAPHITE '07.
    Mitsuba 3, src/bsdfs/plastic.cpp and include/mitsuba/render/fresnel.h (fresnel_diffuse_reflectance).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._fresnel import fresnel_transmittance


def internal_diffuse_reflectance(n: ArrayLike) -> Array:
    """The hemispherical reflectance of a smooth interface of index n > 1 seen from inside, for diffuse light:
    0.6681 + 0.7099/n - 1.4399/n^2 + 0.0636 n (the fit at the index 1/n; 0.596 at n = 1.5)."""
    n = jnp.asarray(n)
    inverse = 1.0 / n
    return 0.6681 + inverse * (0.7099 - 1.4399 * inverse) + 0.0636 * n


def smooth_coat_factor(cos_i: ArrayLike, cos_o: ArrayLike, n: ArrayLike) -> Array:
    """(1 - F_i)(1 - F_o) / (n^2 (1 - F_dr,int)): the factor on Lambert's kd/pi under a smooth coat; 0 at
    grazing incidence or view (F = 1 there), finite with finite gradients everywhere for n >= 1."""
    n = jnp.asarray(n)
    through = fresnel_transmittance(cos_i, n) * fresnel_transmittance(cos_o, n)
    return through / (n * n * (1.0 - internal_diffuse_reflectance(n)))
