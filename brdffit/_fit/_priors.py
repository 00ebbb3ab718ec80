"""Priors for the posterior fits: uniform or log-uniform per parameter, overridable.

Each prior is uniform in its *sampling space*: the natural value for
'uniform', log(x - offset) for 'log-uniform', and for 'reflectance' (the
default for n) the normal-incidence Fresnel reflectance F0 = ((n-1)/(n+1))^2.
The sampler works in that space, where the prior is flat.

Why F0 for n: the data see n through F, and for a metal F0 -> 1 as n -> inf.
A flat prior on F0 in [0, 1) turns "n is somewhere large" into a posterior
piled against F0 = 1, which the sampler explores well and which reads as an
honest lower bound on n; a log-uniform n - 1 leaves a long flat ridge instead.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import jax.numpy as jnp

from .._data._channels import base_name
from .._models._parameters import Parameter, lobe_base
from .._terms._schlick import index_from_reflectance, normal_reflectance


@dataclasses.dataclass(frozen=True)
class Prior:
    """An MCMC prior on one parameter: ``kind`` 'uniform' or 'log-uniform' between ``lower`` and ``upper``
    (``offset`` shifts a log-uniform one, e.g. n - 1)."""

    kind: str  # 'uniform' or 'log-uniform'
    lower: float
    upper: float
    offset: float = 0.0

    def __post_init__(self):
        if self.kind not in ("uniform", "log-uniform", "reflectance"):
            raise ValueError(f"prior kind {self.kind!r}: use 'uniform', 'log-uniform' or 'reflectance' (for n)")
        if self.kind == "reflectance" and not self.lower >= 1.0:
            raise ValueError(f"a reflectance prior is for n >= 1, got lower {self.lower}")
        if not self.lower < self.upper:
            raise ValueError(f"prior bounds ({self.lower}, {self.upper}): lower must be below upper")
        if self.kind == "log-uniform" and not self.lower > self.offset:
            raise ValueError(f"log-uniform prior needs lower > {self.offset}, got {self.lower}")

    @property
    def space_bounds(self) -> tuple[float, float]:
        return self.to_space(self.lower), self.to_space(self.upper)

    def to_natural(self, u):
        if self.kind == "uniform":
            return u
        if self.kind == "log-uniform":
            return self.offset + jnp.exp(u)
        return index_from_reflectance(u)

    def to_space(self, x: float) -> float:
        if self.kind == "uniform":
            return x
        if self.kind == "log-uniform":
            return math.log(max(x - self.offset, 1e-300))
        return normal_reflectance(x)

    def describe(self) -> str:
        if self.kind == "reflectance":
            return f"uniform in F0 = ((n-1)/(n+1))^2, n in [{self.lower:g}, {self.upper:g}]"
        what = "x" if self.offset == 0 else f"x - {self.offset:g}"
        return f"{self.kind} on {what if self.kind == 'log-uniform' else 'x'} in [{self.lower:g}, {self.upper:g}]"


DEFAULT_PRIORS: dict[str, Prior] = {
    "kd": Prior("uniform", 0.0, 1.0),
    "ks": Prior("log-uniform", 1e-4, 1e3),
    "c3": Prior("uniform", 1e-4, 1.0),
    "c2": Prior("log-uniform", 1e-2, 1e3),
    "shininess": Prior("log-uniform", 0.1, 1e5),
    "n": Prior("reflectance", 1.001, 1e4),
    "noise": Prior("log-uniform", 1e-8, 1e3),  # the residuals' scale, inferred when the data have no sigma
}


def priors_for(names, overrides: Mapping[str, Prior | tuple] | None = None,
               parameters: Mapping[str, Parameter] | None = None) -> dict[str, Prior]:
    """The priors for ``names``, with overrides given as Prior or (kind, lower, upper[, offset]).

    The default for a name is its Parameter's own ``prior`` where it declares one (a conductor's n,
    k, m), else DEFAULT_PRIORS by the name without its channel and lobe suffixes ('ks[R]', 'ks_2': 'ks').
    """
    overrides = dict(overrides or {})
    parameters = parameters or {}
    unknown = set(overrides) - set(names) - {base_name(n) for n in names}
    if unknown:
        raise ValueError(f"priors given for {', '.join(sorted(unknown))}, which are not fitted; fitted: {', '.join(names)}")
    out = {}
    for n in names:
        base = base_name(n)
        declared = parameters.get(base)
        default = Prior(*declared.prior) if declared is not None and declared.prior else DEFAULT_PRIORS[lobe_base(base)]
        p = overrides.get(n, overrides.get(base, default))
        if not isinstance(p, Prior):
            p = Prior(*p, offset=1.0) if default.kind == "reflectance" and p[0] == "log-uniform" and len(p) == 3 \
                else Prior(*p)
        out[n] = p
    return out
