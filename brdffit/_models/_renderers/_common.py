"""What the renderers' BRDFs share: the normalized GGX distribution and Schlick's weight (F0 of an index:
brdffit._terms._schlick.normal_reflectance)."""

from __future__ import annotations

import math

from jax import Array


def d_ggx(n_dot_h: Array, alpha: Array) -> Array:
    """The area-normalized GGX (Trowbridge-Reitz) distribution alpha^2 / (pi ((N.H)^2 (alpha^2 - 1) + 1)^2) [1/sr].

    The denominator (N.H)^2 (alpha^2 - 1) + 1 is evaluated as sin^2 + alpha^2 cos^2: positive for every alpha > 0,
    with no cancellation near the peak of a sharp lobe."""
    c2 = n_dot_h * n_dot_h
    a2 = alpha * alpha
    denominator = (1.0 - c2) + a2 * c2
    return a2 / (math.pi * denominator * denominator)
