"""Synthetic measurements from the material cards (docs/conventions.md section 6).

Noise model: each value f gets Gaussian noise of standard deviation
sigma = sqrt((noise f)^2 + floor^2) (a relative part plus an absolute floor,
in the units of the quantity written), and sigma is written alongside. The
rare draw below zero is redrawn (a Gaussian truncated at 0). Values are
rounded to 10 significant digits so the files are reproducible bit for bit
from the seed on any machine.
"""

from __future__ import annotations

import numpy as np

from .._models._names import model as make_model
from .._terms._geometry import Geometry
from .._version import __version__
from ._materials import material as material_card
from ._measurements import Measurements

PATTERNS = ("in-plane", "hemisphere")
IN_PLANE_INCIDENCE = (10.0, 30.0, 50.0, 70.0)
IN_PLANE_VIEWING = np.arange(-85.0, 86.0, 1.0)
MAX_THETA = 85.0
# Per-channel variants: kd and ks scaled per channel (a neutral-to-warm tint).
CHANNEL_TINTS = {"R": 1.0, "G": 0.9, "B": 0.8}
# Spectral variant: 400-700 nm in 50 nm steps; kd scaled by a smooth yellow tint, ks (a white, dielectric
# highlight) unscaled, and n with Cauchy dispersion n(l) = n + B (1/l^2 - 1/l0^2) about l0 = 550 nm.
WAVELENGTHS_NM = tuple(range(400, 701, 50))
CAUCHY_B_UM2 = 0.01  # um^2: a typical glass or ceramic dispersion (BK7 has 0.0042)


def spectral_tint(wavelength_nm: float) -> float:
    return 0.55 + 0.45 / (1.0 + np.exp(-(wavelength_nm - 520.0) / 30.0))


def _channel_params(truth: dict[str, float], kind: str | None, label: str | None) -> dict[str, float]:
    if kind == "rgb":
        return {k: v * CHANNEL_TINTS[label] if k in ("kd", "ks") else v for k, v in truth.items()}
    if kind == "spectral":
        wl = float(label)
        p = dict(truth)
        if "kd" in p:
            p["kd"] *= spectral_tint(wl)
        if "n" in p:
            p["n"] += CAUCHY_B_UM2 * ((1e3 / wl) ** 2 - (1e3 / 550.0) ** 2)
        return p
    return dict(truth)


def _round_sig(x: np.ndarray, digits: int = 10) -> np.ndarray:
    return np.array([float(f"{v:.{digits}g}") for v in np.asarray(x, dtype=float)])


def in_plane_angles():
    ti = np.repeat(IN_PLANE_INCIDENCE, IN_PLANE_VIEWING.size)
    v = np.tile(IN_PLANE_VIEWING, len(IN_PLANE_INCIDENCE))
    return ti, np.zeros_like(ti), np.abs(v), np.where(v >= 0, 180.0, 0.0)


def hemisphere_angles(samples: int, rng: np.random.Generator):
    """Latin-hypercube stratified (L, E), each uniform in solid angle over theta <= 85 degrees."""
    strata = (np.stack([rng.permutation(samples) for _ in range(4)], axis=1) + rng.random((samples, 4))) / samples
    cos_max = np.cos(np.radians(MAX_THETA))
    theta = lambda u: np.degrees(np.arccos(1.0 - u * (1.0 - cos_max)))  # noqa: E731
    return (np.round(theta(strata[:, 0]), 6), np.round(360.0 * strata[:, 1] - 180.0, 6),
            np.round(theta(strata[:, 2]), 6), np.round(360.0 * strata[:, 3] - 180.0, 6))


def synthesize(
    material: str,
    *,
    model: str = "blinn",
    pattern: str = "in-plane",
    samples: int = 2000,
    noise: float = 0.02,
    floor: float = 1e-4,
    seed: int = 0,
    quantity: str = "brdf",
    channels: bool | str | None = None,
    params: dict[str, float] | None = None,
) -> Measurements:
    """Measurements of a material card under ``model`` with the documented noise model.

    ``pattern``: 'in-plane' (incidence 10, 30, 50, 70 degrees; viewing -85..85 in
    1-degree steps on both sides of the normal) or 'hemisphere' (``samples``
    stratified pairs). ``channels='rgb'`` (or True) makes R, G, B variants (kd, ks
    scaled by CHANNEL_TINTS); ``'spectral'`` one channel per wavelength in
    WAVELENGTHS_NM (kd tinted, n dispersed; the true values per channel go into
    the metadata). ``params`` overrides some of the card's true parameters
    (e.g. ``{"c3": 0.05}``). The true parameters go into the metadata.
    """
    if pattern not in PATTERNS:
        raise ValueError(f"unknown pattern {pattern!r}; choose one of: {', '.join(PATTERNS)}")
    if not (noise >= 0 and floor >= 0):
        raise ValueError(f"noise ({noise}) and floor ({floor}) must be >= 0")
    if pattern == "hemisphere" and samples < 1:
        raise ValueError(f"samples must be >= 1, not {samples}")
    card = material_card(material)
    m = make_model(model)
    rng = np.random.default_rng(seed)
    angles = in_plane_angles() if pattern == "in-plane" else hemisphere_angles(samples, rng)
    geom = Geometry.from_degrees(*angles)
    truth = card.params(m.components_form)
    unknown = set(params or {}) - set(truth)
    if unknown:
        raise ValueError(f"model {m.name} has no parameter(s) {', '.join(sorted(unknown))}; it has {', '.join(truth)}")
    truth.update({k: float(v) for k, v in (params or {}).items()})
    kind = "rgb" if channels is True else (channels or None)
    if kind not in (None, "rgb", "spectral"):
        raise ValueError(f"channels must be 'rgb' or 'spectral', not {channels!r}")
    labels = {None: (None,), "rgb": tuple(CHANNEL_TINTS), "spectral": tuple(str(w) for w in WAVELENGTHS_NM)}[kind]
    values, sigmas, per_channel_truth = [], [], {}
    for label in labels:
        p = _channel_params(truth, kind, label)
        if kind == "spectral":
            per_channel_truth.update({f"true_{k}[{label}]": f"{v:.10g}" for k, v in p.items() if k in ("kd", "n")})
        f = _round_sig(np.asarray(m.brdf(p, geom) if quantity == "brdf" else m.intensity(p, geom)))
        sigma = np.sqrt((noise * f) ** 2 + floor**2)
        y = f + sigma * rng.standard_normal(f.shape)
        while np.any(y < 0):
            bad = y < 0
            y[bad] = f[bad] + sigma[bad] * rng.standard_normal(int(bad.sum()))
        values.append(_round_sig(y))
        sigmas.append(_round_sig(sigma))
    k = len(labels)
    metadata = {
        "material": card.name, "description": card.description, "model": m.components_form,
        "pattern": pattern, "noise": f"{noise:g}", "floor": f"{floor:g}", "seed": str(seed),
        "units": "1/sr" if quantity == "brdf" else "intensity per unit irradiance",
        "source": f"synthesized by brdffit {__version__}",
        **{f"true_{k_}": f"{v:.10g}" for k_, v in truth.items()},
    }
    if kind == "rgb":
        metadata["channel_tints"] = ", ".join(f"{c}={t:g}" for c, t in CHANNEL_TINTS.items())
    metadata.update(per_channel_truth)
    return Measurements(
        *(np.tile(a, k) for a in angles), value=np.concatenate(values), quantity=quantity,
        sigma=np.concatenate(sigmas) if (noise > 0 or floor > 0) else None,
        channel=np.repeat(labels, len(angles[0])) if kind else None,
        metadata=metadata, source=f"synthetic:{card.name}",
    )
