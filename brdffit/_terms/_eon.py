"""EON, the energy-preserving Oren-Nayar diffuse reflection (OpenPBR Surface 1.1's base, MaterialX's
``oren_nayar_diffuse_bsdf`` with energy compensation, Blender's Principled "Diffuse Roughness").

    f = kd/pi A (1 + r s/t)                                       (Fujii's Oren-Nayar, single scattering)
      + kd_ms/pi (1 - E(mu_i)) (1 - E(mu_o)) / (1 - E_avg)        (the multiple scattering it lacks)

    s = L.E - mu_i mu_o,  s/t = s / max(mu_i, mu_o) where s > 0, else s;  A = 1 / (1 + c1 r)
    E(mu) = A + r A G(mu) / pi,  G(mu) = sin(acos mu - sin mu) + 2/3 (sin/mu (1 - sin^3) - sin),  sin = sqrt(1 - mu^2)
    E_avg = A (1 + c2 r),  c1 = 1/2 - 2/(3 pi),  c2 = 2/3 - 28/(15 pi)
    kd_ms = kd^2 E_avg / (1 - kd (1 - E_avg))

r = r_d in [0, 1]; r = 0 is Lambert. With kd = 1 the surface reflects all the light at every incidence (the
white furnace), which Oren-Nayar alone does not. The multiple-scattering albedo kd_ms is not linear in kd.

The subtractions that vanish at r = 0, at mu = 0 and at mu = 1 are evaluated in cancelled forms:
1 - E(mu) = r A (c1 - G/pi), 1 - E_avg = r A (c1 - c2), sin/mu (1 - sin^3) = sin mu (1 + sin + sin^2)/(1 + sin).
At the double horizon (mu_i = mu_o = 0), where s/t has no limit, s/t is taken as 0.

References:
    Portsmouth, J., Kutz, P., Hill, S. (2025). EON: A practical energy-preserving rough diffuse BRDF.
    Journal of Computer Graphics Techniques 14(1). The OpenPBR Surface 1.1 specification; MaterialX
    libraries/pbrlib/genglsl/lib/mx_microfacet_diffuse.glsl (mx_oren_nayar_compensated_diffuse).
    Fujii, Y. (2013). A tiny improvement of Oren-Nayar reflectance model.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import sin_squared

C1 = 0.5 - 2.0 / (3.0 * math.pi)
C2 = 2.0 / 3.0 - 28.0 / (15.0 * math.pi)


def _fujii_g(mu: Array) -> Array:
    """G(mu) in its cancelled form; the square root's gradient is kept finite (zero) at mu = 1."""
    s2 = sin_squared(mu)
    positive = s2 > 0
    sin = jnp.where(positive, jnp.sqrt(jnp.where(positive, s2, 1.0)), 0.0)
    angle = jnp.arctan2(sin, mu)
    return sin * (angle - sin * mu) + (2.0 / 3.0) * (sin * mu * (1.0 + sin + s2) / (1.0 + sin) - sin)


def fon_albedo(mu: ArrayLike, r_d: ArrayLike) -> Array:
    """E(mu): the directional albedo of Fujii's Oren-Nayar (1 at mu = 0; A at mu = 1)."""
    r = jnp.asarray(r_d)
    a = 1.0 / (1.0 + C1 * r)
    return a + r * a * _fujii_g(jnp.asarray(mu)) / math.pi


def fon_albedo_complement(mu: ArrayLike, r_d: ArrayLike) -> Array:
    """1 - E(mu) without the cancellation: r A (c1 - G(mu)/pi)."""
    r = jnp.asarray(r_d)
    return r / (1.0 + C1 * r) * (C1 - _fujii_g(jnp.asarray(mu)) / math.pi)


def fon_average_albedo(r_d: ArrayLike) -> Array:
    """E_avg = 2 int_0^1 E(mu) mu dmu = A (1 + c2 r)."""
    r = jnp.asarray(r_d)
    return (1.0 + C2 * r) / (1.0 + C1 * r)


def multiple_scattering_ratio(kd: ArrayLike, r_d: ArrayLike) -> Array:
    """kd_ms / kd = kd E_avg / (1 - kd (1 - E_avg)): 1 at kd = 1, 0 at kd = 0."""
    kd, r = jnp.asarray(kd), jnp.asarray(r_d)
    return kd * fon_average_albedo(r) / (1.0 - kd * r * (C1 - C2) / (1.0 + C1 * r))


def multiple_scattering_albedo(kd: ArrayLike, r_d: ArrayLike) -> tuple[Array, Array]:
    """kd_ms = kd^2 E_avg / (1 - kd c) and its slope d kd_ms / d kd = E_avg kd (2 - kd c) / (1 - kd c)^2,
    c = 1 - E_avg = r A (c1 - c2)."""
    kd, r = jnp.asarray(kd), jnp.asarray(r_d)
    c = r * (C1 - C2) / (1.0 + C1 * r)
    avg, rest = fon_average_albedo(r), 1.0 - kd * c
    return kd * kd * avg / rest, avg * kd * (2.0 - kd * c) / (rest * rest)


def eon_lobes(n_dot_l: ArrayLike, n_dot_e: ArrayLike, l_dot_e: ArrayLike, r_d: ArrayLike) -> tuple[Array, Array]:
    """(single, multiple): f = kd/pi single + kd_ms/pi multiple; neither depends on kd."""
    mu_i, mu_o, r = jnp.asarray(n_dot_l), jnp.asarray(n_dot_e), jnp.asarray(r_d)
    s = jnp.asarray(l_dot_e) - mu_i * mu_o
    t = jnp.maximum(mu_i, mu_o)
    divide = (s > 0) & (t > 0)
    s_over_t = jnp.where(divide, s / jnp.where(divide, t, 1.0), jnp.where(s > 0, 0.0, s))
    a = 1.0 / (1.0 + C1 * r)
    single = a * (1.0 + r * s_over_t)
    multiple = r * a * (C1 - _fujii_g(mu_i) / math.pi) * (C1 - _fujii_g(mu_o) / math.pi) / (C1 - C2)
    return single, multiple


def eon_factor(n_dot_l: ArrayLike, n_dot_e: ArrayLike, l_dot_e: ArrayLike, kd: ArrayLike, r_d: ArrayLike) -> Array:
    """The factor on Lambert's kd/pi: f = kd/pi * eon_factor (1 at r_d = 0, for every kd)."""
    single, multiple = eon_lobes(n_dot_l, n_dot_e, l_dot_e, r_d)
    return single + multiple_scattering_ratio(kd, r_d) * multiple
