"""A member's fit through its family's program (brdffit._models._family): one compilation for every member.

The member's own Spec says what is fitted and reported; the Route runs the family's Spec with the member's
switches among the fixed values, from the member's own start grid (embedded in the family's parameters
and padded to the family grid's length, so every member passes arrays of one shape), and hands back the
member's columns of the estimate and the Jacobian. The optimum is the member's: the family's value equals
the member's at every sample, and the parameters the member lacks are held at their start."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from .._data._channels import Channels, base_name
from .._models._family import Family
from ._objective import Spec, _channels_for, _make_spec
from ._solve import Search, Solution, _start_grid, start_axes


@dataclasses.dataclass(frozen=True)
class Route:
    spec: Spec  # the family's
    fixed: Mapping[str, float]  # the member's fixed values and switches
    grid: np.ndarray  # the member's starts, in the family's unconstrained parameters
    groups: np.ndarray
    columns: tuple[int, ...]  # where each of the member's free parameters is among the family's
    nonlinear_columns: tuple[int, ...]  # where each of the member's nonlinear parameters is among the family's

    def searches(self, searches: Sequence[Search]) -> list[Search]:
        """Continuations' starts of the member (its own unconstrained parameters) as the family's: the parameters the
        member lacks at its grid's first start (their defaults). The family's transforms are the member's (its
        bounds), so an unconstrained value means the same parameter value in both."""
        out = []
        for s in searches:
            u = np.array(self.grid[0], dtype=float)
            u[list(self.nonlinear_columns)] = np.asarray(s.u_start, dtype=float)
            out.append(dataclasses.replace(s, u_start=u))
        return out

    def member(self, raw: Solution) -> Solution:
        """The family's solution as the member's: its parameters' estimates and Jacobian columns."""
        cols = list(self.columns)
        search = dataclasses.replace(raw.search, u_start=np.asarray(raw.search.u_start)[list(self.nonlinear_columns)])
        return dataclasses.replace(raw, estimate=raw.estimate[cols], jacobian=raw.jacobian[:, cols], search=search)


def route(member: Spec, family: Family, fixed: Mapping[str, float], requested: Channels) -> Route:
    """How to fit ``member`` (its spec built from the user's ``fixed`` and channels ``requested``) in
    ``family``'s program. Every member of one family, fitted with the same options, gets the same family Spec."""
    fixed = {**fixed, **family.switches(member.model)}
    bounds = {base_name(n): (tr.lower, tr.upper) for n, tr in member.nonlinear}
    bounds.update({n: (lo, hi) for n, lo, hi in member.linear})
    # the member's channels where it has the parameter; the request's for those it lacks (held, so either
    # would do: the request's is what every member with the parameter has, so all share one program)
    wanted = set(member.channels.per_channel) | (set(_channels_for(family, requested).per_channel) - set(
        member.model.param_names))
    channels = dataclasses.replace(member.channels, per_channel=tuple(p for p in family.param_names if p in wanted))
    fam = _make_spec(family, member.kind, member.quantity, fixed, bounds, member.max_steps,
                     member.rtol, member.refine, channels)
    # Levenberg-Marquardt continues every member: Gauss-Newton cycles on some (a lobe without the diffuse term,
    # measured on the mgo file), and its fallback would compile the whole family a second time (7 s, measured)
    fam = dataclasses.replace(fam, continuation="LevenbergMarquardt")
    own, own_groups = _start_grid(member)
    length = _grid_length(family, fam)
    grid = _embed(own, member, fam, length)
    groups = np.concatenate([own_groups, np.full(length - len(own), own_groups[-1], own_groups.dtype)])
    family_nonlinear = [n for n, _ in fam.nonlinear]
    return Route(fam, fixed, grid, groups, tuple(fam.free_names.index(n) for n in member.free_names),
                 tuple(family_nonlinear.index(n) for n, _ in member.nonlinear))


def _grid_length(family: Family, fam: Spec) -> int:
    """The most starts a member can have: one distribution's parameters' start grid times the Fresnel term's
    (a member never uses two distributions, so the family's full product would be wasted)."""
    axes = start_axes(fam)
    fresnel = math.prod(len(axes.get(p.name, [0])) for p in (family.reflectances[0].parameters if
                                                                  family.reflectances else ()))
    shapes = [math.prod(len(axes.get(p.name, [0])) for p in type(d).parameters if not p.linear)
              for d in family.distributions]
    return max(shapes) * fresnel


def _embed(own: np.ndarray, member: Spec, fam: Spec, length: int) -> np.ndarray:
    """The member's starts as the family's: its parameters' columns, the others at their defaults' values; the
    last start repeated up to ``length`` rows (a repeated start changes no minimum)."""
    defaults = {p.name: p.default for p in fam.model.parameters}
    names = [n for n, _ in member.nonlinear]
    out = np.empty((length, len(fam.nonlinear)))
    for j, (name, tr) in enumerate(fam.nonlinear):
        if name in names:
            column = own[:, names.index(name)]
            out[:, j] = np.concatenate([column, np.full(length - len(own), column[-1])])
        else:
            value = min(max(defaults[base_name(name)], tr.lower), tr.upper)
            out[:, j] = tr.to_unconstrained(value)
    return out
