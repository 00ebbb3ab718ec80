"""Measurements packed into padded, batched arrays for the jitted solvers."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np
from jax import Array

from .._data._channels import Channels
from .._data._measurements import Measurements
from .._pytrees import pytree
from .._terms._geometry import Geometry
from ._residuals import scales, solid_angle_weights

# Sample counts are padded up to a bucket, so nearby sizes share one compilation: eight buckets per octave
# (padding at most 1/8), at least MIN_PAD. A multiple of 128 padded a 200-sample texel to 256, and every step of
# its solve paid for the 28 % more: fit_many over 200-sample problems 1.89 -> 1.46 ms a problem at 208.
BUCKETS_PER_OCTAVE = 8
MIN_PAD = 16


@pytree
class Data:
    """One problem (or a batch, with a leading axis): angles, values, residual scales, weights.

    The cosines are computed from the angles inside the jitted solver, so
    packing a batch is plain NumPy work.
    """

    theta_i: Array
    phi_i: Array
    theta_o: Array
    phi_o: Array
    y: Array
    divisor: Array  # residual divisor of the chosen kind (sigma, |y| + eps, ...)
    linear_divisor: Array  # divisor for the variable-projection stage (relative for 'log', |y| + 1/cos for 'e2')
    weight: Array  # 0 on padding; cos(theta_i) when cosine weighting is on, else 1
    eps: Array  # the log residuals' offset, per sample
    channel: Array  # channel index per sample (0 for a plain fit; brdffit._channels)

    @property
    def geometry(self) -> Geometry:
        return Geometry.from_degrees(self.theta_i, self.phi_i, self.theta_o, self.phi_o)


def common_quantity(ms: Sequence[Measurements]) -> str:
    quantities = {m.quantity for m in ms}
    return quantities.pop() if len(quantities) == 1 else "brdf"


def padded_length(n: int) -> int:
    """The bucket of ``n`` samples: the next multiple of 2**(floor(log2 n)) / BUCKETS_PER_OCTAVE (1000-2047 -> a
    multiple of 128, as before; 200 -> 208; 44 609 -> 45 056)."""
    n = max(int(n), 1)
    step = max(MIN_PAD, (1 << (n.bit_length() - 1)) // BUCKETS_PER_OCTAVE)
    return -(-n // step) * step


def pack(ms: Sequence[Measurements], kind: str, quantity: str, cosine_weight: bool = False,
         length: int | None = None, dtype=jnp.float64, channels: Channels = Channels()) -> Data:
    """Stack problems of possibly different sizes into (B, N) arrays padded with weight 0."""
    n = length or padded_length(max(len(m) for m in ms))
    # padding: a harmless geometry (30 degrees in, mirror out), value 1, weight 0; every field filled in place
    cols = np.empty((9, len(ms), n), dtype=np.dtype(dtype))
    cols[:] = np.array([30.0, 0.0, 30.0, 180.0, 1.0, 1.0, 1.0, 0.0, 1.0])[:, None, None]
    index = np.zeros((len(ms), n), dtype=np.int32)
    for b, m in enumerate(ms):
        y = m.values_of(quantity)
        sigma = m.sigma_of(quantity)
        radiance = m.cos_theta_i if quantity == "brdf" else np.ones(len(m))  # the quantity -> reflected radiance
        solid = solid_angle_weights(m) if kind == "ngan" else None
        divisor, eps = scales(kind, y, sigma, radiance, solid)
        linear_divisor = scales("relative", y, None)[0] if kind == "log" else divisor
        weight = np.cos(np.radians(m.theta_i)) if cosine_weight else 1.0
        k = len(m)
        for row, field in enumerate((m.theta_i, m.phi_i, m.theta_o, m.phi_o, y, divisor, linear_divisor, weight, eps)):
            cols[row, b, :k] = field
        index[b, :k] = channels.index_of(m)
    # NumPy leaves: jit moves them to the device in one call, cheaper than an eager jnp.asarray per field
    return Data(*cols, index)
