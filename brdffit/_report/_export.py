"""Fitted parameters for renderers: plain JSON and a Mitsuba 3 BSDF (dictionary and XML).

Mapping, per lobe (Walter et al. 2007 for GGX; Mitsuba 3's ``roughconductor``):
    brdffit:  ks D G F / (N.E N.L),  D peak-normalized: D3 = pi c3^2 D_GGX(alpha = c3),
              anisotropic pi c3_u c3_v D_GGX(alpha_u, alpha_v), Beckmann pi m^2 D_Beckmann(alpha = m)
    Mitsuba:  s D_norm G_smith F / (4 N.E N.L)
so alpha = c3 (or m; alpha_u, alpha_v = c3_u, c3_v) and s = 4 pi alpha_u alpha_v ks. Fresnel: eta = n and
k (k = 0 for the dielectric ``fresnel``; eta = 0, k = 1, Mitsuba's F = 1 mirror, for a lobe without
one). The diffuse part is a ``diffuse`` BSDF; the parts are combined by nested ``blendbsdf``s that
weigh each of the N parts 1/N, so each part's reflectance is multiplied by N.

Exact (the same values at every angle, grazing included; Mitsuba computes in float32): a lobe of
trowbridge-reitz, trowbridge-reitz-aniso or beckmann with ``smith`` shadowing and ``fresnel``,
``fresnel-conductor`` or no Fresnel (Beckmann's G1 within 0.35 %: Mitsuba evaluates Walter et al.'s
rational approximation). Otherwise Mitsuba evaluates Smith shadowing and the exact Fresnel in place of
the fitted V-groove, correlated Smith, no shadowing or Schlick: :func:`mitsuba_departure` says by how
much, for the fit's own parameters.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np

from .._data._colour import colour_kind
from .._fit._results import FitResult
from .._models._model import (
    Beckmann,
    CoatedDiffuse,
    Distribution,
    FresnelConductor,
    Lobe,
    Model,
    Smith,
    TrowbridgeReitzAniso,
)
from .._models._names import model as make_model
from .._terms._geometry import Geometry

_MITSUBA_DISTRIBUTIONS = {"trowbridge-reitz": "ggx", "trowbridge-reitz-aniso": "ggx", "beckmann": "beckmann"}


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


def _shared(result: FitResult, name: str) -> float:
    if name in result.params:
        return float(result.params[name])
    raise ValueError(f"{name} varies per channel in this fit; Mitsuba's roughness is one number: fit it shared")


def _roughness_names(lobe: Lobe) -> dict[str, str]:
    """Mitsuba's roughness names of a lobe -> brdffit's parameters: alpha (or alpha_u, alpha_v)."""
    s = lobe.suffix
    if isinstance(lobe.distribution, TrowbridgeReitzAniso):
        return {"alpha_u": "c3_u" + s, "alpha_v": "c3_v" + s}
    return {"alpha": ("m" if isinstance(lobe.distribution, Beckmann) else "c3") + s}


def _roughness(result: FitResult, lobe: Lobe) -> dict[str, float]:
    """Mitsuba's alpha (or alpha_u, alpha_v) of a lobe: one number, shared by every channel."""
    return {k: _shared(result, name) for k, name in _roughness_names(lobe).items()}


def _area(rough: dict[str, float]) -> float:
    """pi alpha_u alpha_v: the peak-normalized D over Mitsuba's area-normalized one."""
    return math.pi * (rough["alpha"] ** 2 if "alpha" in rough else rough["alpha_u"] * rough["alpha_v"])


def _index(lobe: Lobe, p: dict[str, float]) -> tuple[float, float]:
    """(eta, k) Mitsuba's conductor Fresnel takes for this lobe; (0, 1) is its F = 1 mirror."""
    s = lobe.suffix
    if lobe.fresnel is None:
        return 0.0, 1.0
    return p["n" + s], (p["k" + s] if isinstance(lobe.fresnel, FresnelConductor) else 0.0)


_MITSUBA_OWN = ("principled", "roughplastic", "plastic")  # fits of a Mitsuba plugin itself: exported exactly


def _own_plugin(m: Model) -> str | None:
    """The Mitsuba plugin ``m`` is, if it is one: a preset of its own, or the smooth coat alone (``plastic``)."""
    if getattr(m, "preset", None) in _MITSUBA_OWN:
        return m.preset
    return "plastic" if isinstance(m.diffuse, CoatedDiffuse) and not m.lobes else None


def _coat_index(result: FitResult) -> float:
    n = _shared(result, "n")
    if n <= 1.0:
        raise ValueError("Mitsuba export of a coat of index 1: Mitsuba's plastics need int_ior != ext_ior, and such "
                         "a coat is no coat; fit lambert")
    return n


def _own_plugin_dict(result: FitResult, plugin: str) -> dict:
    if plugin == "principled":
        return {"type": "principled", "base_color": _texture(result, lambda p: p["base_color"]),
                "roughness": _shared(result, "roughness"), "eta": _shared(result, "eta"), "metallic": 0.0}
    out = {"type": plugin, "int_ior": _coat_index(result), "ext_ior": 1.0,
           "diffuse_reflectance": _texture(result, lambda p: p["kd"]), "nonlinear": False}
    if plugin == "roughplastic":
        out.update(distribution="ggx", alpha=_shared(result, "c3"),
                   specular_reflectance=_texture(result, lambda p: p["ks"]))
    return out


def _check_exportable(m: Model) -> None:
    if m.sheen is not None:
        raise ValueError("Mitsuba export of a sheen: Mitsuba 3's sheen exists only inside principled; fit the model "
                         "without it, or export to MaterialX (.mtlx) or glTF (.gltf), which state what they lose")
    if isinstance(m.diffuse, CoatedDiffuse):
        raise ValueError("Mitsuba export of coated-diffuse under a lobe: Mitsuba's coated diffuse is plastic (no "
                         "lobe: its coat is smooth) or roughplastic (the coat is the lobe); fit plastic or roughplastic")
    if getattr(m, "preset", None) is not None:
        raise ValueError(f"Mitsuba export of the {m.preset} preset: Mitsuba 3 has none; export it with its own "
                         "renderer's extension (.gltf for gltf, .mtlx with --as openpbr for openpbr), or fit principled")
    if m.diffuse is not None and m.diffuse.name != "lambert":
        raise ValueError(f"Mitsuba export of a {m.diffuse.name} diffuse term: Mitsuba 3's diffuse is Lambert; fit "
                         "lambert, or principled (Burley's diffuse) for a renderer")
    for lobe in m.lobes:
        if lobe.distribution.name not in _MITSUBA_DISTRIBUTIONS:
            raise ValueError(f"Mitsuba export needs microfacet lobes ({', '.join(_MITSUBA_DISTRIBUTIONS)}); "
                             f"{m.components_form} has {lobe.distribution.name}: fit ggx or cook-torrance for a renderer")


def to_mitsuba_dict(result: FitResult) -> dict:
    """A Mitsuba 3 BSDF dictionary (``mi.load_dict``) for a fit whose lobes are microfacet distributions.

    Per-channel fits export 'srgb' (R, G, B channels) or tabulated 'spectrum' values (wavelengths)."""
    m = make_model(result.components or result.model)
    plugin = _own_plugin(m)
    if plugin is not None:  # Mitsuba's own BSDF: exact by construction
        return _own_plugin_dict(result, plugin)
    _check_exportable(m)
    parts_count = (m.diffuse is not None) + len(m.lobes)
    parts = []
    if m.diffuse is not None:
        parts.append({"type": "diffuse", "reflectance": _texture(result, lambda p: parts_count * p["kd"])})
    for lobe in m.lobes:
        rough = _roughness(result, lobe)
        area = _area(rough)
        parts.append({"type": "roughconductor", "distribution": _MITSUBA_DISTRIBUTIONS[lobe.distribution.name], **rough,
                      "eta": _texture(result, lambda p, lobe=lobe: _index(lobe, p)[0]),
                      "k": _texture(result, lambda p, lobe=lobe: _index(lobe, p)[1]),
                      "specular_reflectance": _texture(
                          result, lambda p, lobe=lobe, area=area: parts_count * 4 * area * p["ks" + lobe.suffix])})
    return _blend(parts)


def _blend(parts: list[dict]) -> dict:
    """Nested blendbsdfs weighing each part 1/len(parts): (1 - w) first + w (the rest, each 1/(N - 1))."""
    if len(parts) == 1:
        return parts[0]
    return {"type": "blendbsdf", "weight": (len(parts) - 1) / len(parts), "bsdf_0": parts[0], "bsdf_1": _blend(parts[1:])}


def mitsuba_equivalent(m: Model) -> Model:
    """The brdffit model Mitsuba evaluates for an export of ``m``: Smith shadowing (separable) and the exact
    Fresnel in every lobe. Equal to ``m`` when the export is exact."""
    lobes = []
    for lobe in m.lobes:
        fresnel = lobe.fresnel
        if fresnel is not None and not isinstance(fresnel, FresnelConductor) and fresnel.name != "fresnel":
            fresnel = make_model("trowbridge-reitz+fresnel").lobes[0].fresnel
        lobes.append(dataclasses.replace(lobe, shadowing=Smith(), fresnel=fresnel))
    return Model(m.diffuse, tuple(lobes))


@dataclasses.dataclass(frozen=True)
class Departure:
    """How far Mitsuba's evaluation of an export departs from the fitted model (ratio - 1 at named directions)."""

    exact: bool
    at_mirror: tuple[tuple[float, float, float], ...]  # (theta_i, theta_o, Mitsuba / fitted - 1), in-plane
    percentile_95: float  # of |Mitsuba / fitted - 1| over the hemisphere up to 85 degrees
    text: str


def hemisphere_grid() -> tuple[np.ndarray, ...]:
    """(theta_i, phi_i, theta_o, phi_o) in degrees: every incidence and view from 2.5 to 82.5 degrees in 5-degree
    steps, the view's azimuth all round in 15-degree steps; where an export is judged without data."""
    t = np.arange(2.5, 85.1, 5.0)
    a, b, c = (x.ravel() for x in np.meshgrid(t, t, np.arange(0.0, 360.0, 15.0), indexing="ij"))
    return a, np.zeros_like(a), b, c


MIRROR_PAIRS = ((10.0, 10.0), (30.0, 30.0), (60.0, 60.0), (70.0, 80.0), (80.0, 85.0))


def mitsuba_departure(result: FitResult) -> Departure:
    """How far Mitsuba 3 evaluating the export of ``result`` departs from brdffit's model, at a few in-plane
    directions (a V-groove or Schlick model has no exact Mitsuba twin), and the Smith model to fit instead."""
    m = make_model(result.components or result.model)
    plugin = _own_plugin(m)
    if plugin is not None:
        return Departure(True, tuple((a, b, 0.0) for a, b in MIRROR_PAIRS), 0.0,
                         f"exact: a fit of Mitsuba 3's own {plugin} BSDF")
    _check_exportable(m)
    twin = mitsuba_equivalent(m)
    if twin == m:
        return Departure(True, tuple((a, b, 0.0) for a, b in MIRROR_PAIRS), 0.0,
                         "exact: Mitsuba 3 evaluates this model as brdffit does, grazing included")
    p = result.channel_params(result.channels[0]) if result.channels else result.params
    ti, to = (np.array(x) for x in zip(*MIRROR_PAIRS))
    g = Geometry.from_degrees(ti, 0.0, to, 180.0)
    ratio = np.asarray(twin.brdf(p, g)) / np.asarray(m.brdf(p, g)) - 1
    a, _, b, c = hemisphere_grid()
    hemi = Geometry.from_degrees(a, 0.0, b, c)
    fitted = np.asarray(m.brdf(p, hemi))
    spread = np.abs(np.asarray(twin.brdf(p, hemi))[fitted > 0] / fitted[fitted > 0] - 1)
    p95 = float(np.percentile(spread, 95)) if spread.size else 0.0
    what = sorted({lobe.shadowing.name if lobe.shadowing else "no shadowing" for lobe in m.lobes
                   if not isinstance(lobe.shadowing, Smith) or lobe.shadowing.correlated}
                  | {lobe.fresnel.name for lobe in m.lobes if lobe.fresnel is not None and lobe.fresnel.name == "schlick"})
    pairs = ", ".join(f"{r * 100:+.2g} % at ({x:g}, {y:g})" for (x, y), r in zip(MIRROR_PAIRS, ratio))
    text = (f"not exact: Mitsuba 3 evaluates separable Smith shadowing and the exact Fresnel in place of this fit's "
            f"{' and '.join(what)}; at the mirror direction (theta_i, theta_o degrees) Mitsuba / fitted - 1 is {pairs}; "
            f"over the hemisphere up to 85 degrees the 95th percentile of |ratio - 1| is {p95 * 100:.2g} %. "
            f"Fit {twin.components_form} for an exact export")
    return Departure(False, tuple((x, y, float(r)) for (x, y), r in zip(MIRROR_PAIRS, ratio)), p95, text)


def _xml_value(parent, name: str, v: dict) -> None:
    if v["type"] == "srgb":
        tex = ET.SubElement(parent, "texture", {"type": "srgb", "name": name})
        ET.SubElement(tex, "rgb", {"name": "color", "value": ", ".join(repr(float(x)) for x in v["color"])})
        ET.SubElement(tex, "boolean", {"name": "unbounded", "value": "true"})
    elif isinstance(v["value"], list):
        ET.SubElement(parent, "spectrum", {"name": name, "value": ", ".join(f"{w:g}:{x!r}" for w, x in v["value"])})
    else:
        ET.SubElement(parent, "spectrum", {"name": name, "value": repr(float(v["value"]))})


def to_mitsuba_xml(result: FitResult, standalone: bool = True) -> str:
    """The same BSDF as Mitsuba 3 XML: a <bsdf id="fitted"> element preceded by a comment on its fidelity.

    ``standalone`` (the default, and what ``brdffit fit --export`` writes) gives it version="3.0.0", so that
    ``mitsuba.load_string`` loads the file as it is; ``standalone=False`` leaves the version out, for pasting
    into a <scene> (Mitsuba accepts the attribute on the root element only)."""
    def element(tag_id, d):
        el = ET.Element("bsdf", {"type": d["type"]})
        if tag_id:
            if standalone:
                el.set("version", "3.0.0")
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
            elif isinstance(v, bool):
                ET.SubElement(el, "boolean", {"name": k, "value": str(v).lower()})
            else:
                ET.SubElement(el, "float", {"name": k, "value": repr(float(v))})
        return el

    root = element("fitted", to_mitsuba_dict(result))
    ET.indent(root)
    note = mitsuba_departure(result).text.replace("--", "- -")  # '--' may not appear in an XML comment
    return f"<!-- brdffit {result.components or result.model}: {note} -->\n" + ET.tostring(root, encoding="unicode")


def _lobe_map(lobe: Lobe, p: dict[str, float]) -> dict:
    """A lobe's renderer parameters: alpha (GGX/Beckmann), Disney/UE roughness = sqrt(alpha), F0, eta/k, scale."""
    d: Distribution = lobe.distribution
    s = lobe.suffix
    out: dict = {"distribution": d.name}
    if d.name in _MITSUBA_DISTRIBUTIONS:
        rough = {k: p[name] for k, name in _roughness_names(lobe).items()}
        out.update(rough)
        out["roughness"] = {k.replace("alpha", "roughness"): math.sqrt(v) for k, v in rough.items()}
        out["specular_scale"] = 4 * _area(rough) * p["ks" + s]
    if lobe.fresnel is not None:
        eta, k = _index(lobe, p)
        out.update(eta=eta, k=k, F0=((eta - 1) ** 2 + k * k) / ((eta + 1) ** 2 + k * k))
    return out


def to_plain_json(result: FitResult) -> dict:
    """Renderer-neutral: the parameters, the model's component form, each lobe's renderer parameters
    (alpha, roughness = sqrt(alpha), F0, eta, k, the specular scale of an area-normalized D), per channel
    where the fit has channels, and the Mitsuba export's fidelity."""
    m = make_model(result.components or result.model)
    out = {"model": (result.components or result.model), "params": result.params,
           "convention": "brdf = kd/pi + sum over lobes of ks D G F / (N.E N.L), D peak-normalized (docs/conventions.md)"}
    per = {c: result.channel_params(c) for c in result.channels} if result.channels else {"": result.params}
    if result.channels:
        out["channels"] = per
    out["lobes"] = [{label or "all": _lobe_map(lobe, p) for label, p in per.items()} if result.channels else
                    _lobe_map(lobe, result.params) for lobe in m.lobes]
    try:
        dep = mitsuba_departure(result)
        out["mitsuba"] = {"exact": dep.exact, "departure_p95": dep.percentile_95, "note": dep.text}
    except ValueError as err:
        out["mitsuba"] = {"exact": False, "note": str(err)}
    return out

