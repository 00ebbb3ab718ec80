"""MaterialX's physically based nodes (pbrlib), as its GLSL reference evaluates them in reflection.

Two graphs, the ones brdffit exports:
    dielectric:  layer(top = dielectric_bsdf(weight, tint, ior, roughness), base = oren_nayar_diffuse_bsdf(color))
    conductor:   add(conductor_bsdf(weight, ior = n, extinction = k, roughness), oren_nayar_diffuse_bsdf(color))

    top      = weight tint D F G2 comp / (4 N.L N.V),    layer = top + (1 - weight E(N.V) comp) base
    D        = alpha^2 / (pi ((N.H)^2 (alpha^2 - 1) + 1)^2)     (roughness = (alpha, alpha): passed as alpha)
    G2       = 2 N.L N.V / (N.V sqrt(alpha^2 + (1 - alpha^2) (N.L)^2) + N.L sqrt(alpha^2 + (1 - alpha^2) (N.V)^2))
    comp     = 1 + F_avg (1 - E_ss) / E_ss,  F_avg = F0 + (1 - F0) / 21   (Turquin 2019's energy compensation)
    E(mu)    = F0 A(mu, alpha) + B(mu, alpha),  E_ss = A + B   (MaterialX's rational fit of the GGX albedo)
    base     = color / pi   (oren_nayar_diffuse_bsdf at roughness 0 is Lambert)

F is the exact dielectric (or conductor, n - ik) Fresnel at V.H, F0 its value at normal incidence. One channel at
a time.

References:
    MaterialX Physically Based Shading Nodes specification, v1.39 (Academy Software Foundation).
    MaterialX, libraries/pbrlib/genglsl/lib/mx_microfacet_specular.glsl (mx_ggx_dir_albedo_analytic,
        mx_ggx_energy_compensation, mx_ggx_smith_G2) and mx_layer_bsdf.glsl.
    Turquin, E. (2019). Practical multiple scattering compensation for microfacet models. Technical report.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp
import numpy as np
from jax import Array

from ..._terms._fresnel import fresnel
from ..._terms._fresnel_conductor import fresnel_conductor
from ..._terms._geometry import Geometry
from ..._terms._schlick import normal_reflectance
from ._common import d_ggx

KINDS = ("dielectric", "conductor")
PARAMETERS = {"dielectric": ("base_color", "weight", "tint", "ior", "alpha"),
              "conductor": ("base_color", "weight", "n", "k", "alpha")}

# mx_ggx_dir_albedo_analytic: r = c0 + c1 x + c2 y + c3 x y + c4 x^2 + c5 y^2 + c6 x^2 y + c7 x y^2 + c8 x^2 y^2,
# (A, B) = clip(r[0:2] / r[2:4], 0, 1), x = N.V, y = alpha
_ALBEDO_FIT = np.array([
    [0.1003, 0.9345, 1.0, 1.0], [-0.6303, -2.323, -1.765, 0.2281], [9.748, 2.229, 8.263, 15.94],
    [-2.038, -3.748, 11.53, -55.83], [29.34, 1.424, 28.96, 13.08], [-8.245, -0.7684, -7.507, 41.26],
    [-26.44, 1.436, -36.11, 54.9], [19.99, 0.2913, 15.86, 300.2], [-5.448, 0.6286, 33.37, -285.1]])


def ggx_albedo_terms(n_dot_v: Array, alpha: Array) -> tuple[Array, Array]:
    """(A, B) of MaterialX's fit of the GGX directional albedo: E = F0 A + F90 B."""
    x, y = n_dot_v, alpha
    basis = (1.0, x, y, x * y, x * x, y * y, x * x * y, x * y * y, x * x * y * y)
    r = [sum(c * b for c, b in zip(_ALBEDO_FIT[:, j], basis)) for j in range(4)]
    return jnp.clip(r[0] / r[2], 0.0, 1.0), jnp.clip(r[1] / r[3], 0.0, 1.0)


def g2_correlated(n_dot_l: Array, n_dot_v: Array, alpha: Array) -> Array:
    """MaterialX's height-correlated Smith G2 (mx_ggx_smith_G2)."""
    a2 = alpha * alpha
    lambda_l = jnp.sqrt(a2 + (1.0 - a2) * n_dot_l * n_dot_l)
    lambda_v = jnp.sqrt(a2 + (1.0 - a2) * n_dot_v * n_dot_v)
    return 2.0 * n_dot_l * n_dot_v / (lambda_l * n_dot_v + lambda_v * n_dot_l)


def compensation(n_dot_v: Array, alpha: Array, f0: Array) -> Array:
    """mx_ggx_energy_compensation: 1 + F_avg (1 - E_ss) / E_ss."""
    a, b = ggx_albedo_terms(n_dot_v, alpha)
    return 1.0 + (f0 + (1.0 - f0) / 21.0) * (1.0 - (a + b)) / (a + b)


def dielectric_throughput(n_dot_v: Array, alpha: Array, f0: Array, weight: Array) -> Array:
    """What a dielectric_bsdf layer lets through to its base: 1 - weight E(N.V) comp."""
    a, b = ggx_albedo_terms(n_dot_v, alpha)
    return 1.0 - weight * (f0 * a + b) * compensation(n_dot_v, alpha, f0)


def materialx_brdf(kind: str, p: Mapping[str, Array], geom: Geometry) -> Array:
    """The BRDF [1/sr] of the ``kind`` graph (:data:`KINDS`) for one channel's :data:`PARAMETERS`."""
    if kind not in KINDS:
        raise ValueError(f"MaterialX graph kind {kind!r}: one of {', '.join(KINDS)}")
    alpha, weight = p["alpha"], p.get("weight", 1.0)
    nl, nv = geom.n_dot_l, geom.n_dot_e
    if kind == "dielectric":
        f0 = normal_reflectance(p["ior"])
        f = fresnel(geom.e_dot_h, p["ior"]) * p.get("tint", 1.0)
    else:
        f0 = fresnel_conductor(1.0, p["n"], p["k"])
        f = fresnel_conductor(geom.e_dot_h, p["n"], p["k"])
    comp = compensation(nv, alpha, f0)
    top = weight * d_ggx(geom.n_dot_h, alpha) * f * g2_correlated(nl, nv, alpha) * comp / (4.0 * nl * nv)
    base = p.get("base_color", 0.0) / jnp.pi
    if kind == "conductor":
        return top + base
    return top + dielectric_throughput(nv, alpha, f0, weight) * base
