"""Directional-hemispherical reflectance (albedo) of a fitted model, by quadrature over the viewing hemisphere.

    albedo(theta_i) = integral over the hemisphere of f(L, E) cos(theta_o) d omega_o

Midpoint rule in (theta_o, phi_o) with weight sin(theta_o) cos(theta_o); the
default 512 x 256 grid resolves lobes down to c3 ~ 0.03 (relative error below
1e-3, checked against a Lambertian's albedo kd and a finer grid in the tests).
The colour of a material under diffuse light is the colour of this albedo.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .._models._model import Model
from .._terms._geometry import Geometry


def directional_albedo(mod: Model, params: Mapping[str, float], theta_i_deg: float = 0.0,
                       n_theta: int = 512, n_phi: int = 256) -> float:
    theta = (np.arange(n_theta) + 0.5) * (0.5 * math.pi / n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * math.pi / n_phi) - math.pi
    t, p = np.meshgrid(theta, phi, indexing="ij")
    geom = Geometry.from_degrees(theta_i_deg, 0.0, np.degrees(t), np.degrees(p))
    f = np.asarray(mod.brdf(dict(params), geom))
    weight = np.sin(t) * np.cos(t) * (0.5 * math.pi / n_theta) * (2 * math.pi / n_phi)
    return float(np.sum(f * weight))
