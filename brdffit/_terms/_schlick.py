"""Schlick's approximation of the Fresnel reflectance.

Reference:
    Schlick, C. (1994). An inexpensive BRDF model for physically-based
    rendering. Computer Graphics Forum 13(3), 233-246.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from ._numerics import clip


def normal_reflectance(n):
    """F0 = ((n - 1)/(n + 1))^2, the Fresnel reflectance at normal incidence (floats or arrays)."""
    return ((n - 1.0) / (n + 1.0)) ** 2


def index_from_reflectance(f0):
    """The inverse of :func:`normal_reflectance` for n >= 1: n = (1 + sqrt F0)/(1 - sqrt F0)."""
    root = f0 ** 0.5
    return (1.0 + root) / (1.0 - root)


def schlick(c: ArrayLike, n: ArrayLike) -> Array:
    """F ~ F0 + (1 - F0)(1 - c)^5 with F0 = ((n - 1)/(n + 1))^2.

    Exact at c = 0 and c = 1. Largest error against :func:`fresnel`: +0.036
    for n = 1.5 (at 85.0 degrees), +0.035 for n = 1.8 (85.4 degrees), and +0.50
    for n = 200 (89.7 degrees, where the exact curve dips to 0.5 and Schlick's does not).
    Domain: c in [0, 1] (clipped), n >= 1.
    """
    c, n = jnp.asarray(c), jnp.asarray(n)
    c = clip(c, 0.0, 1.0)
    f0 = normal_reflectance(n)
    return f0 + (1.0 - f0) * (1.0 - c) ** 5


def schlick_weight(cos: ArrayLike) -> Array:
    """(1 - cos)^5, clipped to [0, 1]: Schlick's weight, shared by the renderers' Fresnel and Burley's diffuse."""
    m = jnp.clip(1.0 - jnp.asarray(cos), 0.0, 1.0)
    return (m * m) * (m * m) * m
