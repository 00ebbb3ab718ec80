"""Minnaert's limb-darkened diffuse reflection.

    f = kd / pi * (cos(theta_i) cos(theta_o)) ** (k_m - 1)

reciprocal in the two directions; k_m = 1 is Lambert, k_m > 1 darkens the surface towards grazing light and
view together, as light refracted into a glossy binder and scattered back out does (the garnet paint's diffuse
part, relative to Lambert, falls from 1.21 at theta_i 10 deg to 0.61 at 80 deg with grazing view).

Reference:
    Minnaert, M. (1941). The reciprocity principle in lunar photometry. Astrophysical Journal 93, 403-410.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike


def minnaert_factor(n_dot_l: ArrayLike, n_dot_e: ArrayLike, k_m: ArrayLike) -> Array:
    """(N.L N.E)^(k_m - 1), the factor on Lambert's kd/pi, for k_m >= 1: 0 on the horizon (1 there at k_m = 1),
    with finite gradients in the cosines and in k_m everywhere (the double-where pattern: the logarithm never
    sees 0)."""
    product = jnp.asarray(n_dot_l) * jnp.asarray(n_dot_e)
    k_m = jnp.asarray(k_m)
    positive = product > 0
    log_product = jnp.log(jnp.where(positive, product, 1.0))
    power = jnp.exp((k_m - 1.0) * log_product)
    return jnp.where(positive, power, jnp.where(k_m == 1.0, 1.0, 0.0))
