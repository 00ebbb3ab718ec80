"""A family of one-lobe models in one compiled program: the components as runtime switches.

``select`` fits ~30 candidates, the subsets of a few presets and their Schlick variants, and a fit's
compilation costs seconds each. Every candidate is one member of a family,

    I = s_d kd/pi (N.L) + s_l ks D_i F_j A_ik     (and f = I / (N.L))

with s_d, s_l in {0, 1} switching the diffuse term and the lobe, D_i one of the family's distributions,
F_0 = 1 and F_1, F_2, ... its Fresnel terms (exact, Schlick), A_i0 the lobe of D_i without shadowing and
A_i1, ... with each shadowing term. The switches are runtime values (the fit passes them with its fixed
parameters), so one program serves every member; a parameter the member lacks (n without Fresnel, the
other distributions' roughness) is held at its start by the fit (brdffit._fit._objective), and its column
of the Jacobian dropped. The switches choose by ``lax.switch``, so a member's fit evaluates its own
components only; a batch of members with different switches (vmapped) evaluates every option.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
from jax import Array

from .._terms._geometry import Geometry
from ._model import Distribution, Lambert, Lobe, Model, ModelError, Params, Reflectance, Shadowing, _LobeParams, lobe_value
from ._parameters import KD, KS, Parameter

DIFFUSE, LOBE, DISTRIBUTION = "switch:diffuse", "switch:lobe", "switch:distribution"
SHADOWING, FRESNEL = "switch:shadowing", "switch:fresnel"


def _choose(index: Array, options: Sequence[Callable[[], Array]], shape, dtype) -> Array:
    """options[index](), by ``lax.switch``: where the index is the same for the whole computation (a fit's switches,
    held fixed) only the chosen option is evaluated (a family member's fit 103 -> 60 ms, 2000 samples; they had all
    been evaluated and one picked by ``where``), and an unchosen one, which may be infinite at grazing angles, never
    reaches a gradient. Under vmap with a batched index JAX evaluates every option and selects."""
    branches = [lambda f=f: jnp.broadcast_to(f(), shape).astype(dtype) for f in options]
    return jax.lax.switch(jnp.asarray(index).astype(jnp.int32), branches) if len(branches) > 1 else branches[0]()


@dataclasses.dataclass(frozen=True)
class Family(Model):
    """The diffuse term and one lobe of one of ``distributions`` with a choice of ``shadowings`` and
    ``reflectances`` (each also absent), picked by the runtime switches :data:`DIFFUSE`, :data:`LOBE`,
    :data:`DISTRIBUTION`, :data:`SHADOWING`, :data:`FRESNEL` in the parameters. Build one with
    :func:`family_of`; :meth:`switches` gives a member's."""

    distributions: tuple[Distribution, ...] = ()
    shadowings: tuple[Shadowing, ...] = ()
    reflectances: tuple[Reflectance, ...] = ()

    def __post_init__(self):
        super().__post_init__()
        if not self.distributions or self.diffuse is None or self.lobes != (Lobe(self.distributions[0]),):
            raise ModelError("a family has the diffuse term and one lobe of one of its distributions")
        if len({r.parameters for r in self.reflectances}) > 1:
            raise ModelError("a family's Fresnel terms must share their parameters: "
                             f"{', '.join(r.name for r in self.reflectances)} do not")

    @property
    def name(self) -> str:
        options = ["|".join(d.name for d in self.distributions), *(s.name for s in self.shadowings),
                   *(r.name for r in self.reflectances)]
        return "family of lambert+" + "|".join(options)

    def _nonlinear(self, d: Distribution) -> tuple[Parameter, ...]:
        return tuple(p for p in type(d).parameters if not p.linear)

    @property
    def parameters(self) -> tuple[Parameter, ...]:
        shape = {p.name: p for d in self.distributions for p in self._nonlinear(d)}  # phong lobes share shininess
        fresnel = self.reflectances[0].parameters if self.reflectances else ()
        return (KD, KS) + tuple(shape.values()) + fresnel

    @property
    def switch_names(self) -> tuple[str, ...]:
        return DIFFUSE, LOBE, DISTRIBUTION, SHADOWING, FRESNEL

    def switches(self, member: Model) -> dict[str, float]:
        """The switch values that make this family ``member``; a :class:`ModelError` when it is not one."""
        if len(member.lobes) > 1:
            raise ModelError(f"{member.name} has {len(member.lobes)} lobes; a family has one")
        lobe = member.lobes[0] if member.lobes else None
        which = shadowing = fresnel = 0
        if lobe is not None:
            kinds = [type(d) for d in self.distributions]
            shadows = [type(s) for s in self.shadowings]
            fresnels = [type(r) for r in self.reflectances]
            ok = (type(lobe.distribution) in kinds
                  and (lobe.shadowing is None or type(lobe.shadowing) in shadows)
                  and (lobe.fresnel is None or type(lobe.fresnel) in fresnels))
            if not ok:
                raise ModelError(f"{member.name} ({member.components_form}) is not a member of the {self.name}: "
                                 "fit it without a family, or build its own with brdffit.family_of")
            which = kinds.index(type(lobe.distribution))
            shadowing = 0 if lobe.shadowing is None else 1 + shadows.index(type(lobe.shadowing))
            fresnel = 0 if lobe.fresnel is None else 1 + fresnels.index(type(lobe.fresnel))
        return {DIFFUSE: float(member.diffuse is not None), LOBE: float(lobe is not None),
                DISTRIBUTION: float(which), SHADOWING: float(shadowing), FRESNEL: float(fresnel)}

    def held(self, params: Params) -> dict[str, Array]:
        used: dict[str, Array] = {}  # 1.0 where some chosen distribution uses the parameter
        for i, d in enumerate(self.distributions):
            chosen = jnp.where((params[LOBE] == 1) & (params[DISTRIBUTION] == i), 1.0, 0.0)
            for p in self._nonlinear(d):
                used[p.name] = jnp.maximum(used.get(p.name, 0.0), chosen)
        if self.reflectances:
            with_fresnel = jnp.where((params[LOBE] == 1) & (params[FRESNEL] != 0), 1.0, 0.0)
            used.update({p.name: with_fresnel for p in self.reflectances[0].parameters})
        return {name: 1.0 - on for name, on in used.items()}

    def linear_basis(self, params: Params, geom: Geometry, quantity: str = "brdf") -> dict[str, Array]:
        if quantity not in ("brdf", "intensity"):
            raise ValueError(f"quantity must be 'brdf' or 'intensity', not {quantity!r}")
        p = _LobeParams(params, "")
        dtype = jnp.result_type(geom.n_dot_l)
        diffuse = jnp.full(geom.shape, 1.0 / math.pi, dtype) * (geom.n_dot_l if quantity == "intensity" else 1.0)
        one = jnp.ones(geom.shape, dtype)
        shape = geom.shape
        fresnel = _choose(params[FRESNEL], [lambda: one] + [functools.partial(r.reflectance, p, geom)
                                                          for r in self.reflectances], shape, dtype)
        d = _choose(params[DISTRIBUTION], [functools.partial(dist.distribution, p, geom)
                                           for dist in self.distributions], shape, dtype)
        attenuations = []  # one per (distribution, shadowing or none)
        for dist in self.distributions:
            for shadowing in (None, *self.shadowings):
                try:
                    attenuations.append(functools.partial(Lobe(dist, shadowing).attenuation, p, geom, quantity))
                except ModelError:  # Smith on a distribution without a Smith Lambda: never a member
                    attenuations.append(lambda: one)
        index = params[DISTRIBUTION] * (1 + len(self.shadowings)) + params[SHADOWING]
        specular = lobe_value(d * fresnel, _choose(index, attenuations, shape, dtype))
        # where, not a product: a switched-off lobe may be infinite at grazing angles (no shadowing)
        return {"kd": jnp.where(params[DIFFUSE] == 1, diffuse, 0.0), "ks": jnp.where(params[LOBE] == 1, specular, 0.0)}


def family_of(members: Sequence[Model]) -> Family:
    """The smallest family that holds every model of ``members`` (at most one lobe each, Fresnel terms with
    the same parameters); a :class:`ModelError` naming the one that does not fit."""
    distributions, shadowings, reflectances = {}, {}, {}
    for m in members:
        if len(m.lobes) > 1:
            raise ModelError(f"{m.name} has {len(m.lobes)} lobes; a family's members have one at most")
        for lobe in m.lobes:
            distributions.setdefault(type(lobe.distribution), lobe.distribution)
            if lobe.shadowing is not None:
                shadowings.setdefault(type(lobe.shadowing), lobe.shadowing)
            if lobe.fresnel is not None:
                reflectances.setdefault(type(lobe.fresnel), lobe.fresnel)
    if not distributions:
        raise ModelError("a family needs a member with a lobe (lambert alone has no distribution to share)")
    if len({r.parameters for r in reflectances.values()}) > 1:
        raise ModelError(f"the Fresnel terms {', '.join(r.name for r in reflectances.values())} have different "
                         "parameters: fit their models in separate families")
    order = lambda d: tuple(d[k] for k in sorted(d, key=lambda t: t.name))  # noqa: E731
    dists = order(distributions)
    return Family(Lambert(), (Lobe(dists[0]),), distributions=dists, shadowings=order(shadowings),
                  reflectances=order(reflectances))


def families(members: Sequence[Model]) -> dict[str, Family]:
    """The family of each model of ``members`` that can share one, by component form: the one-lobe models,
    grouped by their Fresnel terms' parameters (dielectric n; a conductor's n, k), and lambert alone. A
    model alone in its group, with several lobes, with another diffuse term than Lambert, or a renderer's preset
    gets none (its own program is faster, or the family has no switch for it)."""
    groups: dict[tuple, list[Model]] = {}
    for m in members:
        if type(m) is Model and m.sheen is None and len(m.lobes) == 1 and (
                m.diffuse is None or isinstance(m.diffuse, Lambert)):
            fresnel = m.lobes[0].fresnel
            groups.setdefault(() if fresnel is None else fresnel.parameters, []).append(m)
    if () in groups and len(groups) > 1:  # members without Fresnel join the first group that has it
        groups[next(k for k in groups if k)].extend(groups.pop(()))
    out: dict[str, Family] = {}
    for group in groups.values():
        if len({m.components_form for m in group}) < 2:
            continue
        fam = family_of(group)
        out.update({m.components_form: fam for m in group})
    if out:
        first = next(iter(out.values()))
        out.update({m.components_form: first for m in members
                    if type(m) is Model and m.sheen is None and not m.lobes and isinstance(m.diffuse, Lambert)})
    return out
