"""The colours of a fit: its diffuse albedo and its albedo at normal incidence as CIE XYZ and sRGB
(the conversions: brdffit._data._colour)."""

from __future__ import annotations

import numpy as np

from .._data._colour import ILLUMINANT, OBSERVER, colour_kind, hex_colour, to_linear_srgb, to_xyz


def fit_colours(r) -> dict | None:
    """The colours of a fit with R, G, B or spectral channels (None otherwise): its diffuse albedo kd and its
    directional-hemispherical albedo at normal incidence (diffuse plus specular, brdffit._albedo), each as
    CIE XYZ, linear sRGB and a display hex code, with whether it lies inside the sRGB gamut."""
    from .._models._energy import directional_albedo
    from .._models._names import model

    if not r.channels or colour_kind(r.channels) is None:
        return None
    mod = model(r.components or r.model)
    per_channel = [r.channel_params(c) for c in r.channels]
    out = {"channels": list(r.channels), "observer": OBSERVER, "illuminant": ILLUMINANT, "space": "sRGB"}
    for name, values in (("diffuse albedo kd", [p.get("kd", 0.0) for p in per_channel]),
                         ("albedo at normal incidence", [directional_albedo(mod, p, 0.0) for p in per_channel])):
        values = np.asarray(values, dtype=float)
        linear = to_linear_srgb(values, r.channels)
        out[name] = {"values": values.tolist(), "xyz": to_xyz(values, r.channels).tolist(),
                     "srgb_linear": linear.tolist(), "hex": hex_colour(linear),
                     "in_gamut": bool(np.all((linear >= -1e-9) & (linear <= 1 + 1e-9)))}
    return out
