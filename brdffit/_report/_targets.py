"""A fit converted to a renderer's own material, and how far that material departs from the fit.

A fitted lobe ks D G F / (N.E N.L) with the peak-normalized D = pi alpha^2 D_GGX is, in a renderer's terms,
s F D_GGX G / (4 N.E N.L) with s = 4 pi alpha^2 ks: the renderer's Fresnel has to reach s F0 at normal incidence
(and s at grazing, which only s = 1 gives). Each target holds what it can of (alpha, s F0, s, kd) and says in words
what it cannot; :func:`deviation` then evaluates the target's own BRDF (brdffit._models._renderers) at the data's
directions against the fit, and the exported material's visual verdict against the data.

    target       alpha            dielectric                                  metal (conductor or F = 1)
    gltf         roughness^2      ior = n, specular = min(1, s), tint s / it  metallic 1, base_color = s F0(n, k)
    principled   roughness^2      eta: F0(eta) = s F0(n) (mean over channels)  metallic 1, base_color = s F0(n, k)
    materialx    alpha (no map)   layer(dielectric: ior n, weight, tint; diffuse)   add(conductor n, k; diffuse)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from .._fit._results import FitResult
from .._models._model import (
    BlinnPhongLobe,
    Distribution,
    FresnelConductor,
    Gaussian,
    Lobe,
    Model,
    PhongLobe,
    TrowbridgeReitzAniso,
)
from .._models._names import model as make_model
from .._models._presets import RendererPreset, RoughPlastic
from .._models._renderers._gltf import gltf_brdf
from .._models._renderers._materialx import dielectric_throughput, materialx_brdf
from .._models._renderers._openpbr import modulated_ior, openpbr_brdf, tint_of_conductor
from .._models._renderers._principled import principled_brdf
from .._terms._fresnel_conductor import fresnel_conductor
from .._terms._geometry import Geometry
from .._terms._schlick import index_from_reflectance, normal_reflectance

RENDERERS = ("gltf", "principled", "materialx", "openpbr")
_SHADOWING = {"gltf": "smith-correlated", "principled": "smith", "materialx": "smith-correlated",
              "openpbr": "smith-correlated"}
ROUGHNESS_MAP = {"gltf": "alpha = roughness^2", "principled": "alpha = roughness^2",
                 "materialx": "alpha passed as the roughness (no remapping)", "openpbr": "alpha = specular_roughness^2"}


class ExportRefused(ValueError):
    """The target cannot hold this fit (a second lobe, anisotropy, a roughness per channel); the message says which
    export can."""


@dataclasses.dataclass(frozen=True)
class Target:
    """A material in one renderer's own parameters, per channel ('' for a fit without channels)."""

    renderer: str
    kind: str  # 'dielectric' or 'metal'
    per_channel: Mapping[str, Mapping[str, float]]
    losses: tuple[str, ...]  # what the target cannot hold, in words

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(self.per_channel)

    def brdf(self, label: str, geom: Geometry) -> np.ndarray:
        """The material's BRDF in channel ``label`` at ``geom``."""
        return self._evaluate({k: float(v) for k, v in self.per_channel[label].items()}, geom)

    def brdf_at(self, channel: np.ndarray, geom: Geometry) -> np.ndarray:
        """The BRDF at each direction of ``geom`` in the channel of index ``channel`` there (one evaluation)."""
        names = next(iter(self.per_channel.values()))
        table = {k: np.array([float(p[k]) for p in self.per_channel.values()]) for k in names}
        return self._evaluate({k: v[channel] for k, v in table.items()}, geom)

    def _evaluate(self, p: dict, geom: Geometry) -> np.ndarray:
        if self.renderer == "gltf":
            return np.asarray(gltf_brdf(p, geom))
        if self.renderer == "principled":
            return np.asarray(principled_brdf(p, geom))
        if self.renderer == "openpbr":
            return np.asarray(openpbr_brdf(p, geom))
        return np.asarray(materialx_brdf("dielectric" if self.kind == "dielectric" else "conductor", p, geom))


def _half_max_alpha(cos_beta: float) -> float:
    """The Trowbridge-Reitz c3 whose D3 is half its peak at the angle beta (Blinn 1977)."""
    c2 = cos_beta * cos_beta
    return math.sqrt((c2 - 1.0) / (c2 - math.sqrt(2.0)))


def _alpha(lobe: Lobe, p: Mapping[str, float], renderer: str) -> tuple[float, str | None]:
    """The GGX alpha a renderer takes for this lobe, and the loss in words when the distribution is not GGX."""
    d: Distribution = lobe.distribution
    if isinstance(d, TrowbridgeReitzAniso):
        raise ExportRefused(f"{renderer}: an anisotropic lobe is not exported here; the Mitsuba export (.xml) holds it")
    if d.name == "trowbridge-reitz":
        return float(p["c3"]), None
    if d.name == "beckmann":
        return float(p["m"]), "Beckmann facets as GGX with alpha = m (GGX has the longer tail)"
    if isinstance(d, Gaussian):
        beta = math.sqrt(math.log(2.0)) / float(p["c2"])
    elif isinstance(d, (PhongLobe, BlinnPhongLobe)):
        shininess = float(p["shininess"]) * (4.0 if isinstance(d, PhongLobe) else 1.0)  # (R.E) spreads twice as fast
        beta = math.acos(2.0 ** (-1.0 / max(shininess, 1e-9)))
    else:
        raise ExportRefused(f"{renderer}: a {d.name} lobe has no GGX counterpart")
    return _half_max_alpha(math.cos(min(beta, 1.5))), f"{d.name} as GGX of the same half-maximum width"


@dataclasses.dataclass(frozen=True)
class _Source:
    """What every target is made from, per channel: kd, the lobe's s F0 and s, (n, k), and the shared alpha."""

    alpha: float
    metal: bool
    kd: dict[str, float]
    scale: dict[str, float]  # s = 4 pi alpha^2 ks
    f0: dict[str, float]  # the lobe's own F0 (1 without Fresnel)
    n: dict[str, float]
    k: dict[str, float]
    losses: tuple[str, ...]


_INDEX = {"principled": "eta", "gltf": "ior", "openpbr": "specular_ior"}
_ROUGHNESS = {"principled": "roughness", "gltf": "roughness", "openpbr": "specular_roughness"}


def _preset_source(preset: RendererPreset, per: dict[str, dict[str, float]]) -> _Source:
    """A renderer preset's fit in the terms every target is made from (another renderer's preset converts)."""
    name = preset.preset
    alpha = float(next(iter(per.values()))[_ROUGHNESS[name]]) ** 2
    n = {c: float(p[_INDEX[name]]) for c, p in per.items()}
    kd = {c: float(p["base_color"]) for c, p in per.items()}
    scale = {c: float(p.get("specular_color", 1.0)) for c, p in per.items()}
    f0 = {c: float(normal_reflectance(v)) for c, v in n.items()}
    return _Source(alpha, False, kd, scale, f0, n, {c: 0.0 for c in per}, (f"converted from the {name} preset",))


def _exact_target(preset: RendererPreset, per: dict[str, dict[str, float]]) -> Target:
    """A fit in a renderer's preset, in that renderer's parameters: the same numbers."""
    fixed = {"principled": {"metallic": 0.0}, "gltf": {"metallic": 0.0, "specular": 1.0, "specular_color": 1.0},
             "openpbr": {"base_metalness": 0.0, "specular_weight": 1.0}}[preset.preset]
    return Target(preset.preset, "dielectric", {c: {**{k: float(v) for k, v in p.items()}, **fixed} for c, p in per.items()},
                  ())


_NORMAL = Geometry.from_degrees(0.0, 0.0, 0.0, 0.0)


def _coat_source(per: dict[str, dict[str, float]], renderer: str) -> _Source:
    """A roughplastic fit: its coat is the target's specular lobe (scale = ks: Mitsuba's GGX is normalized), its
    body the target's diffuse with the albedo it shows at normal incidence."""
    first = next(iter(per.values()))
    alpha = float(first["c3"])
    kd = {c: float(p["kd"]) * math.pi * float(RoughPlastic().parts(p, _NORMAL)["kd"]) for c, p in per.items()}
    n = {c: float(p["n"]) for c, p in per.items()}
    losses = ["the target's Lambertian diffuse in place of the coat's transmission in and out (the body's darkening "
              "towards grazing dropped; its albedo taken at normal incidence)"]
    if _SHADOWING[renderer] != "smith":
        losses.append("height-correlated Smith shadowing in place of the coat's separable Smith")
    return _Source(alpha, False, kd, {c: float(p["ks"]) for c, p in per.items()},
                   {c: float(normal_reflectance(v)) for c, v in n.items()}, n, {c: 0.0 for c in per}, tuple(losses))


def _source(result: FitResult, renderer: str) -> _Source:
    m: Model = make_model(result.components or result.model)
    if isinstance(m, RoughPlastic):
        labels = tuple(result.channels) or ("",)
        return _coat_source({c: result.channel_params(c) if c else result.params for c in labels}, renderer)
    if isinstance(m, RendererPreset):
        labels = tuple(result.channels) or ("",)
        return _preset_source(m, {c: result.channel_params(c) if c else result.params for c in labels})
    if len(m.lobes) > 1:
        raise ExportRefused(f"{renderer}: {len(m.lobes)} specular lobes, and the target holds one; the Mitsuba export "
                            "(.xml) holds several, or fit one lobe")
    labels = tuple(result.channels) or ("",)
    per = {c: result.channel_params(c) if c else result.params for c in labels}
    losses = []
    at_normal = {c: 1.0 for c in labels}  # the diffuse term's shape at normal incidence, on Lambert's kd/pi
    if m.sheen is not None:
        losses.append("the sheen lobe dropped (the target's own sheen is not written)")
    if m.diffuse is not None and m.diffuse.name != "lambert":
        what = {"coated-diffuse": "the coat's transmission", "minnaert": "its limb darkening",
                "burley": "its grazing darkening and retro-reflection",
                "eon": "its roughness: the retro-reflection and the multiple scattering"}.get(m.diffuse.name, "its shape")
        losses.append(f"the target's diffuse in place of the fit's {m.diffuse.name} term ({what} dropped; its albedo "
                      "taken at normal incidence)")
        at_normal = {c: float(m.diffuse.shape(p, _NORMAL)) for c, p in per.items()}
    if m.lobes:
        lobe = m.lobes[0]
        alphas = {c: _alpha(lobe, p, renderer) for c, p in per.items()}
        if len({a for a, _ in alphas.values()}) > 1:
            raise ExportRefused(f"{renderer}: the roughness varies per channel in this fit and a renderer's is one "
                                "number; fit it shared")
        alpha, loss = next(iter(alphas.values()))
        losses += [loss] if loss else []
        fr = lobe.fresnel
        metal = fr is None or isinstance(fr, FresnelConductor)
        n = {c: (float(p["n"]) if fr is not None else 0.0) for c, p in per.items()}
        k = {c: (float(p["k"]) if isinstance(fr, FresnelConductor) else (1.0 if fr is None else 0.0)) for c, p in per.items()}
        f0 = {c: float(fresnel_conductor(1.0, n[c], k[c])) if metal else float(normal_reflectance(n[c])) for c in labels}
        scale = {c: 4.0 * math.pi * alpha * alpha * float(p["ks"]) for c, p in per.items()}
        if fr is not None and fr.name == "schlick" and renderer != "gltf":
            losses.append("the exact Fresnel in place of the fit's Schlick approximation")
        if lobe.shadowing is None:
            losses.append("Smith shadowing where the fit has none")
        elif lobe.shadowing.name != _SHADOWING[renderer]:
            losses.append(f"{'height-correlated' if renderer != 'principled' else 'separable'} Smith shadowing in place "
                          f"of the fit's {lobe.shadowing.name}")
    else:
        alpha, metal = 1.0, False
        n, k, f0, scale = ({c: v for c in labels} for v in (1.5, 0.0, 0.04, 0.0))
    kd = {c: float(p.get("kd", 0.0)) * at_normal[c] for c, p in per.items()}
    return _Source(alpha, metal, kd, scale, f0, n, k, tuple(losses))


def _clipped(values: dict[str, float], upper: float, what: str, losses: list) -> dict[str, float]:
    if max(values.values()) > upper:
        losses.append(f"{what} above {upper:g} ({max(values.values()):.3g}) clipped to {upper:g}: the fit's amplitude "
                      "exceeds what the target's parameter can hold (uncalibrated units, or an albedo above 1)")
    return {c: min(v, upper) for c, v in values.items()}


def _weight_and_tint(src: _Source) -> tuple[float, dict[str, float]]:
    """The lobe's amplitude s as a weight of at most 1 and a tint per channel (s = weight x tint)."""
    weight = min(1.0, max(src.scale.values()))
    return weight, {c: s / weight if weight > 0 else 1.0 for c, s in src.scale.items()}


def _one_index(per: dict[str, dict], key: str, what: str, losses: list) -> dict[str, dict]:
    """``per`` with the index ``key`` one number (the mean) where the fit has one per channel."""
    values = {p[key] for p in per.values()}
    if len(values) == 1:
        return per
    losses.append(f"the index per channel averaged: {what} is one number")
    mean = float(np.mean([p[key] for p in per.values()]))
    return {c: {**p, key: mean} for c, p in per.items()}


def _metal_base(s0: dict[str, float], losses: list) -> dict[str, float]:
    """A Schlick metal's base colour: the lobe's reflectance at normal incidence, at most 1."""
    losses.append("Schlick's Fresnel from F0 = base_color in place of the exact conductor Fresnel")
    return _clipped(s0, 1.0, "base_color (the metal's F0)", losses)


def to_target(result: FitResult, renderer: str) -> Target:
    """``result`` in ``renderer``'s parameters (:data:`RENDERERS`); :class:`ExportRefused` where it cannot hold it."""
    if renderer not in RENDERERS:
        raise ValueError(f"renderer {renderer!r}: one of {', '.join(RENDERERS)}")
    m = make_model(result.components or result.model)
    if isinstance(m, RendererPreset) and m.preset == renderer:
        labels = tuple(result.channels) or ("",)
        return _exact_target(m, {c: result.channel_params(c) if c else result.params for c in labels})
    src = _source(result, renderer)
    losses = list(src.losses)
    labels = tuple(src.kd)
    s0 = {c: src.scale[c] * src.f0[c] for c in labels}  # the lobe's reflectance at normal incidence
    if src.metal and any(v > 0 for v in src.kd.values()) and renderer not in ("materialx",):
        losses.append(f"the diffuse term (kd up to {max(src.kd.values()):.3g}) dropped: a metal has none in {renderer}")
    roughness = math.sqrt(src.alpha)  # what glTF, principled and OpenPBR take (alpha = roughness^2)
    if renderer == "gltf":
        if src.metal:
            base = _metal_base(s0, losses)
            per = {c: {"base_color": base[c], "metallic": 1.0, "roughness": roughness} for c in labels}
        else:
            weight, colour = _weight_and_tint(src)
            colour_max = max(colour.values())
            f0_max = min(1.0, float(normal_reflectance(src.n[labels[0]])) * colour_max)
            base = _clipped({c: src.kd[c] / (1.0 - weight * f0_max) for c in labels}, 1.0, "base_color", losses)
            losses.append("Schlick's Fresnel in place of the exact one")
            if max(src.scale.values()) > 1.0:
                losses.append(f"the highlight's grazing reflectance held at 1 (the fit's is {max(src.scale.values()):.3g})")
            per = {c: {"base_color": base[c], "metallic": 0.0, "roughness": roughness, "ior": src.n[c],
                       "specular": weight, "specular_color": colour[c], "specular_color_max": colour_max} for c in labels}
            per = _one_index(per, "ior", "KHR_materials_ior", losses)
    elif renderer == "principled":
        if src.metal:
            base = _metal_base(s0, losses)
            per = {c: {"base_color": base[c], "metallic": 1.0, "roughness": roughness, "eta": 1.5} for c in labels}
        else:
            f0 = min(float(np.mean(list(s0.values()))), 0.999)
            eta = float(index_from_reflectance(max(f0, 1e-8)))
            if len(set(s0.values())) > 1:
                losses.append("the highlight's colour averaged: principled's specular is one number")
            if abs(max(src.scale.values()) - 1.0) > 1e-3:
                losses.append(f"the highlight's amplitude held by the index (eta {eta:.4g} for the "
                              f"fit's n {src.n[labels[0]]:.4g}), so its grazing reflectance is 1")
            base = _clipped(dict(src.kd), 1.0, "base_color", losses)
            losses.append("Burley's diffuse (darker at grazing, retro-reflective when rough) in place of Lambert")
            per = {c: {"base_color": base[c], "metallic": 0.0, "roughness": roughness, "eta": eta} for c in labels}
    elif renderer == "openpbr":
        if src.metal:
            weight = min(1.0, float(np.mean(list(src.scale.values()))))
            base = _clipped({c: s0[c] / weight if weight > 0 else 0.0 for c in labels}, 1.0, "base_color (F0)", losses)
            tint = {c: float(tint_of_conductor(fresnel_conductor(1.0 / 7.0, src.n[c], src.k[c]), base[c])) for c in labels}
            losses.append("the F82-tint Fresnel in place of the exact (n, k): equal at 0 and 82 degrees only")
            per = {c: {"base_color": base[c], "base_metalness": 1.0, "specular_weight": weight, "specular_color": tint[c],
                       "specular_roughness": roughness} for c in labels}
        else:
            weight, tint = _weight_and_tint(src)
            ior = float(modulated_ior(src.n[labels[0]], weight))
            through = {c: float(dielectric_throughput(1.0, src.alpha, normal_reflectance(ior), 1.0)) for c in labels}
            base = _clipped({c: src.kd[c] / through[c] for c in labels}, 1.0, "base_color", losses)
            per = {c: {"base_color": base[c], "base_metalness": 0.0, "specular_weight": weight,
                       "specular_color": tint[c], "specular_roughness": roughness, "specular_ior": src.n[c]}
                   for c in labels}
            per = _one_index(per, "specular_ior", "specular_ior", losses)
            losses.append("the diffuse under the specular layer's directional albedo in place of a plain sum")
        losses.append("energy compensation for multiple scattering added (Turquin 2019)")
    else:
        if src.metal:
            weight = float(np.mean(list(src.scale.values())))
            if len(set(src.scale.values())) > 1:
                losses.append("the highlight's colour only through (n, k): conductor_bsdf's weight is one number")
            per = {c: {"base_color": src.kd[c], "weight": weight, "n": src.n[c], "k": src.k[c], "alpha": src.alpha}
                   for c in labels}
        else:
            weight, tint = _weight_and_tint(src)
            through = {c: float(dielectric_throughput(1.0, src.alpha, normal_reflectance(src.n[c]), weight)) for c in labels}
            per = {c: {"base_color": src.kd[c] / through[c], "weight": weight, "tint": tint[c], "ior": src.n[c],
                       "alpha": src.alpha} for c in labels}
            losses.append("the diffuse under the coat's directional albedo (layer) in place of a plain sum")
        losses.append("energy compensation for multiple scattering added (Turquin 2019)")
    return Target(renderer, "metal" if src.metal else "dielectric", per, tuple(dict.fromkeys(losses)))


@dataclasses.dataclass(frozen=True)
class Deviation:
    """How far an exported material departs from the fit at the data's directions, and whether that shows."""

    renderer: str
    p95: float  # of |target / fit - 1| over the samples where the fit is positive
    median: float
    maximum: float
    n_samples: int
    where: str  # 'the data's directions' or the grid used without data
    visual: object | None  # brdffit._judge._visual.Visual of the exported material against the data
    losses: tuple[str, ...]
    fit_visual: object | None = None  # the fit's own, for comparison

    @property
    def text(self) -> str:
        what = "; ".join(self.losses) if self.losses else "nothing lost"
        shown = ""
        if self.visual is not None and self.visual.adequate:
            shown = f", not visible (p95 ΔE_ITP {self.visual.delta_e['p95']:.2g} <= {self.visual.threshold:.2g})"
        elif self.visual is not None:
            shown = f", visible (p95 ΔE_ITP {self.visual.delta_e['p95']:.2g} > {self.visual.threshold:.2g})"
        own = ""
        if self.fit_visual is not None:
            own = f"; the fit's own p95 ΔE_ITP {self.fit_visual.delta_e['p95']:.2g}"
        return f"{self.renderer}: {what}: p95 {100 * self.p95:.3g} % from the fit at {self.where}{shown}{own}"

    def to_json(self) -> dict:
        return {"renderer": self.renderer, "p95_relative": self.p95, "median_relative": self.median,
                "max_relative": self.maximum, "n_samples": self.n_samples, "where": self.where,
                "losses": list(self.losses), "text": self.text,
                "visual": None if self.visual is None else self.visual.to_json()}


class _Exported:
    """A fit whose predictions are the exported material's: what the visual verdict needs of a result."""

    def __init__(self, result: FitResult, predictions: np.ndarray):
        self._result, self._predictions = result, predictions

    def __getattr__(self, name):
        return getattr(self._result, name)

    def predict(self, m) -> np.ndarray:
        return self._predictions


def target_values(result: FitResult, target: Target, m) -> np.ndarray:
    """The exported material at every sample of ``m``, in the fit's quantity (each sample in its own channel)."""
    out = target.brdf_at(result.channel_index(m), Geometry.from_degrees(m.theta_i, m.phi_i, m.theta_o, m.phi_o))
    return out * m.cos_theta_i if result.quantity == "intensity" else out


def deviation(result: FitResult, target: Target, m=None, scene=None, floor: dict | None = None) -> Deviation:
    """The exported material against the fit at ``m``'s directions (a hemisphere grid without data, and then no
    visual verdict), and its visual verdict against ``m`` on the same bar as the fit's own (``floor``: that bar's
    noise floor when ``result`` does not carry its verdict, e.g. read back from a fit JSON)."""
    from .._data._measurements import Measurements
    from .._judge._visual import visual_verdict
    from ._export import hemisphere_grid

    where = "the data's directions"
    if m is None:
        angles = hemisphere_grid()
        labels = target.channels
        reps = [np.full(len(angles[0]), c) for c in labels]
        tiled = [np.tile(a, len(labels)) for a in angles]
        m = Measurements(*tiled, np.ones(len(tiled[0])), channel=np.concatenate(reps) if result.channels else None)
        where, data = "a hemisphere grid to 85 degrees (no data given)", False
    else:
        data = True
    fitted = np.asarray(result.predict(m))
    exported = target_values(result, target, m)
    positive = fitted > 0
    rel = np.abs(exported[positive] / fitted[positive] - 1.0)
    visual = None
    if data:
        if getattr(result, "visual", None) is not None:
            floor = result.visual.noise_floor
        visual = visual_verdict(m, _Exported(result, exported), scene, floor=floor)
    stats = (float(np.percentile(rel, 95)), float(np.median(rel)), float(rel.max())) if rel.size else (0.0, 0.0, 0.0)
    return Deviation(target.renderer, *stats, int(rel.size), where, visual, target.losses,
                     getattr(result, "visual", None))
