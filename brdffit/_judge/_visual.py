"""The visual verdict: is a fit's misfit visible? ΔE_ITP between measured and fitted radiance.

Radiance as a renderer shows it (docs/conventions.md section 5c): XYZ in cd/m² = 203 · π · cosθi · (the BRDF
as XYZ), so that a white Lambertian surface lit at normal incidence is 203 cd/m², the reference white of
ITU-R BT.2408. Spectral channels are integrated with the CIE 1931 2° observer under D65 (a perfect white has
Y = 1), R, G, B channels are linear sRGB, and one channel (or channels that are not colours) is a grey of
D65's chromaticity. The XYZ go to BT.2020 RGB, negative light (noise below zero) is clipped at 0, and then
to ICtCp (BT.2100 PQ, absolute, 10 000 cd/m² peak). ΔE_ITP (ITU-R BT.2124) is 720 · |ΔI, ΔCt/2, ΔCp|: 1 is
about one just-noticeable difference.

Each measured direction (all channels together) is weighted by the solid angle it stands for within the
scene: per incidence, a Fibonacci lattice over the outgoing hemisphere is shared out among the measured
directions, each lattice point to its nearest, times the scene's weight there. The noise floor is the ΔE
that the measurement's own noise makes: between the fit and copies of it with that noise added (σ from the
file, or the noise model's estimate). The resolution floor is the ΔE of the data's own model-free reference
(brdffit._judge._reference): what the data can tell. Each region (the highlight, off-specular, grazing) is
judged on its own: its p95 against the largest of one JND, its noise floor's p95 and its resolution floor's p95;
the fit is visually adequate when every region passes.

References:
    ITU-R BT.2124-0 (2019), Objective metric for the assessment of the potential visibility of colour
        differences in television (ΔE_ITP).
    ITU-R BT.2100-2 (2018) (PQ, ICtCp); ITU-R BT.2408-7 (2023) (203 cd/m² reference white).
    Kavoosighafi, Hajisharif, Miandji, Unger (2025), Computer Graphics Forum: ΔE_ITP on rendered materials
        tracks observers' judgements of BRDF differences best among the image metrics tested.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from .._data._colour import colour_kind, to_xyz
from .._data._colour_tables import PEAK as PEAK
from .._data._colour_tables import delta_e_itp as itp_difference
from .._data._colour_tables import pq_encode, xyz_ictcp
from .._data._measurements import Measurements, unique_rows
from .._data._scene import Scene
from ._reference import NEIGHBOURS, REGION_WORDS, references, region_masks

JND = 1.0
REFERENCE_WHITE = 203.0  # cd/m², ITU-R BT.2408
NOISE_COPIES = 16


@dataclasses.dataclass(frozen=True, eq=False)
class Visual:
    """The visual verdict of one fit. ``delta_e``, ``noise_floor`` and ``resolution_floor`` hold weighted
    statistics of ΔE_ITP over the measured directions; ``regions`` the verdict of each region (highlight,
    off-specular, grazing), which must all pass; the per-direction arrays are kept for maps (not written to JSON)."""

    delta_e: dict[str, float]
    noise_floor: dict[str, Any] | None
    adequate: bool
    colour: str
    scale: dict[str, Any]
    domain: dict[str, Any]
    where: str
    n_directions: int
    dropped: int
    geometry: np.ndarray  # (D, 4): theta_i, phi_i, theta_o, phi_o in degrees
    per_direction: np.ndarray  # (D,) ΔE_ITP
    weight: np.ndarray  # (D,) solid-angle weights within the scene, summing to 1
    jnd: float = JND
    resolution_floor: dict[str, Any] | None = None
    regions: dict[str, dict[str, Any]] = dataclasses.field(default_factory=dict)
    reference: np.ndarray | None = None  # (D, C) the data's own reference, BRDF in the file's units

    def reference_predictions(self, m: Measurements, r) -> np.ndarray:
        """The data's own reference at each sample of ``m`` in fit ``r``'s quantity, as ``r.predict(m)`` gives
        the fit's: judged by :func:`visual_verdict` as a fit, it passes in every region (the rule's own check).
        NaN at directions outside the scene."""
        index, _ = directions(m)
        values = self.reference[index, r.channel_index(m)]
        return values * m.cos_theta_i if r.quantity == "intensity" else values

    @property
    def worst(self) -> str | None:
        """The region furthest above its bar (or closest to it, when every region passes)."""
        if not self.regions:
            return None
        return max(self.regions, key=lambda k: self.regions[k]["p95"] - self.regions[k]["threshold"])

    @property
    def threshold(self) -> float:
        """The bar of the worst region (:attr:`worst`): the largest of one JND, its noise floor's p95 and its
        resolution floor's p95."""
        if self.worst is not None:
            return self.regions[self.worst]["threshold"]
        floor = self.noise_floor["p95"] if self.noise_floor else 0.0
        return max(self.jnd, floor)

    def to_json(self) -> dict[str, Any]:
        return {"delta_e": dict(self.delta_e), "noise_floor": None if self.noise_floor is None else dict(self.noise_floor),
                "resolution_floor": None if self.resolution_floor is None else dict(self.resolution_floor),
                "regions": {k: dict(v) for k, v in self.regions.items()},
                "jnd": self.jnd, "threshold": self.threshold, "adequate": self.adequate,
                "weights": "solid angle within the scene's domain (nearest measured direction of a Fibonacci lattice "
                           "per incidence, times the scene's weight)",
                "rule": "every region's p95 at most the largest of one JND, its noise floor's p95 and the p95 of the "
                        "data's own model-free reference there",
                "colour": self.colour, "scale": dict(self.scale), "domain": dict(self.domain), "where": self.where,
                "n_directions": self.n_directions, "dropped_directions": self.dropped,
                "metric": "delta E ITP (ITU-R BT.2124), radiance = 203 cd/m2 * pi * cos(theta_i) * BRDF"}

    def describe(self) -> str:
        if not self.regions:
            return f"visually: p95 ΔE_ITP {_n(self.delta_e['p95'])}, no region to judge"
        failing = [k for k, v in self.regions.items() if not v["adequate"]]
        if not failing:
            parts = ", ".join(f"{k} {_n(v['p95'])} <= {_n(v['threshold'])}" for k, v in self.regions.items())
            return f"visually: the misfit is not visible (p95 ΔE_ITP by region: {parts})"
        parts = "; ".join(f"{REGION_WORDS[k]}: p95 {_n(self.regions[k]['p95'])} > {_n(self.regions[k]['threshold'])} "
                          f"({_bar_words(self.regions[k])}), {_n(self.regions[k]['p95'] - self.regions[k]['threshold'])}"
                          " JND above it" for k in failing)
        return f"visually: the misfit is visible {parts}"


def _n(x: float) -> str:
    """A ΔE in words: whole numbers from 10 up, two significant digits below."""
    return f"{x:.0f}" if abs(x) >= 10 else f"{x:.2g}"


def _bar_words(region: dict[str, Any]) -> str:
    bar = region["threshold"]
    if bar == region["resolution_floor"] and bar > JND:
        return "what the data resolve there"
    if bar == region["noise_floor"] and bar > JND:
        return "the noise floor there"
    return "one JND"


def directions(m: Measurements) -> tuple[np.ndarray, np.ndarray]:
    """(each sample's direction index, the (D, 4) geometry of the distinct directions) - channels share them."""
    key = np.round(np.stack([m.theta_i, m.phi_i, m.theta_o, m.phi_o], axis=1), 4)
    geometry, index = unique_rows(key)
    return index, geometry


def _matrix(values: np.ndarray, index: np.ndarray, channel: np.ndarray, n_dir: int, n_chan: int) -> np.ndarray:
    out = np.full((n_dir, n_chan), np.nan)
    out[index, channel] = values
    return out


def radiance_ictcp(brdf: np.ndarray, labels: tuple[str, ...], cos_theta_i: np.ndarray) -> np.ndarray:
    """ICtCp (D, K, 3) of the radiance of BRDF values (D, C): K = 1 for colour channels, K = C greys otherwise."""
    kind = colour_kind(labels) if len(labels) > 1 else None
    if kind is None:
        return _grey_ictcp(REFERENCE_WHITE * math.pi * cos_theta_i[:, None] * brdf)
    xyz = REFERENCE_WHITE * math.pi * cos_theta_i[:, None, None] * to_xyz(brdf, labels)[:, None, :]
    return xyz_ictcp(xyz)


def _grey_ictcp(luminance: np.ndarray) -> np.ndarray:
    """ICtCp (..., 3) of greys of D65's chromaticity with these luminances (cd/m²). BT.2020's white is D65, so such a
    grey is R = G = B = Y; every row of ICtCp's RGB -> LMS matrix sums to 1, so L = M = S = Y, and the LMS' -> ICtCp
    matrix takes (p, p, p) to (p, 0, 0): the PQ of the luminance alone, a third of the colour conversion's work
    (16 noisy copies of a 2000-direction file: 14 -> 2.5 ms). Equal to colour-science's whole path to 1e-13
    (tests/test_visual.py)."""
    intensity = pq_encode(np.maximum(luminance, 0.0))
    return np.stack([intensity, np.zeros_like(intensity), np.zeros_like(intensity)], axis=-1)


def delta_e_itp(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """ΔE_ITP between ICtCp arrays (..., K, 3), the largest over K (the greys of non-colour channels)."""
    return np.max(np.atleast_1d(itp_difference(a, b)).reshape(a.shape[:-1]), axis=-1)


def _fibonacci_hemisphere(n: int) -> np.ndarray:
    k = np.arange(n) + 0.5
    z = 1.0 - k / n  # uniform in cos(theta) over the hemisphere: equal solid angle per point
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _outgoing(theta_o: np.ndarray, relative_phi: np.ndarray) -> np.ndarray:
    t, p = np.radians(theta_o), np.radians(relative_phi)
    return np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.sin(np.radians(90.0) - t)], axis=1)


def incidence_keys(geometry: np.ndarray, max_groups: int = 12) -> np.ndarray:
    """A group per incidence direction, or per 10-degree range of theta_i for scattered incidences."""
    ti = np.round(geometry[:, 0], 2)
    if np.unique(ti).size <= max_groups:
        return unique_rows(np.round(geometry[:, :2], 2))[1]
    return np.floor(geometry[:, 0] / 10.0).astype(int)


def solid_angle_weights(geometry: np.ndarray, scene: Scene) -> np.ndarray:
    """Weights (D,) summing to 1: the solid angle each direction stands for within the scene, per incidence.
    Kept for the last few (directions, scene): ``select`` judges every candidate on the same directions."""
    geometry = np.ascontiguousarray(geometry, dtype=float)
    return _solid_angle_weights(geometry.shape, geometry.tobytes(), scene).copy()


@functools.lru_cache(maxsize=4)
def _solid_angle_weights(shape: tuple[int, ...], data: bytes, scene: Scene) -> np.ndarray:
    from scipy.spatial import cKDTree

    geometry = np.frombuffer(data).reshape(shape)
    weight = np.zeros(len(geometry))
    inside = scene.weight(geometry[:, 0], geometry[:, 2]) > 0
    groups = incidence_keys(geometry)
    for g in np.unique(groups[inside]):
        members = np.flatnonzero(inside & (groups == g))
        n_full = int(np.clip(8 * members.size, 2048, 1 << 17))
        lattice = _fibonacci_hemisphere(n_full)
        lattice_theta = np.degrees(np.arccos(np.clip(lattice[:, 2], -1.0, 1.0)))
        reach = min(90.0, geometry[members, 2].max() + 2.0)
        lattice, lattice_theta = lattice[lattice_theta <= reach], lattice_theta[lattice_theta <= reach]
        pts = _outgoing(geometry[members, 2], geometry[members, 3] - geometry[members, 1])
        nearest = cKDTree(pts).query(lattice)[1]
        w = scene.weight(geometry[members[nearest], 0], lattice_theta) * (2 * math.pi / n_full)
        weight[members] = np.bincount(nearest, w, minlength=members.size)
    total = weight.sum()
    return weight / total if total > 0 else weight


def weighted_quantile(x: np.ndarray, w: np.ndarray, q: float) -> float:
    """The smallest x whose cumulative weight reaches q (inverted CDF)."""
    order = np.argsort(x)
    cum = np.cumsum(w[order])
    return float(x[order][min(int(np.searchsorted(cum, q * cum[-1] - 1e-12 * cum[-1])), x.size - 1)])


def statistics(x: np.ndarray, w: np.ndarray) -> dict[str, float]:
    keep = w > 0
    x, w = x[keep], w[keep]
    return {"mean": float(np.sum(w * x) / np.sum(w)), "p50": weighted_quantile(x, w, 0.5),
            "p95": weighted_quantile(x, w, 0.95), "max": float(np.max(x))}


def noise_floor(fitted: np.ndarray, fit_ictcp: np.ndarray, sigma: np.ndarray, labels, cos_theta_i: np.ndarray,
                weight: np.ndarray, source: str, masks: dict[str, np.ndarray], seed: int = 0) -> dict[str, Any]:
    """ΔE between the fit and noisy copies of it: p50, and as p95 the largest of the copies' p95s (the p95 that the
    noise alone reaches in one realisation; a fit to one noisy realisation scatters about its own p95 by a few
    percent, so the pooled p95 would fail a correct model about half the time); the same p95 per region."""
    rng = np.random.default_rng(seed)
    # every copy in one colour conversion (the same draws, in the same order, as one copy at a time)
    noisy = fitted[None] + sigma[None] * rng.standard_normal((NOISE_COPIES,) + sigma.shape)
    d = fitted.shape[0]
    ictcp = radiance_ictcp(noisy.reshape((NOISE_COPIES * d,) + fitted.shape[1:]), labels,
                           np.tile(cos_theta_i, NOISE_COPIES))
    de = delta_e_itp(ictcp, np.tile(fit_ictcp, (NOISE_COPIES, 1, 1))).reshape(NOISE_COPIES, d)
    per_copy = [statistics(row, weight) for row in de]
    regions = {k: max(weighted_quantile(row[mask], weight[mask], 0.95) for row in de)
               for k, mask in masks.items() if np.any(weight[mask] > 0)}
    return {"p50": float(np.median([c["p50"] for c in per_copy])), "p95": float(max(c["p95"] for c in per_copy)),
            "p95_median": float(np.median([c["p95"] for c in per_copy])), "copies": NOISE_COPIES, "sigma": source,
            "regions": regions}


def resolution_floor(refs: dict[str, np.ndarray], measured_ictcp: np.ndarray, labels, cos_theta_i: np.ndarray,
                     weight: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, Any]:
    """ΔE between the data and their own model-free references ``refs`` (brdffit._judge._reference.references, at
    the judged directions): what the data resolve, per region the better reference's p95 there (named in
    ``region_reference``), overall that of the reference better overall. A reference is a fit too, judged by the
    same rule, and passes by it."""
    judged = {}
    for name, ref in refs.items():
        de = delta_e_itp(radiance_ictcp(ref, labels, cos_theta_i), measured_ictcp)
        judged[name] = (statistics(de, weight), {k: weighted_quantile(de[mask], weight[mask], 0.95)
                                                 for k, mask in masks.items() if np.any(weight[mask] > 0)})
    overall = min(judged, key=lambda k: judged[k][0]["p95"])
    out: dict[str, Any] = dict(judged[overall][0])
    out["regions"] = {k: min(j[1][k] for j in judged.values()) for k in judged[overall][1]}
    out["region_reference"] = {k: min(judged, key=lambda n: judged[n][1][k]) for k in judged[overall][1]}
    out["reference"] = overall
    out["method"] = (f"leave-one-out: each direction from its {NEIGHBOURS} nearest measured directions (inverse "
                     "distance weights), among the views at the same incidence ('views') or in (theta_h, theta_d) "
                     "('half-difference'); per region the better")
    return out


def _combined(refs: dict[str, np.ndarray], geometry: np.ndarray, resolution: dict[str, Any]) -> np.ndarray:
    """The reference's values: each region's directions from the reference that won there."""
    out = np.array(refs[resolution["reference"]], copy=True)
    masks = region_masks(geometry)
    for k, name in resolution["region_reference"].items():
        out[masks[k]] = refs[name][masks[k]]
    return out


def judge_regions(de: np.ndarray, weight: np.ndarray, masks: dict[str, np.ndarray], noise: dict[str, Any],
                  resolution: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each region's p95 against its bar: the largest of one JND, its noise floor and its resolution floor."""
    out = {}
    for k, mask in masks.items():
        inside = mask & (weight > 0)
        if not inside.any():
            continue
        p95 = weighted_quantile(de[inside], weight[inside], 0.95)
        n = noise.get("regions", {}).get(k, noise["p95"])
        r = resolution["regions"].get(k, 0.0)
        bar = max(JND, n, r)
        out[k] = {"p95": p95, "mean": float(np.sum(weight[inside] * de[inside]) / np.sum(weight[inside])),
                  "threshold": bar, "noise_floor": n, "resolution_floor": r,
                  "weight": float(np.sum(weight[inside])), "n_directions": int(inside.sum())}
        out[k]["adequate"] = bool(p95 <= bar * (1 + 1e-9))  # to rounding: the reference's own p95 is its bar
    return out


def _where(regions: dict[str, dict[str, Any]]) -> str:
    """Where the misfit shows, in words: the failing regions, their share of the scene, their excess."""
    failing = {k: v for k, v in regions.items() if not v["adequate"]}
    if not failing:
        return "nowhere above the threshold"
    ranked = sorted(failing.items(), key=lambda kv: -(kv[1]["p95"] - kv[1]["threshold"]))
    return ", ".join(f"{REGION_WORDS[k]} ({100 * v['weight']:.0f} % of the scene; p95 {v['p95']:.3g} > "
                     f"{v['threshold']:.3g})" for k, v in ranked)


def scale_of(m: Measurements, r) -> dict[str, Any]:
    """The factor that brings the file's values to BRDF in 1/sr, and why."""
    units = str(m.metadata.get("units", "")) if m.metadata else ""
    energy = getattr(r, "energy", None)
    if energy is None and "uncalibrated" in units:  # select's and fit_many's fits skip it: the same scale as fit's
        from .._models._energy import energy as albedo_of
        from .._models._names import model as make_model

        per = {c: r.channel_params(c) for c in r.channels} if r.channels else {"": r.params}
        energy = albedo_of(make_model(r.components or r.model), per)
    albedo = energy.maximum[0] if energy is not None else None
    if "uncalibrated" in units or (albedo is not None and albedo > 1.5):
        factor = 1.0 / albedo if albedo and albedo > 0 else 1.0
        why = (f"the file's values are in uncalibrated units ({units or 'the fit reflects ' + format(albedo, '.3g')}"
               f"{' times what it receives' if not units else ''}): scaled by {factor:.3g} so that the fitted albedo "
               "is at most 1" if albedo else "the file's values are in uncalibrated units; taken as 1/sr")
        return {"calibrated": False, "factor": factor, "why": why}
    return {"calibrated": True, "factor": 1.0, "why": "the values are taken as BRDF in 1/sr"}


def visual_verdict(m: Measurements, r, scene: Scene | None = None, seed: int = 0, noise=None,
                   floor: dict | None = None) -> Visual | None:
    """The visual verdict of fit ``r`` on ``m`` within ``scene`` (the whole hemisphere by default), with the noise
    floor of :func:`noise_sigma_of` (``noise``: a NoiseModel to use instead of ``r``'s own, e.g. the best
    candidate's; ``floor``: a noise floor already judged, e.g. the best candidate's, so that every candidate meets
    the same bar). None when no direction lies in the scene or the fit has no finite parameters."""
    if not all(math.isfinite(v) for v in r.params.values()):
        return None
    scene = scene or Scene.everything()
    prediction = np.asarray(r.predict(m))
    labels = tuple(r.channels) if r.channels else ("",)
    chan = r.channel_index(m)
    index, geometry = directions(m)
    n_dir, n_chan = len(geometry), len(labels)
    scale = scale_of(m, r)
    cos_i = m.cos_theta_i
    to_brdf = 1.0 if m.quantity == "brdf" else 1.0 / cos_i
    measured = _matrix(m.value * to_brdf * scale["factor"], index, chan, n_dir, n_chan)
    fitted_values = prediction * (1.0 if r.quantity == "brdf" else 1.0 / cos_i) * scale["factor"]
    fitted = _matrix(fitted_values, index, chan, n_dir, n_chan)
    complete = np.all(np.isfinite(measured), axis=1) & np.all(np.isfinite(fitted), axis=1)
    geometry_c = geometry[complete]
    w = np.zeros(n_dir)
    w[complete] = solid_angle_weights(geometry_c, scene)
    if not np.any(w > 0):
        return None
    cos_dir = np.zeros(n_dir)
    cos_dir[index] = cos_i
    keep = w > 0
    cos_k = cos_dir[keep]
    fit_ictcp = radiance_ictcp(fitted[keep], labels, cos_k)
    de = np.zeros(n_dir)
    measured_ictcp = radiance_ictcp(measured[keep], labels, cos_k)
    de[keep] = delta_e_itp(measured_ictcp, fit_ictcp)
    masks = region_masks(geometry[keep])
    if floor is None:
        sigma, sigma_source = noise_sigma_of(m, r, prediction, noise)
    if floor is None and sigma is None:
        floor = {"p50": 0.0, "p95": 0.0, "p95_median": 0.0, "copies": 0, "sigma": sigma_source, "regions": {}}
    elif floor is None:
        floor = noise_floor(fitted[keep], fit_ictcp, _matrix(np.asarray(sigma) * to_brdf * scale["factor"], index,
                                                                chan, n_dir, n_chan)[keep], labels, cos_k, w[keep],
                            sigma_source, masks, seed)
    stats = statistics(de[keep], w[keep])
    # the references through every complete direction (those the scene leaves out are neighbours too)
    refs = references(measured[complete], geometry_c)
    judged = keep[complete]
    resolution = resolution_floor({k: v[judged] for k, v in refs.items()}, measured_ictcp, labels, cos_k, w[keep],
                                  masks)
    reference_values = np.full_like(measured, np.nan)
    reference_values[complete] = _combined(refs, geometry_c, resolution) / scale["factor"]
    regions = judge_regions(de[keep], w[keep], masks, floor, resolution)
    kind = colour_kind(labels) if len(labels) > 1 else None
    colour = {"spectral": f"spectral ({n_chan} channels; CIE 1931 2 deg observer, D65)",
              "rgb": "linear sRGB (D65)"}.get(kind, "grey (D65 chromaticity)" if n_chan == 1 else
                                             f"each of {n_chan} channels as a grey; the largest ΔE")
    domain = scene.to_json()
    return Visual(stats, floor, all(v["adequate"] for v in regions.values()), colour, scale, domain,
                  _where(regions), int(keep.sum()), int((~complete).sum()), geometry, de, w,
                  resolution_floor=resolution, regions=regions, reference=reference_values)


def noise_sigma_of(m: Measurements, r, f: np.ndarray, noise=None) -> tuple[np.ndarray | None, str]:
    """The noise at fit ``r``'s predictions ``f`` on ``m``, in ``m``'s units, and where it comes from (None: no
    estimate to trust, and the verdict is against one JND alone).

    The file's sigma when it has one. Otherwise the estimates that can be trusted, the smaller of them at each
    sample (each can only err upwards): a model-free one from neighbouring samples of a scan
    (brdffit._fit._noise.neighbour_noise; high where the scan is coarse for the lobe's curvature), and the
    noise model of a fit that describes the data (``noise``, else ``r``'s own). A fit that does not describe
    the data counts its misfit as noise: its noise model would hide the misfit it should reveal."""
    if m.sigma is not None:
        return m.sigma, "the file's sigma"
    from .._fit._noise import floor_scale, neighbour_noise

    s = floor_scale(m, r.quantity)
    index = m.channel_codes[1] if m.channels else np.zeros(len(m), dtype=np.int32)
    sigma, sources = None, []
    scan = neighbour_noise(m, r.quantity)
    if scan is not None:
        sigma = scan.sigma(f, s, index)
        sources.append("neighbouring samples' differences")
    own = noise if noise is not None else (r.noise if r.adequate else None)
    if own is not None:
        model_sigma = own.sigma(f, s, r.channel_index(m))
        sigma = model_sigma if sigma is None else np.minimum(sigma, model_sigma)
        sources.append("the noise model of " + ("this fit" if own is r.noise else "the best candidate's fit"))
    if sigma is None:
        return None, ("not estimated: the samples are not scans (too far apart to compare neighbours), and the fit "
                      "does not describe the data (its residuals hold its misfit); judged against one JND")
    return m.sigma_from(sigma, r.quantity), (" and ".join(sources) if len(sources) == 1 else
                                             "the smaller at each sample of " + " and ".join(sources))
