"""OpenPBR Surface 1.1's base and specular lobes, as MaterialX's reference graph (``open_pbr_surface``) builds them
from pbrlib's nodes, with no coat, fuzz, thin film, transmission or subsurface, and base_diffuse_roughness 0.

    f = (1 - base_metalness) dielectric + base_metalness metal                                         [1/sr]
    dielectric = layer(dielectric_bsdf(tint = specular_color, ior = eta'), base_weight base_color / pi)
        eta' = (1 + sqrt F0') / (1 - sqrt F0'),  F0' = clip(specular_weight ((ior - 1) / (ior + 1))^2, 0, 0.99999)
    metal = generalized_schlick_bsdf(weight = specular_weight, color0 = base_weight base_color,
                                     color82 = specular_color, color90 = 1)
        F = F0 + (1 - F0) (1 - mu)^5 - a mu (1 - mu)^6,  a = (F0 + (1 - F0) (6/7)^5) (1 - color82) / ((1/7) (6/7)^6)
    alpha = specular_roughness^2 (no anisotropy)

The dielectric layer is brdffit._models._renderers._materialx's (GGX, height-correlated Smith, Turquin's energy
compensation, the coat's directional albedo taken from the base); the metal's F82-tint Fresnel (Hoffman 2019) is
exact at normal incidence and at mu = 1/7 (about 82 degrees) only. With base_diffuse_roughness 0 the EON diffuse
is Lambert. One channel at a time.

References:
    OpenPBR Surface specification, v1.1 (Academy Software Foundation, 2025).
    MaterialX, libraries/bxdf/open_pbr_surface.mtlx; pbrlib genglsl mx_generalized_schlick_bsdf.glsl and
        mx_fresnel_hoffman_schlick.
    Hoffman, N. (2019). Generalization of Adobe's Fresnel model. Technical note.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp
from jax import Array

from ..._terms._fresnel import fresnel
from ..._terms._geometry import Geometry
from ..._terms._schlick import normal_reflectance, schlick_weight
from ._common import d_ggx
from ._materialx import compensation, dielectric_throughput, g2_correlated

PARAMETERS = ("base_weight", "base_color", "base_metalness", "specular_weight", "specular_color",
              "specular_roughness", "specular_ior")
DEFAULTS = {"base_weight": 1.0, "base_metalness": 0.0, "specular_weight": 1.0, "specular_color": 1.0,
            "specular_ior": 1.5}
_MU_82 = 1.0 / 7.0


def modulated_ior(ior: Array, weight: Array) -> Array:
    """The index whose F0 is specular_weight times the index's own (OpenPBR's specular_weight)."""
    f0 = jnp.clip(weight * normal_reflectance(ior), 0.0, 0.99999)
    s = jnp.sign(ior - 1.0) * jnp.sqrt(f0)
    return (1.0 + s) / (1.0 - s)


def f82_tint_fresnel(mu: Array, f0: Array, tint: Array) -> Array:
    """Hoffman's generalized Schlick Fresnel with F90 = 1 and exponent 5 (mx_fresnel_hoffman_schlick)."""
    factor = 1.0 / (_MU_82 * (1.0 - _MU_82) ** 6)
    a = (f0 + (1.0 - f0) * (1.0 - _MU_82) ** 5) * (1.0 - tint) * factor
    m = jnp.clip(1.0 - mu, 0.0, 1.0)
    return f0 + (1.0 - f0) * schlick_weight(mu) - a * jnp.clip(mu, 0.0, 1.0) * m ** 6


def tint_of_conductor(f_at_82: Array, f0: Array) -> Array:
    """The color82 that makes the F82-tint Fresnel equal a conductor's ``f_at_82`` at mu = 1/7."""
    return f_at_82 / (f0 + (1.0 - f0) * (1.0 - _MU_82) ** 5)


def openpbr_dielectric_parts(p: Mapping[str, Array], geom: Geometry) -> tuple[Array, Array]:
    """The dielectric base as (its factor per unit base_color, its specular layer per unit specular_color):
    base_weight throughput(N.V) / pi and D F(eta') G2 comp / (4 N.L N.V) [1/sr]."""
    q = {**DEFAULTS, **p}
    alpha = q["specular_roughness"] ** 2
    ior = modulated_ior(q["specular_ior"], q["specular_weight"])
    f0 = normal_reflectance(ior)
    nl, nv = geom.n_dot_l, geom.n_dot_e
    top = d_ggx(geom.n_dot_h, alpha) * fresnel(geom.e_dot_h, ior) * g2_correlated(nl, nv, alpha) * compensation(
        nv, alpha, f0) / (4.0 * nl * nv)
    return q["base_weight"] * dielectric_throughput(nv, alpha, f0, 1.0) / jnp.pi, top


def openpbr_brdf(p: Mapping[str, Array], geom: Geometry) -> Array:
    """OpenPBR's base and specular BRDF [1/sr] of one channel; ``p`` holds :data:`PARAMETERS`."""
    q = {**DEFAULTS, **p}
    alpha = q["specular_roughness"] ** 2
    base = q["base_weight"] * q["base_color"]
    diffuse, top = openpbr_dielectric_parts(q, geom)
    dielectric = diffuse * q["base_color"] + top * q["specular_color"]
    nl, nv = geom.n_dot_l, geom.n_dot_e
    f = f82_tint_fresnel(geom.e_dot_h, base, q["specular_color"])
    metal = (q["specular_weight"] * d_ggx(geom.n_dot_h, alpha) * f * g2_correlated(nl, nv, alpha)
             * compensation(nv, alpha, base) / (4.0 * nl * nv))
    return (1.0 - q["base_metalness"]) * dielectric + q["base_metalness"] * metal
