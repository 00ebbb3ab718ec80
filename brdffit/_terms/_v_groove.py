"""The V-groove geometrical attenuation (shadowing and masking) factor G.

References:
    Torrance, K. E. & Sparrow, E. M. (1967). Theory for off-specular reflection
    from roughened surfaces. JOSA 57(9), 1105-1114.
    Blinn, J. F. (1977). Models of light reflection for computer synthesized
    pictures. SIGGRAPH '77, 192-198 (G = min(1, Gb, Gc)).
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike


def _slope(n_dot_h: Array, e_dot_h: Array) -> Array:
    """a = 2 (N.H) / (E.H), the common factor of the masked and shadowed cases."""
    zero = e_dot_h == 0
    return jnp.where(zero, 0.0, 2.0 * n_dot_h / jnp.where(zero, 1.0, e_dot_h))


def g_v_groove(n_dot_l: ArrayLike, n_dot_e: ArrayLike, n_dot_h: ArrayLike, e_dot_h: ArrayLike) -> Array:
    """G = min(1, 2(N.H)(N.E)/(E.H), 2(N.H)(N.L)/(E.H)), in [0, 1].

    Case a (no attenuation), b (masking of the reflected light), c (shadowing
    of the incident light). All cosines in [0, 1]; G = 0 when E.H = 0.
    """
    n_dot_l, n_dot_e, n_dot_h, e_dot_h = (jnp.asarray(x) for x in (n_dot_l, n_dot_e, n_dot_h, e_dot_h))
    a = _slope(n_dot_h, e_dot_h)
    return jnp.minimum(1.0, a * jnp.minimum(n_dot_e, n_dot_l))


def g_over_cosines(n_dot_l: Array, n_dot_e: Array, n_dot_h: Array, e_dot_h: Array) -> Array:
    """G / ((N.E)(N.L)) with the 1/(N.E) and 1/(N.L) cancelled analytically.

    With m = min(N.E, N.L), M = max(N.E, N.L) and a = 2 N.H / E.H:
    G/(mM) = 1/(mM) when a m >= 1, else a/M, which stays finite as either
    cosine goes to 0 (double-``where`` keeps the unused branch finite too).
    """
    a = _slope(n_dot_h, e_dot_h)
    small, large = jnp.minimum(n_dot_e, n_dot_l), jnp.maximum(n_dot_e, n_dot_l)
    unattenuated = a * small >= 1.0
    safe_small = jnp.where(unattenuated, small, 1.0)
    both_zero = large == 0
    safe_large = jnp.where(both_zero, 1.0, large)
    return jnp.where(unattenuated, 1.0 / (safe_small * safe_large), jnp.where(both_zero, a, a / safe_large))
