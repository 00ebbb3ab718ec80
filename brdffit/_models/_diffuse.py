"""The diffuse terms: each replaces ``lambert`` in a model string (docs/conventions.md section 3a)."""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
from jax import Array

from .._terms._burley import burley_factor
from .._terms._coated import smooth_coat_factor
from .._terms._eon import eon_factor, eon_lobes, multiple_scattering_albedo
from .._terms._geometry import Geometry
from .._terms._minnaert import minnaert_factor
from ._component import Component, Params
from ._parameters import K_M, KD, R_D, N


class Diffuse(Component):
    """The diffuse term: kd/pi times a shape (1 for Lambert); it replaces ``lambert`` in a model string.

    ``linear_amplitude`` False: the shape depends on kd itself (EON's multiple scattering). The term is then given
    to the fits linearised in kd (:meth:`linearised`), and kd is solved by a few Gauss-Newton steps, each an exact
    linear solve (brdffit._fit._objective.project_natural).
    """

    linear_amplitude: ClassVar[bool] = True

    def shape(self, p: Params, geom: Geometry) -> Array:
        raise NotImplementedError

    def linearised(self, p: Params, geom: Geometry, kd0: Array) -> tuple[Array, Array]:
        """(column, rest): kd shape(kd) ~ kd column + rest to first order about kd0, exact at kd = kd0."""
        raise NotImplementedError


class Lambert(Diffuse):
    name = "lambert"
    parameters = (KD,)

    def shape(self, p, geom):
        return jnp.ones(geom.shape, jnp.result_type(geom.n_dot_l))


class Minnaert(Diffuse):
    """Limb darkening, (N.L N.E)^(k_m - 1) on Lambert (Minnaert 1941; brdffit._terms._minnaert)."""

    name = "minnaert"
    parameters = (KD, K_M)

    def shape(self, p, geom):
        return minnaert_factor(geom.n_dot_l, geom.n_dot_e, p["k_m"])


class CoatedDiffuse(Diffuse):
    """Lambert under a smooth dielectric coat of index n, Mitsuba 3's ``plastic`` away from the mirror direction
    (brdffit._terms._coated). The index is shared with the first lobe's Fresnel term when it has one."""

    name = "coated-diffuse"
    parameters = (KD, N)

    def shape(self, p, geom):
        return smooth_coat_factor(geom.n_dot_l, geom.n_dot_e, p["n"])


class Burley(Diffuse):
    """Disney's diffuse, darker at grazing and retro-reflective when rough (Burley 2012; brdffit._terms._burley):
    Mitsuba 3 ``principled``'s diffuse."""

    name = "burley"
    parameters = (KD, R_D)

    def shape(self, p, geom):
        return burley_factor(geom.n_dot_l, geom.n_dot_e, geom.e_dot_h, p["r_d"])


class Eon(Diffuse):
    """The energy-preserving Oren-Nayar of OpenPBR 1.1 (Portsmouth, Kutz & Hill 2025; brdffit._terms._eon);
    r_d = 0 is Lambert. Its multiple scattering grows as kd^2: kd is linearised (:meth:`Diffuse.linearised`)."""

    name = "eon"
    parameters = (KD, R_D)
    linear_amplitude = False

    def shape(self, p, geom):
        return eon_factor(geom.n_dot_l, geom.n_dot_e, geom.l_dot_e, p["kd"], p["r_d"])

    def linearised(self, p, geom, kd0):
        single, multiple = eon_lobes(geom.n_dot_l, geom.n_dot_e, geom.l_dot_e, p["r_d"])
        g, slope = multiple_scattering_albedo(kd0, p["r_d"])
        return single + slope * multiple, (g - slope * kd0) * multiple
