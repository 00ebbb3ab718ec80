"""The rendered verdict (docs/conventions.md §5c.5): a sphere of the measured material beside a sphere of the fit,
under a distant point light and under an environment, and the ΔE_ITP between them per pixel - the protocol of the
perceptual studies of BRDF models (Kavoosighafi et al. 2025), which judge renders, not samples.

The measured sphere needs the material evaluated at every pixel's pair of directions. An RGL material-database
tensor file is evaluated by Mitsuba 3's own ``measured`` plugin (the renderer that file is made for) when Mitsuba
is installed; other files are not rendered, and the verdict says why (a file of scattered samples would need an
interpolant, whose own error would be judged with the fit's).

Both spheres: orthographic view along -z, the material's tangent horizontal (brdffit._report._spheres' frame).
- point light: a distant light 45 degrees from the view, in the x-z plane, unit irradiance at normal incidence;
- environment: a sky whose radiance rises from the horizon (1/2) to the zenith (1), over a ground of 1/4, lit from
  the 256 directions of a Fibonacci sphere (each of solid angle 4 pi / 256); a white Lambertian facing the zenith
  receives about what the point light gives it.
Radiance, colour and ΔE_ITP as the visual verdict's (§5c: 203 cd/m² for a white Lambertian at normal incidence,
the file's scale when uncalibrated); the p95 and mean are over the sphere's lit pixels.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._data._measurements import Measurements
from .._fit._results import FitResult, evaluate_brdf
from .._models._names import model as make_model
from .._terms._geometry import Geometry
from ._visual import delta_e_itp, radiance_ictcp, scale_of

SIZE = 64  # pixels across a sphere
POINT_LIGHT_DEG = 45.0
ENVIRONMENT_DIRECTIONS = 256
RGL_MAGIC = b"tensor_file\x00"


@dataclasses.dataclass(frozen=True)
class Render:
    """One scene: the measured and fitted spheres as BRDF-weighted irradiance per channel (H, W, C; a white
    Lambertian gives 1/pi facing the light), the ΔE_ITP image (H, W; NaN off the sphere) and its statistics."""

    scene: str
    measured: np.ndarray
    fitted: np.ndarray
    delta_e: np.ndarray
    p95: float
    mean: float
    max: float


@dataclasses.dataclass(frozen=True)
class Rendered:
    """The rendered verdict, or why there is none (``renders`` empty, ``reason`` saying why)."""

    renders: tuple[Render, ...]
    channels: tuple[str, ...]
    method: str
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        if not self.renders:
            return {"rendered": False, "reason": self.reason}
        return {"rendered": True, "method": self.method, "size": SIZE, "jnd": 1.0,
                **{r.scene: {"p95": r.p95, "mean": r.mean, "max": r.max} for r in self.renders}}

    def describe(self) -> str:
        if not self.renders:
            return f"not rendered: {self.reason}"
        return "; ".join(f"{r.scene}: p95 ΔE_ITP {r.p95:.3g}, mean {r.mean:.3g} over the sphere"
                         for r in self.renders) + f" ({self.method})"


def sphere_frame(size: int = SIZE) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A unit sphere seen orthographically along -z: each pixel's normal, tangent (horizontal: an anisotropic lobe's
    x axis, brushed left to right) and bitangent n x t (H, W, 3), and the sphere's mask."""
    u = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(u, -u)
    inside = x * x + y * y < 1
    z = np.sqrt(np.clip(1 - x * x - y * y, 0, 1))
    normal = np.stack([x, y, z], axis=-1)
    t = np.stack([z, np.zeros_like(z), -x], axis=-1)
    t /= np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12)
    return normal, t, np.cross(normal, t), inside


def _environment() -> tuple[np.ndarray, np.ndarray]:
    """The environment's directions (K, 3) in the camera's frame (y up) and their radiance x solid angle."""
    k = np.arange(ENVIRONMENT_DIRECTIONS) + 0.5
    up = 1 - 2 * k / ENVIRONMENT_DIRECTIONS
    ring = np.sqrt(1 - up * up)
    azimuth = math.pi * (1 + 5 ** 0.5) * k
    directions = np.stack([ring * np.cos(azimuth), up, ring * np.sin(azimuth)], axis=-1)
    radiance = np.where(up > 0, 0.5 + 0.5 * up, 0.25)
    return directions, radiance * 4 * math.pi / ENVIRONMENT_DIRECTIONS


def _pairs(lights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local (light, view) directions (P, 3) of every lit pixel and light, and each pair's pixel and light."""
    normal, t, b, inside = sphere_frame()
    frame = np.stack([t, b, normal], axis=-2)[inside]  # (N, 3, 3): rows t, b, n
    view = frame @ np.array([0.0, 0.0, 1.0])
    local = np.einsum("nij,kj->nki", frame, lights)  # (N, K, 3)
    lit = (local[..., 2] > 1e-6) & (view[:, None, 2] > 1e-6)
    pixel, light = np.nonzero(lit)
    return local[pixel, light], view[pixel], pixel, light


def _mitsuba_bsdf(path: str):
    """Mitsuba 3's ``measured`` BSDF of the file (scalar_rgb), or None without Mitsuba."""
    try:
        import mitsuba as mi
    except ImportError:
        return None
    mi.set_variant("scalar_rgb")
    return mi.load_dict({"type": "measured", "filename": path})


def _mitsuba_measured(bsdf, light: np.ndarray, view: np.ndarray, n_channels: int) -> np.ndarray:
    import mitsuba as mi

    ctx, si = mi.BSDFContext(), mi.SurfaceInteraction3f()
    out = np.empty((len(light), n_channels))
    for j, (wi, wo) in enumerate(zip(light.tolist(), view.tolist())):
        si.wi = mi.Vector3f(*wi)
        value = bsdf.eval(ctx, si, mi.Vector3f(*wo))
        out[j] = [value[c] / wo[2] for c in range(n_channels)]
    return out


def _fitted(r: FitResult, light: np.ndarray, view: np.ndarray) -> np.ndarray:
    mod = make_model(r.components or r.model)
    geom = Geometry.from_vectors(light, view)
    labels = r.channels or (None,)
    columns = [np.asarray(evaluate_brdf(mod, {k: np.asarray(v, dtype=float) for k, v in (
        r.channel_params(c) if c is not None else r.params).items()}, geom)) for c in labels]
    return np.stack(columns, axis=-1)


def _render(scene: str, lights: np.ndarray, power: np.ndarray, evaluate_measured, r: FitResult, factor: float,
            labels: tuple[str, ...]) -> Render:
    inside = sphere_frame()[3]
    light, view, pixel, k_of_pair = _pairs(lights)
    measured = evaluate_measured(light, view)
    fitted = _fitted(r, light, view)
    weight = (light[:, 2] * power[k_of_pair])[:, None]
    n_pixels = int(inside.sum())
    images = []
    for values in (measured, fitted):
        acc = np.zeros((n_pixels, values.shape[1]))
        np.add.at(acc, pixel, values * weight)
        images.append(acc)
    ones = np.ones(n_pixels)
    de = delta_e_itp(radiance_ictcp(factor * images[0], labels, ones), radiance_ictcp(factor * images[1], labels, ones))
    full = [np.zeros(inside.shape + (len(labels),)) for _ in images]
    for img, acc in zip(full, images):
        img[inside] = acc
    de_image = np.full(inside.shape, np.nan)
    de_image[inside] = de
    shown = (images[0].max(axis=1) > 0) | (images[1].max(axis=1) > 0)
    d = de[shown] if shown.any() else de
    return Render(scene, full[0], full[1], de_image, float(np.percentile(d, 95)), float(np.mean(d)), float(np.max(d)))


def is_rgl_tensor(path: str | Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(RGL_MAGIC)) == RGL_MAGIC
    except OSError:
        return False


def rendered_verdict(m: Measurements, r: FitResult) -> Rendered:
    """The rendered verdict of ``r`` against the material of ``m``'s file (see the module's docstring)."""
    labels = tuple(m.channels) if m.channels else ("",)
    if not (m.source and is_rgl_tensor(m.source)):
        return Rendered((), labels, "", "the measured sphere needs the material at every pixel, which only an RGL "
                        "tensor file (through Mitsuba 3's measured plugin) gives today; this file is not one")
    if tuple(m.channels) not in (("R", "G", "B"),):
        return Rendered((), labels, "", "Mitsuba's measured plugin is evaluated in RGB here, and this file's "
                        f"channels are {', '.join(m.channels) or 'one grey'}")

    bsdf = _mitsuba_bsdf(str(m.source))
    if bsdf is None:
        return Rendered((), labels, "", "Mitsuba 3 is not installed (pip install 'brdffit[render]')")

    def measured(light, view):
        return _mitsuba_measured(bsdf, light, view, 3)

    factor = scale_of(m, r)["factor"]
    a = math.radians(POINT_LIGHT_DEG)
    scenes = (("point light", np.array([[math.sin(a), 0.0, math.cos(a)]]), np.array([1.0])),
              ("environment", *_environment()))
    renders = tuple(_render(scene, lights, power, measured, r, factor, labels) for scene, lights, power in scenes)
    return Rendered(renders, labels, "measured: Mitsuba 3's measured plugin on the file itself (scalar_rgb)")
