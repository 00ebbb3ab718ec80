"""Directions and the four cosines of the local frame (docs/conventions.md section 1).

The normal is N = +z; a direction (theta, phi) is (sin t cos p, sin t sin p, cos t).
L points to the light, E to the eye, H = normalize(L + E).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array
from jax.typing import ArrayLike

from .._pytrees import pytree
from ._numerics import clip


def _cos_sin_degrees(angle_deg: Array) -> tuple[Array, Array]:
    """cos and sin of a polar angle in degrees, accurate to the last digits on [0, 90] (and beyond, away from -90 and 180).

    cos(89.999 deg) computed as cos(deg2rad(x)) loses ~11 digits because the
    radian conversion rounds; sin(deg2rad(90 - x)) does not (90 - x is exact),
    and it is flat where cos is near 1. sin(deg2rad(x)) is accurate wherever
    the sine is not near 0, and near 0 it is x itself, rounded once. Two sines
    rather than both branches of a select: the geometry is a tenth of a fit.
    """
    return jnp.sin(jnp.deg2rad(90.0 - angle_deg)), jnp.sin(jnp.deg2rad(angle_deg))


def direction(theta_deg: ArrayLike, phi_deg: ArrayLike, dtype=None) -> Array:
    """Unit vector(s) of shape (..., 3) for polar angle theta and azimuth phi in degrees."""
    theta = jnp.asarray(theta_deg, dtype=dtype)
    phi = jnp.asarray(phi_deg, dtype=theta.dtype)
    cos_t, sin_t = _cos_sin_degrees(theta)
    cos_p, sin_p = jnp.cos(jnp.deg2rad(phi)), jnp.sin(jnp.deg2rad(phi))
    return jnp.stack(jnp.broadcast_arrays(sin_t * cos_p, sin_t * sin_p, cos_t), axis=-1)


def half_vector(light: ArrayLike, eye: ArrayLike) -> Array:
    """H = (L + E) / |L + E| (the seed's (L + E)/2 is not a unit vector)."""
    s = jnp.asarray(light) + jnp.asarray(eye)
    norm = jnp.linalg.norm(s, axis=-1, keepdims=True)
    return s / jnp.where(norm > 0, norm, 1.0)


@pytree
class Geometry:
    """The cosines every term needs, for arrays of (L, E) pairs.

    ``n_dot_l``, ``n_dot_e``, ``n_dot_h``, ``e_dot_h`` (= L.H) and ``l_dot_e``
    (for the Phong mirror lobe R.E = 2 (N.L)(N.E) - L.E). All are clipped to
    their closed domains so that rounding never steps outside them.

    ``tangential`` holds the x and y components of L and E, shape (..., 4): (Lx, Ly, Ex, Ey),
    which only anisotropic lobes need (tangent = x axis). It is None for geometry given as
    cosines alone; an anisotropic model then says so.
    """

    n_dot_l: Array
    n_dot_e: Array
    n_dot_h: Array
    e_dot_h: Array
    l_dot_e: Array
    tangential: Array | None = None

    @classmethod
    def from_vectors(cls, light: ArrayLike, eye: ArrayLike) -> Geometry:
        light, eye = jnp.asarray(light), jnp.asarray(eye)
        n_dot_l = clip(light[..., 2], 0.0, 1.0)
        n_dot_e = clip(eye[..., 2], 0.0, 1.0)
        l_dot_e = clip(jnp.sum(light * eye, axis=-1), -1.0, 1.0)
        # |L + E| = 2 (E.H), so E.H = sqrt((1 + L.E) / 2) and N.H = (N.L + N.E) / (2 E.H).
        e_dot_h = jnp.sqrt(0.5 * (1.0 + l_dot_e))
        opposite = e_dot_h == 0  # L = -E: both grazing; H is undefined, take N
        n_dot_h = jnp.where(opposite, 1.0, (n_dot_l + n_dot_e) / (2.0 * jnp.where(opposite, 1.0, e_dot_h)))
        tangential = jnp.stack(jnp.broadcast_arrays(light[..., 0], light[..., 1], eye[..., 0], eye[..., 1]), axis=-1)
        return cls(n_dot_l, n_dot_e, clip(n_dot_h, 0.0, 1.0), e_dot_h, l_dot_e, tangential)

    @classmethod
    def from_degrees(
        cls,
        theta_i: ArrayLike,
        phi_i: ArrayLike,
        theta_o: ArrayLike,
        phi_o: ArrayLike,
        dtype=None,
    ) -> Geometry:
        """Geometry from incidence (theta_i, phi_i) and viewing (theta_o, phi_o) in degrees."""
        return cls.from_vectors(direction(theta_i, phi_i, dtype), direction(theta_o, phi_o, dtype))

    @property
    def r_dot_e(self) -> Array:
        """Cosine between E and the mirror direction R = 2 (N.L) N - L."""
        return clip(2.0 * self.n_dot_l * self.n_dot_e - self.l_dot_e, -1.0, 1.0)

    @property
    def shape(self) -> tuple[int, ...]:
        return jnp.shape(self.n_dot_h)

    def half_vector_tangential(self) -> tuple[Array, Array]:
        """(Hx, Hy) = (Lx + Ex, Ly + Ey) / |L + E|, with |L + E| = 2 E.H; (0, 0) where L = -E."""
        if self.tangential is None:
            raise ValueError("an anisotropic lobe needs the directions' x and y components: build the "
                             "Geometry with from_vectors or from_degrees, not from cosines")
        t = self.tangential
        opposite = self.e_dot_h == 0
        scale = jnp.where(opposite, 0.0, 0.5 / jnp.where(opposite, 1.0, self.e_dot_h))
        return (t[..., 0] + t[..., 2]) * scale, (t[..., 1] + t[..., 3]) * scale

    def astype(self, dtype) -> Geometry:
        return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), self)
