"""explorer.html: one offline page where one incidence control drives linked views of data, fits and residuals.

The page embeds plotly.js and its data (no request leaves the file, no server, no kernel). Views, for the
incidence chosen with ``<input type="range" id="incidence">`` (and the channel, for colour and spectral data):
the measured samples over the outgoing hemisphere in 3-D with each fit's lobe as a surface; the in-plane (or
nearest-plane) curve of data and fits, with a band of posterior draws for MCMC fits; the residuals over the
hemisphere in units of the noise; and the ΔE_ITP map of the visual verdict. Every fit can be toggled; log/linear
and ×cosθ toggles; a perceptual colour map (cividis). Dense files are decimated (the 3-D view to
3000 samples per incidence and channel, the maps and curves to 6000), and say so.
"""

from __future__ import annotations

import base64
import html
import json
from importlib import resources
from pathlib import Path

import numpy as np

from .._data._io import write_atomic
from .._fit._results import evaluate_brdf, json_default
from .._judge._visual import incidence_keys
from .._models._names import model as make_model
from .._terms._geometry import Geometry

MAX_POINTS_3D = 3000  # per incidence and channel in the 3-D view
MAX_POINTS_MAP = 6000  # per incidence and channel in the maps and the curve (pgII's 127 039 directions: 12 -> 6 MB)
MAX_CHANNELS = 8  # channels with a surface; the others show data and curves only
GRID_THETA, GRID_PHI = 18, 36
MAX_DRAWS = 64


def _round(a, digits: int = 5) -> list:
    """A flat list of ``digits`` significant figures, None where not finite (JSON has no NaN)."""
    return [float(f"{v:.{digits}g}") if np.isfinite(v) else None for v in np.asarray(a, dtype=float).ravel()]


def _noise(m, r):
    from .._judge._visual import noise_sigma_of

    if m.sigma is not None:
        return m.sigma
    sigma, _ = noise_sigma_of(m, r, np.asarray(r.predict(m)))
    return sigma


def _evaluate(r, label, theta_i, phi_rel, theta_o):
    mod = make_model(r.components or r.model)
    params = {k: np.asarray(v, dtype=float) for k, v in (r.channel_params(label) if r.channels else r.params).items()}
    g = Geometry.from_degrees(theta_i, np.zeros_like(theta_i), theta_o, phi_rel)
    return np.asarray(evaluate_brdf(mod, params, g))


def _draw_curves(r, label, theta_i, signed) -> list | None:
    """The 5-95 % band of the in-plane curve over posterior draws (single-channel MCMC fits)."""
    post = r.posterior
    if post is None or r.channels:
        return None
    names = list(post.sample_names)
    rng = np.random.default_rng(0)
    rows = post.samples[rng.choice(len(post.samples), min(MAX_DRAWS, len(post.samples)), replace=False)]
    mod = make_model(r.components or r.model)
    phi = np.where(signed >= 0, 180.0, 0.0)
    g = Geometry.from_degrees(np.full_like(signed, theta_i), np.zeros_like(signed), np.abs(signed), phi)
    curves = []
    for row in rows:
        params = dict(r.params)
        params.update({k: float(v) for k, v in zip(names, row) if k in params})
        curves.append(np.asarray(evaluate_brdf(mod, {k: np.asarray(v) for k, v in params.items()}, g)))
    lo, hi = np.quantile(np.array(curves), [0.05, 0.95], axis=0)
    return [_round(lo), _round(hi)]


def explorer_data(m, results) -> dict:
    """The explorer's data: per incidence and channel, the samples, each fit's values, residuals and ΔE."""
    labels = list(m.channels) or [""]
    chan = m.channel_codes[1] if m.channels else np.zeros(len(m), dtype=np.int32)
    key = np.round(np.stack([m.theta_i, m.phi_i, m.theta_o, m.phi_o], axis=1), 4)
    groups = incidence_keys(key)
    fits = [(r.model if r.model not in [x.model for x in results[:i]] else f"{r.model} ({i})", r)
            for i, r in enumerate(results)]
    predictions = {name: np.asarray(r.predict(m)) * (1.0 if r.quantity == "brdf" else 1.0 / m.cos_theta_i)
                   for name, r in fits}
    sigma = _noise(m, results[0])
    sigma_brdf = None if sigma is None else sigma * (1.0 if m.quantity == "brdf" else 1.0 / m.cos_theta_i)
    y = m.brdf
    surface_channels = labels if len(labels) <= MAX_CHANNELS else [labels[i] for i in np.linspace(
        0, len(labels) - 1, MAX_CHANNELS).round().astype(int)]
    rng = np.random.default_rng(0)
    incidences, decimated = [], False
    grid_t = np.linspace(0.0, 85.0, GRID_THETA)
    grid_p = np.linspace(0.0, 360.0, GRID_PHI)
    gt, gp = np.meshgrid(grid_t, grid_p, indexing="ij")
    for g in np.unique(groups):
        in_group = groups == g
        ti = float(np.median(m.theta_i[in_group]))
        entry = {"label": f"{ti:.3g}°", "theta_i": ti, "channels": {}}
        for c, label in enumerate(labels):
            sel = np.flatnonzero(in_group & (chan == c))
            if not sel.size:
                continue
            if sel.size > MAX_POINTS_MAP:  # every view of a dense file from one reproducible subset
                sel = np.sort(rng.choice(sel, MAX_POINTS_MAP, replace=False))
                decimated = True
            phi_rel = np.mod(m.phi_o[sel] - m.phi_i[sel], 360.0)
            shown = sel if sel.size <= MAX_POINTS_3D else np.sort(rng.choice(sel, MAX_POINTS_3D, replace=False))
            decimated |= shown.size < sel.size
            signed = np.where(np.abs(np.mod(phi_rel, 360.0) - 180.0) <= 90.0, m.theta_o[sel], -m.theta_o[sel])
            near_plane = np.abs(np.sin(np.radians(phi_rel))) <= np.sin(np.radians(7.5))
            order = np.argsort(signed[near_plane])
            curve_x = np.linspace(-85.0, 85.0, 171)
            one = {"theta_o": _round(m.theta_o[sel], 4), "phi": _round(phi_rel, 4), "y": _round(y[sel]),
                   "cos_o": _round(m.cos_theta_o[sel], 4), "shown": (np.searchsorted(sel, shown)).tolist(),
                   "fits": {name: _round(p[sel]) for name, p in predictions.items()},
                   "z": {name: (None if sigma_brdf is None else _round((y[sel] - p[sel]) / sigma_brdf[sel], 3))
                         for name, p in predictions.items()},
                   "plane": {"x": _round(signed[near_plane][order], 4), "y": _round(y[sel][near_plane][order])},
                   "curves": {}, "bands": {}, "surfaces": {}}
            for name, r in fits:
                curve_phi = np.where(curve_x >= 0, 180.0, 0.0)
                one["curves"][name] = {"x": _round(curve_x, 4), "y": _round(
                    _evaluate(r, label or None, np.full_like(curve_x, ti), curve_phi, np.abs(curve_x)))}
                band = _draw_curves(r, label, ti, curve_x)
                if band is not None:
                    one["bands"][name] = band
                if label in surface_channels:
                    f = _evaluate(r, label or None, np.full(gt.size, ti), gp.ravel(), gt.ravel()).reshape(gt.shape)
                    one["surfaces"][name] = _round(f, 4)
            entry["channels"][label] = one
        incidences.append(entry)
    visual = {}
    for name, r in fits:
        if r.visual is not None:
            v = r.visual
            vg = incidence_keys(v.geometry)
            per_incidence = []
            for g in np.unique(vg):
                k = np.flatnonzero((vg == g) & (v.weight > 0))
                if k.size > MAX_POINTS_MAP:
                    k = np.sort(rng.choice(k, MAX_POINTS_MAP, replace=False))
                per_incidence.append({"theta_o": _round(v.geometry[k, 2], 4),
                                      "phi": _round(np.mod(v.geometry[k, 3] - v.geometry[k, 1], 360.0), 4),
                                      "de": _round(v.per_direction[k], 3)})
            visual[name] = {"threshold": v.threshold, "p95": v.delta_e["p95"], "per_incidence": per_incidence}
    rows = [{"model": name, "adequate": r.adequate, "unexplained": r.unexplained, "aic": r.aic, "bic": r.bic,
             "p95": None if r.visual is None else r.visual.delta_e["p95"],
             "visually_adequate": None if r.visual is None else r.visual.adequate} for name, r in fits]
    about = "; ".join(f"{k}: {v}" for k, v in (m.metadata or {}).items()
                      if k in ("lab_name", "lab_operator", "system_name", "material", "instrument", "sample", "measured_at"))
    return {"source": Path(m.source).name, "about": about, "channels": labels, "surface_channels": surface_channels,
            "fits": [name for name, _ in fits], "incidences": incidences, "grid": {"theta": _round(grid_t, 4),
                                                                               "phi": _round(grid_p, 4)},
            "visual": visual, "table": rows, "decimated": bool(decimated), "max_points_3d": MAX_POINTS_3D,
            "max_points_map": MAX_POINTS_MAP,
            "noise": sigma is not None}


def _rendered_html(figures: dict[str, Path] | None) -> str:
    """The rendered verdicts' figures (PNG files), embedded: the measured and fitted spheres and the ΔE image."""
    if not figures:
        return ""
    parts = ["<h2>Rendered: the measured material beside the fit</h2>"]
    for name, png in figures.items():
        data = base64.b64encode(Path(png).read_bytes()).decode()
        parts.append(f"<figure class='rendered' data-fit='{html.escape(name)}'><img src='data:image/png;base64,{data}' "
                     f"alt='rendered verdict of {html.escape(name)}' style='max-width:100%'><figcaption>{html.escape(name)}"
                     ": measured (left), fitted (middle), ΔE_ITP per pixel (right), under a point light and a sky"
                     "</figcaption></figure>")
    return "<div id='rendered'>" + "".join(parts) + "</div>"


def write_explorer(m, results, path, rendered: dict[str, Path] | None = None) -> Path:
    """Write explorer.html for the fits ``results`` (one for ``fit``, the candidates for compare and select);
    ``rendered``: each fit's rendered-verdict figure (a PNG), shown below the views."""
    from plotly.offline import get_plotlyjs

    data = explorer_data(m, list(results))
    script = resources.files("brdffit._report").joinpath("explorer.js").read_text(encoding="utf-8")
    title = f"brdffit explorer: {html.escape(data['source'])}"
    page = (f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>"
            "<style>body{font-family:sans-serif;margin:1em;color:#222} .views{display:grid;"
            "grid-template-columns:1fr 1fr;gap:8px} .view{height:440px;border:1px solid #ddd} "
            "#controls label{margin-right:1.2em} table{border-collapse:collapse;font-size:90%} "
            "td,th{border:1px solid #ccc;padding:2px 6px}</style></head><body>"
            f"<h1>{title}</h1><div id='note'></div><div id='controls'></div><div id='table'></div>"
            "<div class='views'><div class='view' id='hemisphere'></div><div class='view' id='curve'></div>"
            "<div class='view' id='residuals'></div><div class='view' id='delta_e'></div></div>"
            f"{_rendered_html(rendered)}"
            f"<script>{get_plotlyjs()}</script>"
            f"<script>const DATA = {json.dumps(data, default=json_default, allow_nan=False)};</script>"
            f"<script>{script}</script></body></html>")
    return write_atomic(Path(path), page)
