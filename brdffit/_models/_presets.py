"""Renderer presets: models whose parameters ARE a renderer's, so that a fit in one is a fit of the renderer itself
and exports to it exactly (docs/conventions.md §3b, §10).

    preset       BRDF (brdffit._models._renderers)                 linear (per channel)     nonlinear (shared)
    principled   Mitsuba 3 principled / Blender Principled, metallic 0   base_color        roughness, eta
    gltf         glTF 2.0 metallic-roughness + KHR_materials_ior, metallic 0   base_color  roughness, ior
    openpbr      OpenPBR Surface base + specular, metalness 0         base_color, specular_color   specular_roughness,
                                                                                                  specular_ior
    roughplastic Mitsuba 3 roughplastic (ggx)                          kd, ks                   c3 (= alpha), n

(Mitsuba's smooth ``plastic`` is the plain model 'coated-diffuse': its specular reflection is a delta.)

Each BRDF is linear in its colour parameters: value = sum of colour x basis + offset, the offset being the part with
no free amplitude (principled's and glTF's specular lobe, whose only amplitude is the Fresnel term of the index).
The fit solves the colours exactly for every trial of the rest, as it does kd and ks (variable projection).
The metals (metallic 1) are not fitted as presets: a metal fit (``ggx-conductor``) converts to them on export.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import jax.numpy as jnp

from .._terms._geometry import Geometry
from ._model import OFFSET, Lambert, Model, Params
from ._parameters import C3, KD, KS, N, Parameter
from ._renderers._gltf import gltf_dielectric_parts
from ._renderers._openpbr import openpbr_dielectric_parts
from ._renderers._principled import burley_diffuse, principled_specular
from ._renderers._roughplastic import roughplastic_diffuse, roughplastic_specular

BASE_COLOR = Parameter("base_color", 0.0, 1.0, 0.5, "the renderer's base colour (diffuse albedo), 0..1", linear=True,
                       prior=("uniform", 0.0, 1.0))
SPECULAR_COLOR = Parameter("specular_color", 0.0, math.inf, 1.0, "OpenPBR specular_color: the specular layer's tint",
                           linear=True, prior=("log-uniform", 1e-4, 1e3))
ROUGHNESS = Parameter("roughness", 0.0, 1.0, 0.5, "the renderer's roughness: GGX alpha = roughness^2", open_lower=True,
                      starts=(0.15, 0.25, 0.4, 0.55, 0.7, 0.85, 0.95), prior=("uniform", 1e-2, 1.0))
SPECULAR_ROUGHNESS = dataclasses.replace(ROUGHNESS, name="specular_roughness",
                                         description="OpenPBR specular_roughness: GGX alpha = specular_roughness^2")
_INDEX_PRIOR = ("reflectance", 1.001, 1e4)  # as n's
ETA = dataclasses.replace(N, name="eta", description="Mitsuba principled's eta = Blender's IOR", prior=_INDEX_PRIOR)
IOR = dataclasses.replace(N, name="ior", description="KHR_materials_ior's ior", prior=_INDEX_PRIOR)
SPECULAR_IOR = dataclasses.replace(N, name="specular_ior", description="OpenPBR specular_ior", prior=_INDEX_PRIOR)


@dataclasses.dataclass(frozen=True)
class RendererPreset(Model):
    """A renderer's own BRDF as a model: :meth:`linear_basis` gives each colour's basis and the fixed part as
    :data:`~brdffit._models._model.OFFSET`. Immutable and hashable like every model."""

    preset: ClassVar[str]
    renderer_parameters: ClassVar[tuple[Parameter, ...]]
    diffuse: Lambert | None = Lambert()  # only so that Model's checks pass: the preset's own basis replaces it

    @property
    def name(self) -> str:
        return self.preset

    @property
    def components_form(self) -> str:
        return self.preset

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return self.renderer_parameters

    @property
    def components(self):
        return ()

    def parts(self, params: Params, geom: Geometry) -> dict:
        raise NotImplementedError

    def linear_basis(self, params: Params, geom: Geometry, quantity: str = "brdf") -> dict:
        if quantity not in ("brdf", "intensity"):
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        parts = self.parts(params, geom)
        return {k: v * geom.n_dot_l for k, v in parts.items()} if quantity == "intensity" else parts


class Principled(RendererPreset):
    preset = "principled"
    renderer_parameters = (BASE_COLOR, ROUGHNESS, ETA)

    def parts(self, params, geom):
        return {"base_color": burley_diffuse(params["roughness"], geom) / jnp.pi,
                OFFSET: principled_specular({"roughness": params["roughness"], "eta": params["eta"], "base_color": 0.0},
                                            geom)}


class Gltf(RendererPreset):
    preset = "gltf"
    renderer_parameters = (BASE_COLOR, ROUGHNESS, IOR)

    def parts(self, params, geom):
        diffuse, specular = gltf_dielectric_parts({"roughness": params["roughness"], "ior": params["ior"]}, geom)
        return {"base_color": diffuse, OFFSET: specular}


class OpenPbr(RendererPreset):
    preset = "openpbr"
    renderer_parameters = (BASE_COLOR, SPECULAR_COLOR, SPECULAR_ROUGHNESS, SPECULAR_IOR)

    def parts(self, params, geom):
        diffuse, top = openpbr_dielectric_parts({"specular_roughness": params["specular_roughness"],
                                                 "specular_ior": params["specular_ior"]}, geom)
        return {"base_color": diffuse, "specular_color": top}


class RoughPlastic(RendererPreset):
    preset = "roughplastic"
    renderer_parameters = (
        dataclasses.replace(KD, description="Mitsuba roughplastic's diffuse_reflectance: the body under the coat"),
        dataclasses.replace(KS, description="Mitsuba roughplastic's specular_reflectance: the coat's scale"),
        dataclasses.replace(C3, description="the coat's GGX alpha (Mitsuba roughplastic's alpha)"),
        dataclasses.replace(N, description="the coat's index (Mitsuba roughplastic's int_ior / ext_ior)"))

    def parts(self, params, geom):
        alpha, n = params["c3"], params["n"]
        return {"kd": roughplastic_diffuse(alpha, n, geom), "ks": roughplastic_specular(alpha, n, geom)}


RENDERER_PRESETS: dict[str, type[RendererPreset]] = {c.preset: c for c in (Principled, Gltf, OpenPbr, RoughPlastic)}
