"""A family of one-lobe models in one compiled program: the components as runtime switches.

``select`` fits ~30 candidates, the subsets of a few presets and their Schlick variants, and a fit's
compilation costs seconds each. Every candidate with a given distribution D is one model of its family,

    I = s_d kd/pi (N.L) + s_l ks D F_j A_k     (and f = I / (N.L))

with s_d, s_l in {0, 1} switching the diffuse term and the lobe, F_0 = 1 and F_1, F_2, ... the family's
Fresnel terms (exact, Schlick), A_0 the lobe without shadowing and A_1, ... with each shadowing term. The
switches are runtime values (the fit passes them with its fixed parameters), so one program per family
serves every member; a parameter the member lacks (n without Fresnel, the roughness without a lobe) is
held at its start by the fit (brdffit._fit._objective), so its column of the Jacobian is dropped, not
singular. Every option is evaluated and the switch picks one: a member costs the whole family at run
time, measured in the README (bench ``select``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import jax.numpy as jnp
from jax import Array

from .._terms._geometry import Geometry
from ._model import Distribution, Lambert, Lobe, Model, ModelError, Params, Reflectance, Shadowing, _LobeParams
from ._parameters import KD, Parameter

DIFFUSE, LOBE, SHADOWING, FRESNEL = "switch:diffuse", "switch:lobe", "switch:shadowing", "switch:fresnel"


def _choose(index: Array, options: Sequence[Array]) -> Array:
    """options[index], by nested where (the unchosen options get a zero cotangent)."""
    out = options[-1]
    for i in reversed(range(len(options) - 1)):
        out = jnp.where(index == i, options[i], out)
    return out


class Family(Model):
    """The diffuse term and one lobe of ``distribution`` with a choice of ``shadowings`` and ``reflectances``
    (each also absent), picked by the runtime switches :data:`DIFFUSE`, :data:`LOBE`, :data:`SHADOWING`,
    :data:`FRESNEL` in the parameters. Build one with :func:`family_of`; :meth:`switches` gives a member's."""

    shadowings: tuple[Shadowing, ...] = ()
    reflectances: tuple[Reflectance, ...] = ()

    def __check_init__(self):
        if len(self.lobes) != 1 or self.diffuse is None:
            raise ModelError("a family has the diffuse term and exactly one lobe")
        if len({r.parameters for r in self.reflectances}) > 1:
            raise ModelError("a family's Fresnel terms must share their parameters: "
                             f"{', '.join(r.name for r in self.reflectances)} do not")

    @property
    def distribution(self) -> Distribution:
        return self.lobes[0].distribution

    @property
    def name(self) -> str:
        options = [self.distribution.name, *(s.name for s in self.shadowings), *(r.name for r in self.reflectances)]
        return "family of lambert+" + "|".join(options)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        fresnel = self.reflectances[0].parameters if self.reflectances else ()
        return (KD,) + type(self.distribution).parameters + fresnel

    @property
    def switch_names(self) -> tuple[str, ...]:
        return DIFFUSE, LOBE, SHADOWING, FRESNEL

    def switches(self, member: Model) -> dict[str, float]:
        """The switch values that make this family ``member``; a :class:`ModelError` when it is not one."""
        lobe = member.lobes[0] if len(member.lobes) == 1 else None
        shadowing = fresnel = 0
        if lobe is not None:
            kinds = [type(s) for s in self.shadowings]
            fresnels = [type(r) for r in self.reflectances]
            ok = (type(lobe.distribution) is type(self.distribution)
                  and (lobe.shadowing is None or type(lobe.shadowing) in kinds)
                  and (lobe.fresnel is None or type(lobe.fresnel) in fresnels))
            if not ok:
                raise ModelError(f"{member.name} ({member.components_form}) is not a member of the {self.name}: "
                                 "fit it without a family, or build its own with brdffit.family_of")
            shadowing = 0 if lobe.shadowing is None else 1 + kinds.index(type(lobe.shadowing))
            fresnel = 0 if lobe.fresnel is None else 1 + fresnels.index(type(lobe.fresnel))
        elif member.lobes:
            raise ModelError(f"{member.name} has {len(member.lobes)} lobes; a family has one")
        return {DIFFUSE: float(member.diffuse is not None), LOBE: float(lobe is not None),
                SHADOWING: float(shadowing), FRESNEL: float(fresnel)}

    def held(self, params: Params) -> dict[str, Array]:
        off_lobe = 1.0 - params[LOBE]
        held = {p.name: off_lobe for p in type(self.distribution).parameters if not p.linear}
        if self.reflectances:
            fresnel_off = jnp.where(params[FRESNEL] == 0, 1.0, off_lobe)
            held.update({p.name: fresnel_off for p in self.reflectances[0].parameters})
        return held

    def linear_basis(self, params: Params, geom: Geometry, quantity: str = "brdf") -> dict[str, Array]:
        if quantity not in ("brdf", "intensity"):
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        lobe = self.lobes[0]
        p = _LobeParams(params, "")
        dtype = jnp.result_type(geom.n_dot_l)
        diffuse = jnp.full(geom.shape, 1.0 / math.pi, dtype) * (geom.n_dot_l if quantity == "intensity" else 1.0)
        one = jnp.ones(geom.shape, dtype)
        fresnel = _choose(params[FRESNEL], [one] + [r.reflectance(p, geom) for r in self.reflectances])
        variants = (lobe,) + tuple(dataclasses.replace(lobe, shadowing=s) for s in self.shadowings)
        attenuation = _choose(params[SHADOWING], [v.attenuation(p, geom, quantity) for v in variants])
        specular = self.distribution.distribution(p, geom) * fresnel * attenuation
        # where, not a product: a switched-off lobe may be infinite at grazing angles (no shadowing)
        return {"kd": jnp.where(params[DIFFUSE] == 1, diffuse, 0.0), "ks": jnp.where(params[LOBE] == 1, specular, 0.0)}


def family_of(members: Sequence[Model]) -> Family:
    """The smallest family that holds every model of ``members`` (one distribution, at most one lobe each,
    Fresnel terms with the same parameters); a :class:`ModelError` naming the one that does not fit."""
    lobes = [m.lobes[0] for m in members if m.lobes]
    if not lobes:
        raise ModelError("a family needs a member with a lobe (lambert alone has no distribution to share)")
    first = lobes[0].distribution
    shadowings, reflectances = {}, {}
    for m in members:
        if len(m.lobes) > 1 or (m.lobes and type(m.lobes[0].distribution) is not type(first)):
            raise ModelError(f"{m.name} is not in the family of {first.name}: one lobe of {first.name} at most")
        if m.lobes and m.lobes[0].shadowing is not None:
            shadowings.setdefault(type(m.lobes[0].shadowing), m.lobes[0].shadowing)
        if m.lobes and m.lobes[0].fresnel is not None:
            reflectances.setdefault(type(m.lobes[0].fresnel), m.lobes[0].fresnel)
    order = lambda d: tuple(d[k] for k in sorted(d, key=lambda t: t.name))  # noqa: E731
    return Family(Lambert(), (Lobe(first),), order(shadowings), order(reflectances))


def families(members: Sequence[Model]) -> dict[str, Family]:
    """Each one-lobe model's family by its component form, one family per distribution; lambert alone joins the
    first family. Models with several lobes, or whose Fresnel terms differ in parameters, get none."""
    by_distribution: dict[type, list[Model]] = {}
    for m in members:
        if len(m.lobes) == 1:
            by_distribution.setdefault(type(m.lobes[0].distribution), []).append(m)
    out: dict[str, Family] = {}
    for group in by_distribution.values():
        params = {m.lobes[0].fresnel.parameters for m in group if m.lobes[0].fresnel is not None}
        if len(params) > 1:
            continue
        fam = family_of(group)
        out.update({m.components_form: fam for m in group})
    if out:
        first = next(iter(out.values()))
        out.update({m.components_form: first for m in members if not m.lobes})
    return out
