"""Smooth maps from an unconstrained z to a bounded parameter, for the optimizer.

    lower and upper finite:  x = lower + (upper - lower) sigmoid(z)
    only lower finite:       x = lower + exp(z)        (kd >= 0 as ks, c2 > 0, n = 1 + exp(z))
    only upper finite:       x = upper - exp(-z)
    unbounded:               x = z
    n ('reflectance'):       F0 = ((n-1)/(n+1))^2 = F0(lower) + (F0(upper) - F0(lower)) (1 + sin z) / 2
    'sine' (closed bounds):  x = lower + (upper - lower) (1 + sin z) / 2   (a diffuse roughness r_d whose optimum
                             is often its bound 0, smooth)

The refractive index is fitted through the normal-incidence reflectance F0,
the scale the data see, with MINUIT's sine map: the bounds are reached at a
finite z where dx/dz = 0, so a metal whose optimum is n -> infinity (F0 -> 1)
converges at the working upper bound instead of crawling towards it. The
diffuse roughness takes the same map for the same reason at its lower bound. The
other maps approach their bounds only as z -> +-inf; the fit reports a
parameter "at its bound" when it gets within a relative 1e-6 of one.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from .._terms._schlick import normal_reflectance as _f0


@dataclasses.dataclass(frozen=True)
class Transform:
    lower: float
    upper: float
    kind: str = "auto"  # or "reflectance" (for n: needs 1 <= lower < upper < inf), or "sine" (finite bounds)

    def __post_init__(self):
        if not self.lower < self.upper:
            raise ValueError(f"bounds ({self.lower}, {self.upper}): lower must be below upper")
        if self.kind == "reflectance" and not (self.lower >= 1.0 and math.isfinite(self.upper)):
            raise ValueError(f"a reflectance transform needs 1 <= lower and a finite upper, got ({self.lower}, {self.upper})")
        if self.kind == "sine" and not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise ValueError(f"a sine transform needs finite bounds, got ({self.lower}, {self.upper})")

    def to_natural(self, z):
        lo, hi = self.lower, self.upper
        if self.kind == "reflectance":
            f_lo, f_hi = _f0(lo), _f0(hi)
            f = f_lo + (f_hi - f_lo) * 0.5 * (1.0 + jnp.sin(z))
            zero = f <= 0
            root = jnp.where(zero, 0.0, jnp.sqrt(jnp.where(zero, 1.0, f)))  # finite gradient at F0 = 0
            return (1.0 + root) / (1.0 - root)
        if self.kind == "sine":
            return lo + (hi - lo) * 0.5 * (1.0 + jnp.sin(z))
        if math.isfinite(lo) and math.isfinite(hi):
            return lo + (hi - lo) * jax.nn.sigmoid(z)
        if math.isfinite(lo):
            return lo + jnp.exp(z)
        if math.isfinite(hi):
            return hi - jnp.exp(-z)
        return z

    def to_unconstrained(self, x):
        """Inverse map; x is first pulled a relative 1e-9 inside the bounds so z stays finite. NumPy in,
        NumPy out (the start grid, built on the host without a JAX computation); a JAX array in, JAX out."""
        lo, hi = self.lower, self.upper
        xp = jnp if isinstance(x, jax.Array) else np
        x = xp.asarray(x, dtype=float)
        if self.kind == "reflectance":
            f_lo, f_hi = _f0(lo), _f0(hi)
            t = xp.clip((((x - 1.0) / (x + 1.0)) ** 2 - f_lo) / (f_hi - f_lo), 0.0, 1.0)
            return xp.arcsin(2.0 * t - 1.0)
        if self.kind == "sine":
            return xp.arcsin(2.0 * xp.clip((x - lo) / (hi - lo), 0.0, 1.0) - 1.0)
        if math.isfinite(lo) and math.isfinite(hi):
            span = hi - lo
            t = xp.clip((x - lo) / span, 1e-9, 1 - 1e-9)
            return xp.log(t) - xp.log1p(-t)
        if math.isfinite(lo):
            return xp.log(xp.maximum(x - lo, 1e-9 * max(abs(lo), 1.0)))
        if math.isfinite(hi):
            return -xp.log(xp.maximum(hi - x, 1e-9 * max(abs(hi), 1.0)))
        return x

    def at_bound(self, x: float, rtol: float = 1e-6) -> str | None:
        """'lower' or 'upper' when x is within rtol of that bound, else None."""
        for side, b in (("lower", self.lower), ("upper", self.upper)):
            if math.isfinite(b) and abs(x - b) <= rtol * max(abs(b), 1.0):
                return side
        return None
