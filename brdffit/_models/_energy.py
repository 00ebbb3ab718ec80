"""Directional-hemispherical reflectance (albedo) of a model, by quadrature over the viewing hemisphere,
and the energy check that goes with it.

    albedo(theta_i) = integral over the hemisphere of f(L, E) cos(theta_o) d omega_o

Quadrature on directions centred on the mirror direction, denser towards it (where a sharp lobe is):
against the same rule on 2048 x 1024 points the default 256 x 128 are within 1e-4 for GGX lobes down to
c3 = 0.03 at every theta_i up to 85 degrees, grazing included (where a midpoint grid in (theta_o, phi_o)
of the same size is off by 30-80 %: the lobe is squeezed against the horizon); the energy check's
128 x 64 within 1e-3 down to c3 = 0.05 (4e-3 for c3 = 0.03 at 85 degrees). Mitsuba 3's importance
sampling of its GGX conductor agrees (tests/test_mitsuba.py).
A passive surface reflects no more than it receives: albedo <= 1 at every theta_i.
The colour of a material under diffuse light is the colour of its albedo.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .._programs import QUICK_COMPILE, program
from .._terms._geometry import Geometry
from ._model import Model

ENERGY_ANGLES = (0.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0)
IMPLAUSIBLE = "not physically plausible"  # how the energy verdict begins, for code that sorts warnings
ENERGY_TOLERANCE = 0.005  # the quadrature's own error for the sharpest lobes it resolves, and a little more


def _mirror_centred(theta_i_deg: float, n_psi: int, n_chi: int):
    """Directions E around the mirror direction R of L = (theta_i, 0): E = cos psi R + sin psi (cos chi T1 + sin chi T2),
    psi = pi u^2 on a midpoint grid in u (cells shrink towards R, where a sharp lobe is), with the weight
    sin psi dpsi dchi. Returns (L, E, weight); directions below the horizon are kept (their cos is < 0)."""
    ti = math.radians(theta_i_deg)
    light = np.array([math.sin(ti), 0.0, math.cos(ti)])
    r, t1, t2 = np.array([-light[0], 0.0, light[2]]), np.array([light[2], 0.0, light[0]]), np.array([0.0, 1.0, 0.0])
    u = (np.arange(n_psi) + 0.5) / n_psi
    psi = math.pi * u * u
    chi = (np.arange(n_chi) + 0.5) * (2 * math.pi / n_chi)
    ps, ch = np.meshgrid(psi, chi, indexing="ij")
    eye = (np.cos(ps)[..., None] * r + np.sin(ps)[..., None] * (np.cos(ch)[..., None] * t1 + np.sin(ch)[..., None] * t2))
    weight = np.sin(ps) * (2 * math.pi * np.meshgrid(u, chi, indexing="ij")[0] / n_psi) * (2 * math.pi / n_chi)
    return light, eye, weight


def _albedo_structure(mod, *arrays):
    return 0  # one array: (channels, angles)


@program(_albedo_structure, cpu_options=QUICK_COMPILE)
def _albedos(mod: Model, params, light, eye, weight):
    """(channels, angles) albedo: ``params`` leaves of shape (channels, 1, 1, 1), the quadrature of :func:`_rules`
    (``weight`` includes cos theta_o, and is 0 below the horizon, where f may be inf). The directions' cosines are
    computed here, in the one program a process loads for its energy check (a second, for the cosines alone, had
    cost a warm command 0.03 s to load, and saved a call 0.6 ms of its 1.2)."""
    geom = Geometry.from_vectors(jnp.broadcast_to(light[:, None, None, :], eye.shape), eye)
    return jnp.sum(jnp.where(weight > 0, mod.brdf(params, geom), 0.0) * weight, axis=(-2, -1))


@functools.lru_cache(maxsize=8)
def _rules(theta_i_deg: tuple[float, ...], n_psi: int, n_chi: int, precision) -> tuple[jax.Array, ...]:
    """The quadrature of every angle, stacked, on the device: (the lights, the eyes, the weight times cos theta_o).
    Built once per (angles, size, precision), since it does not change with the parameters: building it on the host
    cost 4.9 ms, more than the 2000-sample fit it checks (4.8 ms); passing the directions from the host on every call
    still 1.3 of the check's 2.0 ms (measured)."""
    light, eye, weight = (np.stack(parts) for parts in zip(*[_mirror_centred(t, n_psi, n_chi) for t in theta_i_deg]))
    cos_o = eye[..., 2]
    return tuple(jax.device_put(x) for x in (light, eye, np.where(cos_o > 0, cos_o * weight, 0.0)))


def _albedo(mod: Model, params: Mapping[str, np.ndarray], theta_i_deg, n_psi: int, n_chi: int) -> np.ndarray:
    """(channels, angles) albedo for ``params`` of shape (channels,) at the angles ``theta_i_deg``: one program."""
    rules = _rules(tuple(float(t) for t in np.atleast_1d(theta_i_deg)), n_psi, n_chi,
                   jax.dtypes.canonicalize_dtype(np.float64))
    stacked = {k: np.asarray(v, dtype=float).reshape(-1, 1, 1, 1) for k, v in params.items()}
    return np.asarray(_albedos(mod, stacked, *rules))


def directional_albedo(mod: Model, params: Mapping[str, float], theta_i_deg: float = 0.0,
                       n_psi: int = 256, n_chi: int = 128) -> float:
    """The albedo at one incidence angle; ``params`` of one channel (plain names)."""
    return float(_albedo(mod, {k: np.atleast_1d(v) for k, v in params.items()}, theta_i_deg, n_psi, n_chi)[0, 0])


@dataclasses.dataclass(frozen=True)
class Energy:
    """Albedo over incidence angle, for each channel: ``albedo[c][j]`` at ``theta_i[j]`` for channel ``labels[c]``."""

    theta_i: tuple[float, ...]
    labels: tuple[str, ...]
    albedo: tuple[tuple[float, ...], ...]

    @property
    def maximum(self) -> tuple[float, float, str]:
        """(the largest albedo, its theta_i, its channel)."""
        c, j = np.unravel_index(int(np.argmax(self.albedo)), np.shape(self.albedo))
        return float(self.albedo[c][j]), self.theta_i[j], self.labels[c]

    @property
    def plausible(self) -> bool:
        return self.maximum[0] <= 1.0 + ENERGY_TOLERANCE

    def verdict(self) -> str:
        value, at, label = self.maximum
        where = f" in channel {label}" if label else ""
        if self.plausible:
            return f"energy conserved: the albedo is at most {value:.3g} (at theta_i {at:g} degrees{where})"
        return (f"{IMPLAUSIBLE}: the albedo reaches {value:.3g} > 1 at theta_i {at:g} degrees{where}, "
                "more light reflected than received. Smith shadowing (ggx, ggx-conductor) keeps a lobe's albedo "
                "physical; or bound kd and ks (--bounds)")

    def to_json(self) -> dict:
        return {"theta_i": list(self.theta_i), "albedo": {lab or "all": list(a) for lab, a in zip(self.labels, self.albedo)},
                "plausible": self.plausible, "verdict": self.verdict()}


def energy(mod: Model, channel_params: Mapping[str, Mapping[str, float]], theta_i=ENERGY_ANGLES,
           n_psi: int = 128, n_chi: int = 64) -> Energy:
    """The albedo of each channel's parameters (label -> params; one entry '' for a plain fit) over ``theta_i``,
    all channels and angles in one compiled program."""
    labels = tuple(channel_params)
    stacked = {k: np.array([float(channel_params[c][k]) for c in labels]) for k in mod.param_names}
    albedo = _albedo(mod, stacked, theta_i, n_psi, n_chi)  # (channels, angles)
    return Energy(tuple(float(x) for x in theta_i), labels, tuple(tuple(float(v) for v in row) for row in albedo))
