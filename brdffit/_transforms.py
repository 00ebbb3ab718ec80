"""Smooth maps from an unconstrained z to a bounded parameter, for the optimizer.

    lower and upper finite:  x = lower + (upper - lower) sigmoid(z)
    only lower finite:       x = lower + exp(z)        (kd >= 0 as ks, c2 > 0, n = 1 + exp(z))
    only upper finite:       x = upper - exp(-z)
    unbounded:               x = z

A parameter at a bound is approached, not reached (z -> +-inf); the fit
reports it "at its bound" when it gets within a relative 1e-6 of one.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Transform:
    lower: float
    upper: float

    def __post_init__(self):
        if not self.lower < self.upper:
            raise ValueError(f"bounds ({self.lower}, {self.upper}): lower must be below upper")

    def to_natural(self, z):
        lo, hi = self.lower, self.upper
        if math.isfinite(lo) and math.isfinite(hi):
            return lo + (hi - lo) * jax.nn.sigmoid(z)
        if math.isfinite(lo):
            return lo + jnp.exp(z)
        if math.isfinite(hi):
            return hi - jnp.exp(-z)
        return z

    def to_unconstrained(self, x):
        """Inverse map; x is first pulled a relative 1e-9 inside the bounds so z stays finite."""
        lo, hi = self.lower, self.upper
        x = jnp.asarray(x, dtype=float)
        if math.isfinite(lo) and math.isfinite(hi):
            span = hi - lo
            t = jnp.clip((x - lo) / span, 1e-9, 1 - 1e-9)
            return jnp.log(t) - jnp.log1p(-t)
        if math.isfinite(lo):
            return jnp.log(jnp.maximum(x - lo, 1e-9 * max(abs(lo), 1.0)))
        if math.isfinite(hi):
            return -jnp.log(jnp.maximum(hi - x, 1e-9 * max(abs(hi), 1.0)))
        return x

    def at_bound(self, x: float, rtol: float = 1e-6) -> str | None:
        """'lower' or 'upper' when x is within rtol of that bound, else None."""
        for side, b in (("lower", self.lower), ("upper", self.upper)):
            if math.isfinite(b) and abs(x - b) <= rtol * max(abs(b), 1.0):
                return side
        return None
