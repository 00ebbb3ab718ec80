"""Smith shadowing-masking for microfacet distributions: separable and height-correlated.

    G1(v) = 1 / (1 + Lambda(v));  separable G = G1(L) G1(E);  correlated G = 1 / (1 + Lambda(L) + Lambda(E))

    Trowbridge-Reitz (GGX):  Lambda = (-1 + sqrt(1 + alpha^2 tan^2 theta)) / 2
    Beckmann:                Lambda = (erf(a) - 1) / 2 + exp(-a^2) / (2 a sqrt(pi)),  a = 1 / (alpha tan theta)

For an anisotropic distribution alpha^2 tan^2 theta is (vx^2 alpha_u^2 + vy^2 alpha_v^2) / vz^2.
Mitsuba 3 evaluates the separable form (its ``roughconductor``, ``roughplastic``); pbrt-v4 the
correlated one. Mitsuba 3 evaluates the Beckmann G1 by Walter et al.'s rational approximation
(their eq. 27, within 0.35 %); brdffit evaluates the exact Lambda.

References:
    Smith, B. (1967). Geometrical shadowing of a random rough surface. IEEE TAP 15(5), 668-671.
    Walter, B. et al. (2007). Microfacet models for refraction through rough surfaces. EGSR '07.
    Heitz, E. (2014). Understanding the masking-shadowing function in microfacet-based BRDFs. JCGT 3(2).

Everything is computed as (N.v) Lambda(v), which stays finite at grazing (N.v -> 0), so the
BRDF's G / ((N.L)(N.E)) needs no division by a vanishing cosine.
"""

from __future__ import annotations

import math
from typing import Literal

import jax.numpy as jnp
from jax import Array
from jax.scipy.special import erfc
from jax.typing import ArrayLike

from ._numerics import clip, sin_squared

Distribution = Literal["trowbridge-reitz", "beckmann"]
_BECKMANN_A_NEGLIGIBLE = 30.0  # erfc(30) and exp(-900) underflow in float64: Lambda is 0 beyond


def cos_lambda(cos: Array, q: Array, distribution: Distribution) -> Array:
    """(N.v) Lambda(v), with q = alpha^2 sin^2(theta) (the projected roughness squared times sin^2).

    GGX: (-c + sqrt(c^2 + q)) / 2 written as q / (2 (c + sqrt(c^2 + q))): no cancellation as q -> 0.
    Beckmann: -c erfc(a) / 2 + sqrt(q) exp(-a^2) / (2 sqrt(pi)), a = c / sqrt(q); 0 beyond a = 30.
    """
    if distribution == "trowbridge-reitz":
        root = jnp.sqrt(cos * cos + q)
        denominator = cos + root
        zero = denominator == 0
        return jnp.where(zero, 0.0, q / (2.0 * jnp.where(zero, 1.0, denominator)))
    if distribution == "beckmann":
        zero_q = q <= 0
        r = jnp.sqrt(jnp.where(zero_q, 1.0, q))
        negligible = zero_q | (cos > _BECKMANN_A_NEGLIGIBLE * r)
        r = jnp.where(negligible, 1.0, r)
        a = jnp.where(negligible, 1.0, cos / r)
        value = -0.5 * cos * erfc(a) + r * jnp.exp(-a * a) / (2.0 * math.sqrt(math.pi))
        return jnp.where(negligible, 0.0, value)
    raise ValueError(f"distribution must be 'trowbridge-reitz' or 'beckmann', not {distribution!r}")


def _denominator(cos_l: Array, cos_e: Array, q_l: Array, q_e: Array, distribution: Distribution,
                 correlated: bool) -> Array:
    """(N.L)(N.E) / G: separable (N.L + (N.L) Lambda_L)(N.E + (N.E) Lambda_E); correlated
    (N.L)(N.E) + (N.E)(N.L) Lambda_L + (N.L)(N.E) Lambda_E. 0 only where G's limit is taken by the callers."""
    a_l, a_e = cos_lambda(cos_l, q_l, distribution), cos_lambda(cos_e, q_e, distribution)
    return (cos_l + a_l) * (cos_e + a_e) if not correlated else cos_l * cos_e + cos_e * a_l + cos_l * a_e


def _ratio(num: Array, den: Array) -> Array:
    zero = den == 0
    return jnp.where(zero, 0.0, num / jnp.where(zero, 1.0, den))


def smith_over_cosines(cos_l: Array, cos_e: Array, q_l: Array, q_e: Array, distribution: Distribution,
                       correlated: bool) -> Array:
    """G / ((N.L)(N.E)), finite wherever one cosine is positive (the separable form everywhere); +inf (zero
    gradient) where the correlated form's cosines are both 0. ``q`` = alpha^2 sin^2(theta) of each direction."""
    den = _denominator(cos_l, cos_e, q_l, q_e, distribution, correlated)
    zero = den == 0
    return jnp.where(zero, jnp.inf, 1.0 / jnp.where(zero, 1.0, den))


def smith_over_cos_e(cos_l: Array, cos_e: Array, q_l: Array, q_e: Array, distribution: Distribution,
                     correlated: bool) -> Array:
    """G / (N.E), what the intensity form needs: 0 where N.L = 0 (no light arrives), finite elsewhere."""
    return _ratio(cos_l, _denominator(cos_l, cos_e, q_l, q_e, distribution, correlated))


def _g(n_dot_l, n_dot_e, alpha, distribution, correlated):
    cos_l, cos_e = clip(jnp.asarray(n_dot_l), 0.0, 1.0), clip(jnp.asarray(n_dot_e), 0.0, 1.0)
    alpha_sq = jnp.square(jnp.asarray(alpha))
    den = _denominator(cos_l, cos_e, alpha_sq * sin_squared(cos_l), alpha_sq * sin_squared(cos_e), distribution,
                       correlated)
    return _ratio(cos_l * cos_e, den)


def g_smith(n_dot_l: ArrayLike, n_dot_e: ArrayLike, alpha: ArrayLike, *,
            distribution: Distribution = "trowbridge-reitz") -> Array:
    """Separable Smith G = G1(L) G1(E), as Mitsuba 3 evaluates it, for an isotropic distribution.

    ``alpha`` is the distribution's roughness: c3 for Trowbridge-Reitz (GGX alpha), m for Beckmann.
    G1 for GGX is 2c / (c + sqrt(c^2 + alpha^2 (1 - c^2))), exactly. G = 0 at grazing (N.L or
    N.E = 0), 1 at normal incidence and as alpha -> 0. Domain: cosines in [0, 1] (clipped), alpha > 0.
    """
    return _g(n_dot_l, n_dot_e, alpha, distribution, correlated=False)


def g_smith_correlated(n_dot_l: ArrayLike, n_dot_e: ArrayLike, alpha: ArrayLike, *,
                       distribution: Distribution = "trowbridge-reitz") -> Array:
    """Height-correlated Smith G = 1 / (1 + Lambda(L) + Lambda(E)) (Heitz 2014; pbrt-v4).

    Never below the separable G (their ratio is (1 + Lambda_L)(1 + Lambda_E) / (1 + Lambda_L + Lambda_E)).
    Same arguments and domain as :func:`g_smith`.
    """
    return _g(n_dot_l, n_dot_e, alpha, distribution, correlated=True)
