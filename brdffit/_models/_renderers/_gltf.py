"""glTF 2.0 metallic-roughness, as its specification and the Khronos glTF Sample Viewer evaluate it.

    f = (1 - metallic) f_dielectric + metallic f_metal                          [1/sr]
    f_metal      = F(base_color) D V,               F(f0) = f0 + (1 - f0) (1 - |V.H|)^5
    f_dielectric = (1 - specular max(F_d)) base_color / pi + specular F_d D V,
                   F_d = F(min(f0(ior) specular_color, 1)),  f0(ior) = ((ior - 1) / (ior + 1))^2
    D = alpha^2 / (pi ((N.H)^2 (alpha^2 - 1) + 1)^2),   alpha = roughness^2
    V = 0.5 / (N.L sqrt((N.V)^2 (1 - alpha^2) + alpha^2) + N.V sqrt((N.L)^2 (1 - alpha^2) + alpha^2))

(V is the height-correlated Smith term over 4 N.L N.V.) ``ior`` is KHR_materials_ior (1.5 without it),
``specular`` and ``specular_color`` KHR_materials_specular (1 without it); max(F_d) is over the colour channels,
so ``specular_color_max`` is the largest channel's ``specular_color`` (the channel's own by default).
At metallic 0 and 1 this is the formula of docs/conventions.md §3b exactly; for a fractional metallic the
specification mixes the two BRDFs, so the diffuse is weighted by the dielectric's Fresnel term, not the mixed one.
One channel at a time: ``base_color`` and ``specular_color`` are that channel's value.

References:
    The Khronos Group (2021). glTF 2.0 Specification, Appendix B: BRDF Implementation.
    The Khronos Group. KHR_materials_ior and KHR_materials_specular extension specifications.
    KhronosGroup/glTF-Sample-Viewer, source/Renderer/shaders/brdf.glsl.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp
from jax import Array

from ..._terms._geometry import Geometry
from ..._terms._schlick import normal_reflectance, schlick_weight
from ._common import d_ggx

PARAMETERS = ("base_color", "metallic", "roughness", "ior", "specular", "specular_color", "specular_color_max")
DEFAULTS = {"metallic": 0.0, "ior": 1.5, "specular": 1.0, "specular_color": 1.0}


def visibility(n_dot_l: Array, n_dot_v: Array, alpha: Array) -> Array:
    """The height-correlated Smith term G / (4 N.L N.V) of the Sample Viewer (V_GGX)."""
    a2 = alpha * alpha
    ggxv = n_dot_l * jnp.sqrt(n_dot_v * n_dot_v * (1.0 - a2) + a2)
    ggxl = n_dot_v * jnp.sqrt(n_dot_l * n_dot_l * (1.0 - a2) + a2)
    total = ggxv + ggxl
    positive = total > 0
    return jnp.where(positive, 0.5 / jnp.where(positive, total, 1.0), 0.0)


def gltf_dielectric_parts(p: Mapping[str, Array], geom: Geometry) -> tuple[Array, Array]:
    """The dielectric BRDF as (its factor per unit base_color, its specular lobe): (1 - specular max(F_d)) / pi and
    specular F_d D V [1/sr]."""
    q = {**DEFAULTS, **p}
    q.setdefault("specular_color_max", q["specular_color"])
    alpha = q["roughness"] ** 2
    w = schlick_weight(jnp.abs(geom.e_dot_h))
    lobe = d_ggx(geom.n_dot_h, alpha) * visibility(geom.n_dot_l, geom.n_dot_e, alpha)
    f0 = jnp.minimum(normal_reflectance(q["ior"]) * q["specular_color"], 1.0)
    f0_max = jnp.minimum(normal_reflectance(q["ior"]) * q["specular_color_max"], 1.0)
    fresnel, fresnel_max = f0 + (1.0 - f0) * w, f0_max + (1.0 - f0_max) * w
    return (1.0 - q["specular"] * fresnel_max) / jnp.pi, q["specular"] * fresnel * lobe


def gltf_brdf(p: Mapping[str, Array], geom: Geometry) -> Array:
    """The glTF 2.0 BRDF [1/sr] of one channel; ``p`` holds :data:`PARAMETERS` (missing ones: :data:`DEFAULTS`)."""
    q = {**DEFAULTS, **p}
    alpha = q["roughness"] ** 2
    base = q["base_color"]
    w = schlick_weight(jnp.abs(geom.e_dot_h))
    f_metal = (base + (1.0 - base) * w) * d_ggx(geom.n_dot_h, alpha) * visibility(geom.n_dot_l, geom.n_dot_e, alpha)
    diffuse, specular = gltf_dielectric_parts(q, geom)
    return (1.0 - q["metallic"]) * (diffuse * base + specular) + q["metallic"] * f_metal
