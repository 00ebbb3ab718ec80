"""Colour of per-channel reflectance with colour-science: CIE XYZ and sRGB for swatches and renders.

Spectral channels (labels that are wavelengths in nm) are integrated with the
CIE 1931 2-degree standard observer under CIE illuminant D65 (ASTM E308-style
integration at 1 nm after linear interpolation between the measured
wavelengths, held constant beyond the first and last), normalised so that a
perfect reflector has Y = 1. The result is converted to sRGB (IEC 61966-2-1,
D65 white, so no chromatic adaptation is needed). Channels labelled R, G, B
are taken as linear sRGB values directly. Any other labels have no colour.

References:
    CIE 015:2018 Colorimetry, 4th ed. (the observer, D65, the XYZ integrals).
    IEC 61966-2-1:1999 (sRGB).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

OBSERVER = "CIE 1931 2 Degree Standard Observer"
ILLUMINANT = "D65"
RGB_LABELS = ("R", "G", "B")


def colour_kind(labels: Sequence[str]) -> str | None:
    """'rgb' for channels R, G, B (any order), 'spectral' for wavelengths in nm, else None."""
    if len(labels) == 3 and {str(c).upper() for c in labels} == set(RGB_LABELS):
        return "rgb"
    try:
        wl = [float(c) for c in labels]
    except ValueError:
        return None
    return "spectral" if len(wl) >= 2 and all(300 <= w <= 900 for w in wl) else None


@functools.lru_cache(maxsize=32)
def _xyz_weights(wavelengths: tuple[float, ...]) -> np.ndarray:
    """(C, 3): XYZ = reflectance_per_channel @ W. XYZ is linear in the reflectance, so the weights are the
    XYZ of each channel's interpolation basis function (1 at its wavelength, 0 at the others)."""
    import colour

    cmfs = colour.MSDS_CMFS[OBSERVER]
    illuminant = colour.SDS_ILLUMINANTS[ILLUMINANT]
    grid = np.arange(360.0, 781.0)
    wl = np.asarray(wavelengths)
    order = np.argsort(wl)
    weights = np.zeros((len(wl), 3))
    for c in range(len(wl)):
        basis = np.interp(grid, wl[order], (np.arange(len(wl)) == c)[order].astype(float))
        sd = colour.SpectralDistribution(dict(zip(grid, basis)))
        weights[c] = colour.sd_to_XYZ(sd, cmfs, illuminant, method="Integration") / 100.0
    return weights


def _rgb_order(labels: Sequence[str]) -> list[int]:
    upper = [str(c).upper() for c in labels]
    return [upper.index(c) for c in RGB_LABELS]


def to_xyz(values: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    """CIE XYZ (Y = 1 for a perfect white) of reflectance values (..., C) in the channels ``labels``."""
    import colour

    values = np.asarray(values, dtype=float)
    kind = colour_kind(labels)
    if kind == "spectral":
        return values @ _xyz_weights(tuple(float(c) for c in labels))
    if kind == "rgb":
        return colour.RGB_to_XYZ(values[..., _rgb_order(labels)], colour.RGB_COLOURSPACES["sRGB"])
    raise ValueError(f"channels {', '.join(labels)} have no colour: label them R, G, B or by wavelength in nm")


def to_linear_srgb(values: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    """Linear sRGB (..., 3); may fall outside [0, 1] for out-of-gamut or over-bright colours."""
    import colour

    values = np.asarray(values, dtype=float)
    if colour_kind(labels) == "rgb":
        return values[..., _rgb_order(labels)]
    return colour.XYZ_to_RGB(to_xyz(values, labels), colour.RGB_COLOURSPACES["sRGB"])


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Display sRGB in [0, 1]: clipped to the gamut, then the sRGB transfer function."""
    import colour

    return np.asarray(colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB"))


def hex_colour(linear: np.ndarray) -> str:
    return "#" + "".join(f"{round(float(v) * 255):02x}" for v in encode_srgb(linear))
