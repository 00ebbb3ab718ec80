"""Colour of per-channel reflectance: CIE XYZ and sRGB for swatches and renders, with colour-science's tables
(kept between processes: brdffit._data._colour_tables).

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

from collections.abc import Sequence

import numpy as np

from ._colour_tables import ILLUMINANT as ILLUMINANT
from ._colour_tables import OBSERVER as OBSERVER
from ._colour_tables import constants, srgb_encode, xyz_weights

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


def _rgb_order(labels: Sequence[str]) -> list[int]:
    upper = [str(c).upper() for c in labels]
    return [upper.index(c) for c in RGB_LABELS]


def to_xyz(values: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    """CIE XYZ (Y = 1 for a perfect white) of reflectance values (..., C) in the channels ``labels``."""
    values = np.asarray(values, dtype=float)
    kind = colour_kind(labels)
    if kind == "spectral":
        return values @ xyz_weights(tuple(float(c) for c in labels))
    if kind == "rgb":
        return values[..., _rgb_order(labels)] @ constants()["srgb_rgb_to_xyz"].T
    raise ValueError(f"channels {', '.join(labels)} have no colour: label them R, G, B or by wavelength in nm")


def to_linear_srgb(values: np.ndarray, labels: Sequence[str]) -> np.ndarray:
    """Linear sRGB (..., 3); may fall outside [0, 1] for out-of-gamut or over-bright colours."""
    values = np.asarray(values, dtype=float)
    if colour_kind(labels) == "rgb":
        return values[..., _rgb_order(labels)]
    return to_xyz(values, labels) @ constants()["srgb_xyz_to_rgb"].T


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Display sRGB in [0, 1]: clipped to the gamut, then the sRGB transfer function."""
    return np.asarray(srgb_encode(np.asarray(linear, dtype=float)))


def hex_colour(linear: np.ndarray) -> str:
    return "#" + "".join(f"{round(float(v) * 255):02x}" for v in encode_srgb(linear))
