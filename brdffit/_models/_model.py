"""Reflectance models assembled from components (docs/conventions.md section 3).

    intensity I(L, E) = kd/pi (N.L) + ks S(L, E)   (per unit irradiance at normal incidence)
    brdf      f(L, E) = I / (N.L)                   [1/sr]

S is a lobe D, times the V-groove G and a Fresnel term F when present, and
divided by N.E for the facet lobes (gaussian, trowbridge-reitz). A model is a
preset or a '+'-joined list of components, e.g. 'lambert+trowbridge-reitz+v-groove'.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
from jax import Array

from .._terms._fresnel import fresnel
from .._terms._geometry import Geometry
from .._terms._phong import d_phong, phong_lobe
from .._terms._schlick import schlick
from .._terms._torrance_sparrow import d_gaussian
from .._terms._trowbridge_reitz import d_trowbridge_reitz
from .._terms._v_groove import g_over_cosines, g_v_groove
from ._parameters import C2, C3, KD, KS, SHININESS, N, Parameter

Params = Mapping[str, Array]


class ModelError(ValueError):
    """An unknown or inconsistent model name; the message lists the valid ones."""


class Component(eqx.Module):
    name: ClassVar[str]
    parameters: ClassVar[tuple[Parameter, ...]] = ()


class Lambert(Component):
    name = "lambert"
    parameters = (KD,)


class Lobe(Component):
    """A specular lobe D; facet lobes carry the 1/(N.E) projected-area factor."""

    facet: ClassVar[bool] = True

    def distribution(self, params: Params, geom: Geometry) -> Array:
        raise NotImplementedError


class PhongLobe(Lobe):
    name = "phong-lobe"
    parameters = (KS, SHININESS)
    facet = False

    def distribution(self, params, geom):
        return phong_lobe(geom.r_dot_e, params["shininess"])


class BlinnPhongLobe(Lobe):
    name = "blinn-phong-lobe"
    parameters = (KS, SHININESS)
    facet = False

    def distribution(self, params, geom):
        return d_phong(geom.n_dot_h, params["shininess"])


class Gaussian(Lobe):
    name = "gaussian"
    parameters = (KS, C2)

    def distribution(self, params, geom):
        return d_gaussian(geom.n_dot_h, params["c2"])


class TrowbridgeReitz(Lobe):
    name = "trowbridge-reitz"
    parameters = (KS, C3)

    def distribution(self, params, geom):
        return d_trowbridge_reitz(geom.n_dot_h, params["c3"])


class VGroove(Component):
    name = "v-groove"


class Reflectance(Component):
    parameters = (N,)

    def reflectance(self, params: Params, geom: Geometry) -> Array:
        raise NotImplementedError


class Fresnel(Reflectance):
    name = "fresnel"

    def reflectance(self, params, geom):
        return fresnel(geom.e_dot_h, params["n"])


class Schlick(Reflectance):
    name = "schlick"

    def reflectance(self, params, geom):
        return schlick(geom.e_dot_h, params["n"])


COMPONENTS: dict[str, type[Component]] = {
    c.name: c for c in (Lambert, PhongLobe, BlinnPhongLobe, Gaussian, TrowbridgeReitz, VGroove, Fresnel, Schlick)
}
PRESETS: dict[str, str] = {
    "phong": "lambert+phong-lobe",
    "blinn-phong": "lambert+blinn-phong-lobe",
    "torrance-sparrow": "lambert+gaussian+v-groove+fresnel",
    "blinn": "lambert+trowbridge-reitz+v-groove+fresnel",
}


def _reciprocal(x: Array) -> Array:
    """1/x, +inf at x = 0 with a zero (not NaN) gradient there."""
    zero = x == 0
    return jnp.where(zero, jnp.inf, 1.0 / jnp.where(zero, 1.0, x))


class Model(eqx.Module):
    """A reflectance model: which components are on. Immutable and hashable.

    ``brdf`` and ``intensity`` are pure functions of (params, geometry), with
    ``params`` a dict name -> array; they work under jit, vmap and grad.
    """

    diffuse: Lambert | None = None
    lobe: Lobe | None = None
    shadowing: VGroove | None = None
    fresnel: Reflectance | None = None

    def __check_init__(self):
        if self.lobe is None and (self.shadowing is not None or self.fresnel is not None):
            raise ModelError(f"model {self.components_form!r}: v-groove, fresnel and schlick need a lobe "
                             f"({', '.join(c for c in COMPONENTS if issubclass(COMPONENTS[c], Lobe))})")
        if self.lobe is None and self.diffuse is None:
            raise ModelError("a model needs at least one component")

    @property
    def components(self) -> tuple[Component, ...]:
        return tuple(c for c in (self.diffuse, self.lobe, self.shadowing, self.fresnel) if c is not None)

    @property
    def components_form(self) -> str:
        return "+".join(c.name for c in self.components)

    @property
    def name(self) -> str:
        """The preset's name when the components match one, else the component form."""
        form = self.components_form
        return next((p for p, f in PRESETS.items() if f == form), form)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        seen: dict[str, Parameter] = {}
        for c in self.components:
            for p in c.parameters:
                seen.setdefault(p.name, p)
        return tuple(seen.values())

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        return {p.name: (p.lower, p.upper) for p in self.parameters}

    def _specular_factor(self, params: Params, geom: Geometry) -> Array:
        """D F (the lobe times the Fresnel term, F = 1 when off)."""
        d = self.lobe.distribution(params, geom)
        return d if self.fresnel is None else d * self.fresnel.reflectance(params, geom)

    def linear_basis(self, params: Params, geom: Geometry, quantity: str = "brdf") -> dict[str, Array]:
        """The model is linear in kd and ks: value = sum over k of params[k] * basis[k].

        ``params`` needs only the nonlinear parameters. Used to solve kd and ks
        exactly for fixed roughness and n (variable projection).
        """
        if quantity not in ("brdf", "intensity"):
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        basis = {}
        if self.diffuse is not None:
            basis["kd"] = jnp.full(geom.shape, 1.0 / math.pi, jnp.result_type(geom.n_dot_l)) * (
                geom.n_dot_l if quantity == "intensity" else 1.0)
        if self.lobe is not None:
            atten = self._brdf_attenuation(geom) if quantity == "brdf" else self._intensity_attenuation(geom)
            basis["ks"] = self._specular_factor(params, geom) * atten
        return basis

    def evaluate(self, params: Params, geom: Geometry, quantity: str = "brdf") -> Array:
        basis = self.linear_basis(params, geom, quantity)
        return sum(params[k] * b for k, b in basis.items())

    def brdf(self, params: Params, geom: Geometry) -> Array:
        """f(L, E) in 1/sr."""
        return self.evaluate(params, geom, "brdf")

    def intensity(self, params: Params, geom: Geometry) -> Array:
        """I(L, E) = f (N.L): Blinn's intensity per unit irradiance at normal incidence."""
        return self.evaluate(params, geom, "intensity")

    def _brdf_attenuation(self, geom: Geometry) -> Array:
        """What multiplies D F in the BRDF: G/(N.E N.L) for facet lobes, G/(N.L) for Phong lobes."""
        if self.shadowing is not None:
            g_ratio = g_over_cosines(geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)
            return g_ratio if self.lobe.facet else g_ratio * geom.n_dot_e
        inv = _reciprocal(geom.n_dot_l)
        return inv * _reciprocal(geom.n_dot_e) if self.lobe.facet else inv

    def _intensity_attenuation(self, geom: Geometry) -> Array:
        if self.shadowing is not None:
            if self.lobe.facet:
                return geom.n_dot_l * g_over_cosines(geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)
            return g_v_groove(geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)
        return _reciprocal(geom.n_dot_e) if self.lobe.facet else jnp.ones(geom.shape, jnp.result_type(geom.n_dot_h))


def _valid_names() -> str:
    return f"presets: {', '.join(PRESETS)}; components: {', '.join(COMPONENTS)}"


def model(spec: str | Model) -> Model:
    """A :class:`Model` from a preset name ('blinn') or '+'-joined components.

    Raises :class:`ModelError` naming the valid names for anything unknown,
    repeated, or two components of the same kind (two lobes, say).
    """
    if isinstance(spec, Model):
        return spec
    return _parse(spec)


@functools.lru_cache(maxsize=128)
def _parse(spec: str) -> Model:  # models are immutable: one per name
    text = PRESETS.get(spec.strip().lower(), spec.strip().lower())
    names = [s.strip() for s in text.split("+")]
    slots: dict[str, Component] = {}
    for nm in names:
        if nm not in COMPONENTS:
            raise ModelError(f"unknown model or component {nm!r} in {spec!r}; {_valid_names()}")
        comp = COMPONENTS[nm]()
        slot = _slot(comp)
        if slot in slots:
            raise ModelError(f"model {spec!r} has two {slot} components ({slots[slot].name}, {nm}); {_valid_names()}")
        slots[slot] = comp
    return Model(**slots)


def _slot(comp: Component) -> str:
    for slot, kind in (("diffuse", Lambert), ("lobe", Lobe), ("shadowing", VGroove), ("fresnel", Reflectance)):
        if isinstance(comp, kind):
            return slot
    raise AssertionError(comp)
