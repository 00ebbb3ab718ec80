"""Fitted parameters for renderers: plain JSON and a Mitsuba 3 BSDF (dictionary and XML).

Mapping (blinn and its component forms; Walter et al. 2007 for GGX):
    brdffit:  f = kd/pi + ks D3 G_vgroove F / (N.E N.L),   D3 = pi c3^2 D_GGX(alpha = c3)
    Mitsuba:  f = R_d/pi + s D_GGX G_smith F / (4 N.E N.L) (roughconductor, distribution 'ggx')
so alpha = c3 and the specular scale s = 4 pi c3^2 ks; with a real eta = n and k = 0 the
conductor's Fresnel is the dielectric one brdffit fits. The sum of the two lobes is a
``blendbsdf`` with weight 1/2 and both parts doubled. Expected difference: Mitsuba uses Smith
shadowing, not the V-groove G. Measured (Mitsuba 3.9, scalar_rgb, the MgO fit, at the mirror
direction): -0.06 % at 10 degrees, -0.7 % at 30, -11 % at 60, and at grazing -46 % for
(70, 80) and -75 % for (80, 85) degrees: Smith's G falls faster towards grazing.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from .._analysis._colour import colour_kind
from .._fit._results import FitResult
from .._models._model import model as make_model


def _texture(result: FitResult, value_of) -> dict:
    """A Mitsuba spectrum-valued parameter: one number for a plain fit, an unbounded 'srgb' texture for R, G, B
    channels (Mitsuba's plain 'rgb' refuses reflectances above 1, and 2 kd or the GGX scale can be above 1),
    a tabulated 'spectrum' [(wavelength, value), ...] for spectral channels. ``value_of(params) -> float``."""
    if not result.channels:
        return {"type": "spectrum", "value": float(value_of(result.params))}
    kind = colour_kind(result.channels)
    per = {c: float(value_of(result.channel_params(c))) for c in result.channels}
    if kind == "rgb":
        return {"type": "srgb", "color": [per[c] for c in sorted(per, key=lambda c: "RGB".index(c.upper()))],
                "unbounded": True}
    if kind == "spectral":
        return {"type": "spectrum", "value": sorted((float(c), v) for c, v in per.items())}
    raise ValueError(f"Mitsuba export of channels {', '.join(result.channels)}: label them R, G, B or by wavelength "
                     "in nm, or fit one channel (--channel)")


def to_mitsuba_dict(result: FitResult) -> dict:
    """A Mitsuba 3 BSDF dictionary (``mi.load_dict``) for a fit of blinn or a trowbridge-reitz form.

    Per-channel fits export 'rgb' (R, G, B channels) or tabulated 'spectrum' values (wavelengths)."""
    m = make_model(result.components or result.model)
    if m.lobe is None or m.lobe.name != "trowbridge-reitz":
        raise ValueError(f"Mitsuba export needs a trowbridge-reitz (GGX) lobe; {m.components_form} has "
                         f"{m.lobe.name if m.lobe else 'none'}")
    c3 = result.params["c3"]
    blend = 2.0 if m.diffuse is not None else 1.0  # a blendbsdf of weight 1/2 halves each part
    spec = {"type": "roughconductor", "distribution": "ggx", "alpha": c3,
            "eta": _texture(result, lambda p: p.get("n", 1e4) if m.fresnel else 1e4),
            "k": {"type": "spectrum", "value": 0.0},
            "specular_reflectance": _texture(result, lambda p: blend * 4 * math.pi * c3 * c3 * p["ks"])}
    if m.diffuse is None:
        return spec
    return {"type": "blendbsdf", "weight": 0.5,
            "bsdf_0": {"type": "diffuse", "reflectance": _texture(result, lambda p: 2 * p["kd"])},
            "bsdf_1": spec}


def _xml_value(parent, name: str, v: dict) -> None:
    if v["type"] == "srgb":
        tex = ET.SubElement(parent, "texture", {"type": "srgb", "name": name})
        ET.SubElement(tex, "rgb", {"name": "color", "value": ", ".join(repr(float(x)) for x in v["color"])})
        ET.SubElement(tex, "boolean", {"name": "unbounded", "value": "true"})
    elif isinstance(v["value"], list):
        ET.SubElement(parent, "spectrum", {"name": name, "value": ", ".join(f"{w:g}:{x!r}" for w, x in v["value"])})
    else:
        ET.SubElement(parent, "spectrum", {"name": name, "value": repr(float(v["value"]))})


def to_mitsuba_xml(result: FitResult) -> str:
    """The same BSDF as Mitsuba 3 scene XML (a <bsdf> element)."""
    def element(tag_id, d):
        el = ET.Element("bsdf", {"type": d["type"]})
        if tag_id:
            el.set("id", tag_id)
        for k, v in d.items():
            if k == "type":
                continue
            if isinstance(v, dict) and v.get("type") in ("spectrum", "srgb"):
                _xml_value(el, k, v)
            elif isinstance(v, dict):
                el.append(element(None, v))
            elif isinstance(v, str):
                ET.SubElement(el, "string", {"name": k, "value": v})
            else:
                ET.SubElement(el, "float", {"name": k, "value": repr(float(v))})
        return el

    root = element("fitted", to_mitsuba_dict(result))
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def to_plain_json(result: FitResult) -> dict:
    """Renderer-neutral: the parameters, the model's component form, and the GGX mapping when there is one."""
    out = {"model": (result.components or result.model), "params": result.params,
           "convention": "brdf = kd/pi + ks D G F / (N.E N.L), D peak-normalized (docs/conventions.md)"}
    if result.channels:
        out["channels"] = {c: result.channel_params(c) for c in result.channels}
    if "c3" in result.params:
        scale = lambda p: 4 * math.pi * p["c3"] ** 2 * p["ks"]  # noqa: E731
        out["ggx"] = {"alpha": result.params["c3"]}
        if result.channels:
            out["ggx"]["specular_scale"] = {c: scale(result.channel_params(c)) for c in result.channels}
        else:
            out["ggx"]["specular_scale"] = scale(result.params)
    return out
