"""Reflectance models assembled from components (docs/conventions.md section 3).

    intensity I(L, E) = kd/pi (N.L) + sum over lobes of ks_k S_k(L, E)   (per unit irradiance at normal incidence)
    brdf      f(L, E) = I / (N.L)                                          [1/sr]

Each specular lobe S is a distribution D, times a shadowing term G and a Fresnel term F when present,
and divided by N.E for the facet distributions (all but the two Phong lobes). A model is a preset or a
'+'-joined list of components; each distribution starts a new lobe, and the shadowing and Fresnel
components after it belong to it. Parameters of lobe k >= 2 carry the suffix '_k' (ks_2, c3_2, n_2).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Mapping
from typing import ClassVar

import jax.numpy as jnp
from jax import Array

from .._terms._beckmann import d_beckmann
from .._terms._fresnel import fresnel
from .._terms._fresnel_conductor import fresnel_conductor
from .._terms._geometry import Geometry
from .._terms._numerics import sin_squared
from .._terms._phong import d_phong, phong_lobe
from .._terms._schlick import schlick
from .._terms._sheen import d_charlie, sheen_visibility
from .._terms._smith import smith_over_cos_e, smith_over_cosines
from .._terms._torrance_sparrow import d_gaussian
from .._terms._trowbridge_reitz import _d_aniso, d_trowbridge_reitz
from .._terms._v_groove import g_over_cosines, g_v_groove
from ._component import OFFSET, Component, ModelError, Params
from ._diffuse import Burley, CoatedDiffuse, Diffuse, Eon, Lambert, Minnaert
from ._parameters import C2, C3, C3_U, C3_V, KS, KS_S, N_CONDUCTOR, R_S, SHININESS, K, M, N, Parameter

AMPLITUDE_STEPS = 4  # EON: its kd^2 term is a few percent of the value, so each step shrinks the error ~1000x (tests/test_eon.py)


class _LobeParams(Mapping):
    """A lobe's view of the parameters: 'c3' reads 'c3_2' in the second lobe."""

    def __init__(self, params: Params, suffix: str):
        self._params, self._suffix = params, suffix

    def __getitem__(self, key: str) -> Array:
        return self._params[key + self._suffix]

    def __iter__(self) -> Iterator[str]:
        return iter(self._params)

    def __len__(self) -> int:
        return len(self._params)


class Distribution(Component):
    """A specular lobe's distribution D; it starts a lobe. Facet lobes carry the 1/(N.E) projected-area factor.

    ``smith`` names the distribution whose Lambda a Smith shadowing term of this lobe uses (None: no Smith).
    """

    facet: ClassVar[bool] = True
    smith: ClassVar[str | None] = None

    def distribution(self, p: Params, geom: Geometry) -> Array:
        raise NotImplementedError

    def smith_q(self, p: Params, geom: Geometry) -> tuple[Array, Array]:
        """alpha^2 sin^2(theta) of L and of E (alpha projected onto each direction's azimuth)."""
        raise NotImplementedError


class PhongLobe(Distribution):
    name = "phong-lobe"
    parameters = (KS, SHININESS)
    facet = False

    def distribution(self, p, geom):
        return phong_lobe(geom.r_dot_e, p["shininess"])


class BlinnPhongLobe(Distribution):
    name = "blinn-phong-lobe"
    parameters = (KS, SHININESS)
    facet = False

    def distribution(self, p, geom):
        return d_phong(geom.n_dot_h, p["shininess"])


class Gaussian(Distribution):
    name = "gaussian"
    parameters = (KS, C2)

    def distribution(self, p, geom):
        return d_gaussian(geom.n_dot_h, p["c2"])


def _isotropic_q(alpha: Array, geom: Geometry) -> tuple[Array, Array]:
    alpha_sq = alpha * alpha
    return alpha_sq * sin_squared(geom.n_dot_l), alpha_sq * sin_squared(geom.n_dot_e)


class TrowbridgeReitz(Distribution):
    name = "trowbridge-reitz"
    parameters = (KS, C3)
    smith = "trowbridge-reitz"

    def distribution(self, p, geom):
        return d_trowbridge_reitz(geom.n_dot_h, p["c3"])

    def smith_q(self, p, geom):
        return _isotropic_q(p["c3"], geom)


class TrowbridgeReitzAniso(Distribution):
    name = "trowbridge-reitz-aniso"
    parameters = (KS, C3_U, C3_V)
    smith = "trowbridge-reitz"

    def distribution(self, p, geom):
        h_x, h_y = geom.half_vector_tangential()
        return _d_aniso(h_x, h_y, geom.n_dot_h, p["c3_u"], p["c3_v"])

    def smith_q(self, p, geom):
        geom.half_vector_tangential()  # the check that the directions' x, y are known
        t, u, v = geom.tangential, p["c3_u"], p["c3_v"]
        return (t[..., 0] * u) ** 2 + (t[..., 1] * v) ** 2, (t[..., 2] * u) ** 2 + (t[..., 3] * v) ** 2


class Beckmann(Distribution):
    name = "beckmann"
    parameters = (KS, M)
    smith = "beckmann"

    def distribution(self, p, geom):
        return d_beckmann(geom.n_dot_h, p["m"])

    def smith_q(self, p, geom):
        return _isotropic_q(p["m"], geom)


class Shadowing(Component):
    """G, as the model uses it: G/((N.L)(N.E)) for the BRDF, G/(N.E) for the intensity, both cancelled."""

    def over_cosines(self, d: Distribution, p: Params, geom: Geometry) -> Array:
        raise NotImplementedError

    def over_cos_e(self, d: Distribution, p: Params, geom: Geometry) -> Array:
        raise NotImplementedError


class VGroove(Shadowing):
    name = "v-groove"

    def over_cosines(self, d, p, geom):
        return g_over_cosines(geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)

    def over_cos_e(self, d, p, geom):
        return geom.n_dot_l * self.over_cosines(d, p, geom)


class Smith(Shadowing):
    name = "smith"
    correlated: ClassVar[bool] = False

    def over_cosines(self, d, p, geom):
        return smith_over_cosines(geom.n_dot_l, geom.n_dot_e, *d.smith_q(p, geom), d.smith, self.correlated)

    def over_cos_e(self, d, p, geom):
        return smith_over_cos_e(geom.n_dot_l, geom.n_dot_e, *d.smith_q(p, geom), d.smith, self.correlated)


class SmithCorrelated(Smith):
    name = "smith-correlated"
    correlated = True


class Reflectance(Component):
    parameters = (N,)

    def reflectance(self, p: Params, geom: Geometry) -> Array:
        raise NotImplementedError


class Fresnel(Reflectance):
    name = "fresnel"

    def reflectance(self, p, geom):
        return fresnel(geom.e_dot_h, p["n"])


class Schlick(Reflectance):
    name = "schlick"

    def reflectance(self, p, geom):
        return schlick(geom.e_dot_h, p["n"])


class FresnelConductor(Reflectance):
    name = "fresnel-conductor"
    parameters = (N_CONDUCTOR, K)

    def reflectance(self, p, geom):
        return fresnel_conductor(geom.e_dot_h, p["n"], p["k"])


class Sheen(Component):
    """The sheen of fabrics (Estevez & Kulla's Charlie distribution, brdffit._terms._sheen): its own amplitude ks_s
    and roughness r_s, beside the diffuse term and the lobes."""

    name = "sheen"
    parameters = (KS_S, R_S)

    def basis(self, p: Params, geom: Geometry, quantity: str) -> Array:
        value = lobe_value(d_charlie(geom.n_dot_h, p["r_s"]), sheen_visibility(geom.n_dot_l, geom.n_dot_e))
        return value * geom.n_dot_l if quantity == "intensity" else value


COMPONENTS: dict[str, type[Component]] = {c.name: c for c in (
    Lambert, Minnaert, CoatedDiffuse, Burley, Eon, Sheen, PhongLobe, BlinnPhongLobe, Gaussian, TrowbridgeReitz,
    TrowbridgeReitzAniso, Beckmann, VGroove, Smith, SmithCorrelated, Fresnel, Schlick, FresnelConductor)}
CLASSIC_PRESETS: dict[str, str] = {  # the source page's four models (Blinn 1977)
    "phong": "lambert+phong-lobe",
    "blinn-phong": "lambert+blinn-phong-lobe",
    "torrance-sparrow": "lambert+gaussian+v-groove+fresnel",
    "blinn": "lambert+trowbridge-reitz+v-groove+fresnel",
}
PRESETS: dict[str, str] = CLASSIC_PRESETS | {
    "cook-torrance": "lambert+beckmann+v-groove+fresnel",  # Cook & Torrance (1982)
    "ggx": "lambert+trowbridge-reitz+smith+fresnel",  # Walter et al. (2007)
    "ggx-conductor": "trowbridge-reitz+smith+fresnel-conductor",  # Mitsuba 3's roughconductor
    "plastic": "coated-diffuse",  # Mitsuba 3's plastic: its specular reflection is a delta no sample sees
}


def _reciprocal(x: Array) -> Array:
    """1/x, +inf at x = 0 with a zero (not NaN) gradient there."""
    zero = x == 0
    return jnp.where(zero, jnp.inf, 1.0 / jnp.where(zero, 1.0, x))


def lobe_value(d: Array, attenuation: Array) -> Array:
    """D F times the attenuation, 0 where D F is 0: without shadowing the attenuation is infinite at N.L = 0
    (or N.E = 0), and there a lobe that is 0 all around has the limit 0, not 0 x inf = NaN (double where:
    the gradient stays finite too)."""
    off = d == 0
    return jnp.where(off, 0.0, d * jnp.where(off, 1.0, attenuation))


@dataclasses.dataclass(frozen=True)
class Lobe:
    """One specular lobe: its distribution, and the shadowing and Fresnel terms that follow it."""

    distribution: Distribution
    shadowing: Shadowing | None = None
    fresnel: Reflectance | None = None
    suffix: str = ""  # '' for the first lobe, '_2', '_3' for later ones

    def __post_init__(self):
        if isinstance(self.shadowing, Smith) and self.distribution.smith is None:
            smiths = ", ".join(n for n, c in COMPONENTS.items() if issubclass(c, Distribution) and c.smith)
            raise ModelError(f"{self.shadowing.name} shadowing needs a distribution with a Smith Lambda ({smiths}), "
                             f"not {self.distribution.name}; use v-groove with {self.distribution.name}")

    @property
    def components(self) -> tuple[Component, ...]:
        return tuple(c for c in (self.distribution, self.shadowing, self.fresnel) if c is not None)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        return tuple(p.for_lobe(self.suffix) for c in self.components for p in c.parameters)

    def basis(self, params: Params, geom: Geometry, quantity: str) -> Array:
        """This lobe's value per unit ks: D F times the attenuation of ``quantity``."""
        p = _LobeParams(params, self.suffix)
        d = self.distribution.distribution(p, geom)
        if self.fresnel is not None:
            d = d * self.fresnel.reflectance(p, geom)
        return lobe_value(d, self.attenuation(p, geom, quantity))

    def attenuation(self, p: Params, geom: Geometry, quantity: str) -> Array:
        """The lobe's factor besides D and F (``p``: this lobe's parameters, see :class:`_LobeParams`)."""
        return self._brdf_attenuation(p, geom) if quantity == "brdf" else self._intensity_attenuation(p, geom)

    def _brdf_attenuation(self, p: Params, geom: Geometry) -> Array:
        """G/(N.E N.L) for facet lobes, G/(N.L) for Phong lobes (G = 1 without shadowing)."""
        facet = self.distribution.facet
        if self.shadowing is not None:
            ratio = self.shadowing.over_cosines(self.distribution, p, geom)
            return ratio if facet else ratio * geom.n_dot_e
        inv = _reciprocal(geom.n_dot_l)
        return inv * _reciprocal(geom.n_dot_e) if facet else inv

    def _intensity_attenuation(self, p: Params, geom: Geometry) -> Array:
        facet = self.distribution.facet
        if self.shadowing is not None:
            if facet:
                return self.shadowing.over_cos_e(self.distribution, p, geom)
            return g_v_groove(geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)
        return _reciprocal(geom.n_dot_e) if facet else jnp.ones(geom.shape, jnp.result_type(geom.n_dot_h))


@dataclasses.dataclass(frozen=True)
class Model:
    """A reflectance model: a diffuse term and zero or more specular lobes. Immutable and hashable.

    ``brdf`` and ``intensity`` are pure functions of (params, geometry), with
    ``params`` a dict name -> array; they work under jit, vmap and grad.
    """

    diffuse: Diffuse | None = None
    lobes: tuple[Lobe, ...] = ()
    sheen: Sheen | None = None

    def __post_init__(self):
        if not self.lobes and self.diffuse is None and self.sheen is None:
            raise ModelError("a model needs at least one component")
        if isinstance(self.diffuse, CoatedDiffuse) and self.lobes and isinstance(self.lobes[0].fresnel, FresnelConductor):
            raise ModelError("coated-diffuse shares its index n with the first lobe's Fresnel term, which must be a "
                             "dielectric's (fresnel or schlick), not fresnel-conductor")

    @property
    def components(self) -> tuple[Component, ...]:
        return (((self.diffuse,) if self.diffuse else ()) + tuple(c for lobe in self.lobes for c in lobe.components)
                + ((self.sheen,) if self.sheen else ()))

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
        """Each name once: a coated diffuse term and the first lobe's Fresnel term share the index n."""
        everything = (self.diffuse.parameters if self.diffuse is not None else ()) + tuple(
            p for lobe in self.lobes for p in lobe.parameters) + (self.sheen.parameters if self.sheen else ())
        first: dict[str, Parameter] = {}
        for p in everything:
            first.setdefault(p.name, p)
        return tuple(first.values())

    @property
    def param_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    @property
    def bounds(self) -> dict[str, tuple[float, float]]:
        return {p.name: (p.lower, p.upper) for p in self.parameters}

    @property
    def switch_names(self) -> tuple[str, ...]:
        """Names of the runtime component switches the model reads from its parameters (a Family's; none here)."""
        return ()

    def held(self, params: Params) -> dict[str, Array]:
        """Parameters the switches turn off, 1.0 where off (brdffit._models._family); a plain model has none."""
        return {}

    @property
    def amplitude_steps(self) -> int:
        """Gauss-Newton steps that solve kd after the first linear solve: 0 where the model is linear in it."""
        return AMPLITUDE_STEPS if self.diffuse is not None and not self.diffuse.linear_amplitude else 0

    @property
    def anisotropic(self) -> bool:
        return any(isinstance(lobe.distribution, TrowbridgeReitzAniso) for lobe in self.lobes)

    def linear_basis(self, params: Params, geom: Geometry, quantity: str = "brdf") -> dict[str, Array]:
        """The model is linear in kd and each lobe's ks: value = sum over k of params[k] * basis[k].

        ``params`` needs only the nonlinear parameters. Used to solve the amplitudes exactly for fixed
        roughness and index (variable projection).
        """
        if quantity not in ("brdf", "intensity"):
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        basis = {}
        if self.diffuse is not None:
            scale = (geom.n_dot_l if quantity == "intensity" else 1.0) / math.pi
            if self.diffuse.linear_amplitude:
                basis["kd"] = self.diffuse.shape(params, geom) * scale
            else:  # linearised about the kd in params (0 before it is solved): exact there
                column, rest = self.diffuse.linearised(params, geom, params.get("kd", 0.0))
                basis["kd"], basis[OFFSET] = column * scale, rest * scale
        for lobe in self.lobes:
            basis["ks" + lobe.suffix] = lobe.basis(params, geom, quantity)
        if self.sheen is not None:
            basis["ks_s"] = self.sheen.basis(params, geom, quantity)
        return basis

    def evaluate(self, params: Params, geom: Geometry, quantity: str = "brdf") -> Array:
        basis = self.linear_basis(params, geom, quantity)
        return sum(params[k] * b if k != OFFSET else b for k, b in basis.items())

    def brdf(self, params: Params, geom: Geometry) -> Array:
        """f(L, E) in 1/sr."""
        return self.evaluate(params, geom, "brdf")

    def intensity(self, params: Params, geom: Geometry) -> Array:
        """I(L, E) = f (N.L): Blinn's intensity per unit irradiance at normal incidence."""
        return self.evaluate(params, geom, "intensity")
