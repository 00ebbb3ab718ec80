"""A sphere of a fitted material, rendered in NumPy without matplotlib: orthographic view, one distant light."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .._judge._rendered import sphere_frame
from .._models._model import Model
from .._models._names import model
from .._terms._geometry import Geometry


def sphere_image(mod: Model, params: Mapping[str, float], light_angle_deg: float, size: int = 160) -> np.ndarray:
    """Radiance of a unit sphere of the material, orthographic view along -z, light in the x-z plane.

    ``light_angle_deg`` is the light's angle from the viewing direction: 0 lights it
    perpendicularly (from the camera), ~80 tangentially (grazing from the side). Pixels off
    the sphere or facing away from the light are 0. Value per pixel: brdf (N.L), per unit irradiance.
    """
    normal, t, b, inside = sphere_frame(size)
    z = normal[..., 2]
    a = math.radians(light_angle_deg)
    light = np.array([math.sin(a), 0.0, math.cos(a)])

    def local(v):
        return np.stack([t @ v, b @ v, normal @ v], axis=-1)

    lit = inside & (normal @ light > 0) & (z > 0)
    geom = Geometry.from_vectors(np.where(lit[..., None], local(light), [0.0, 0.0, 1.0]),
                                 np.where(lit[..., None], local(np.array([0.0, 0.0, 1.0])), [0.0, 0.0, 1.0]))
    return np.where(lit, np.asarray(mod.intensity(params, geom)), 0.0)


def sphere_rgb(r, light_angle_deg: float, size: int = 160) -> np.ndarray:
    """A sphere of a fit with R, G, B or spectral channels in display sRGB (H, W, 3): one image per channel,
    converted with colour-science (brdffit._colour), exposed so the brightest 0.5 % of the lit sphere clips."""
    from .._data._colour import encode_srgb, to_linear_srgb, to_xyz

    mod = model(r.components or r.model)
    stack = np.stack([sphere_image(mod, r.channel_params(c), light_angle_deg, size) for c in r.channels], axis=-1)
    y = to_xyz(stack, r.channels)[..., 1]
    scale = np.percentile(y[y > 0], 99.5) if np.any(y > 0) else 1.0
    return encode_srgb(to_linear_srgb(stack, r.channels) / scale)
