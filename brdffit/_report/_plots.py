"""Figures in one style: the seed's polar plot in the plane of incidence, Cartesian curves."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .._data._measurements import ANGLE_TOLERANCE, unique_rows  # noqa: E402
from .._models._model import Model  # noqa: E402
from .._models._names import model  # noqa: E402
from .._terms._geometry import Geometry  # noqa: E402
from ._spheres import sphere_image, sphere_rgb  # noqa: E402

STYLE = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9, "legend.fontsize": 8}
COLOURS = {"phong": "tab:orange", "blinn-phong": "tab:green", "torrance-sparrow": "tab:purple", "blinn": "tab:blue"}


PANELS_PER_ROW = 5


def in_plane_geometry(theta_i: float, signed_theta_o: np.ndarray) -> Geometry:
    """Light at (theta_i, 0); viewing angle > 0 on the mirror side (phi_o = 180), < 0 towards the light."""
    signed_theta_o = np.asarray(signed_theta_o, dtype=float)
    phi_o = np.where(signed_theta_o >= 0, 180.0, 0.0)
    return Geometry.from_degrees(theta_i, 0.0, np.abs(signed_theta_o), phi_o)


def _polar_axes(ax, theta_i: float, title: str):
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)
    ax.set_thetamin(-90)
    ax.set_thetamax(90)
    ax.set_title(title)
    ax.annotate("", xy=(0, 0), xytext=(math.radians(-theta_i), ax.get_rmax() * 0.95),
                arrowprops=dict(arrowstyle="->", color="0.4"))


def polar_in_plane(ax, curves: Mapping[str, tuple[Model, Mapping[str, float]]], theta_i: float,
                   data: tuple[np.ndarray, np.ndarray] | None = None, title: str = "",
                   colours: Mapping[str, object] | None = None, legend: bool = True):
    """The seed's figure: intensity against viewing direction in the plane of incidence, normal up.

    ``colours`` (label -> colour) overrides the model's colour per curve; ``legend``: drawn beside the axes."""
    v = np.linspace(-85.0, 85.0, 681)  # the measured range of the in-plane pattern
    geom = in_plane_geometry(theta_i, v)
    rmax = 0.0
    for label, (m, p) in curves.items():
        r = np.asarray(m.intensity(p, geom))
        rmax = max(rmax, float(r.max()))
        ax.plot(np.radians(v), r, label=label, color=(colours or {}).get(label, COLOURS.get(m.name)))
    if data is not None:
        ax.plot(np.radians(data[0]), data[1], ".", ms=2.5, color="k", label="data")
        rmax = max(rmax, float(np.max(data[1])))
    ax.set_rmax(rmax * 1.05)
    ax.set_rticks(np.round(np.linspace(0, rmax, 4)[1:], 3))  # few radial labels: they sit along the horizon
    ax.plot([math.radians(theta_i)] * 2, [0, rmax * 1.05], ":", color="0.5", lw=0.8)
    _polar_axes(ax, theta_i, title or f"incidence {theta_i:g}°")
    if legend:
        ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5))


def save(fig, path: str | Path, formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Save a figure as PNG and SVG beside each other (atomically: temp name, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for fmt in formats:
        final = path.with_suffix("." + fmt)
        tmp = final.with_name("." + final.name + ".tmp")
        fig.savefig(tmp, format=fmt, bbox_inches="tight")
        tmp.replace(final)
        written.append(final)
    plt.close(fig)
    return written


def seed_comparison(path: str | Path, material_name: str = "mgo", angles: Sequence[float] = (30.0, 70.0)) -> list[Path]:
    """Blinn's comparison: the four presets for one material card at 30 and 70 degrees incidence.

    The Phong-type lobes (no F, no 1/(N.E)) are scaled so that their peak
    matches blinn's at the first angle; at 70 degrees the facet models are
    brighter and their peak moves off H, as in the seed's second figure.
    """
    from .._data._materials import material

    card = material(material_name)
    curves = {}
    ref = model("blinn")
    mirror = in_plane_geometry(angles[0], np.array([angles[0]]))
    peak = float(ref.intensity(card.params("blinn"), mirror)[0]) - card.kd / math.pi * math.cos(math.radians(angles[0]))
    for name in ("phong", "blinn-phong", "torrance-sparrow", "blinn"):
        p = card.params(name)
        if not model(name).lobes[0].distribution.facet:
            p = dict(p, ks=peak)
        curves[name] = (model(name), p)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(angles), subplot_kw={"projection": "polar"}, figsize=(5 * len(angles), 3.6))
        for ax, theta_i in zip(np.atleast_1d(axes), angles):
            polar_in_plane(ax, curves, theta_i, title=f"{card.name}: incidence {theta_i:g}°")
        fig.suptitle("Phong-type vs facet models in the plane of incidence (intensity, normal up)")
        return save(fig, path)


def fit_polar(m, results, path, max_panels: int = 4) -> list[Path] | None:
    """The seed's polar figure for measured data: intensity in the plane of incidence, data and each fitted
    model (each channel for a joint fit), one panel per incidence angle (at most ``max_panels``, spread
    over the measured ones). None when the data have no in-plane samples."""
    plane = m.in_plane()
    angles = m.scanned_incidences()
    if len(angles) == 0:
        return None
    angles = angles[np.unique(np.linspace(0, len(angles) - 1, min(max_panels, len(angles))).round().astype(int))]
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(angles), subplot_kw={"projection": "polar"}, figsize=(4.6 * len(angles), 3.6),
                                 squeeze=False)
        for ax, ti in zip(axes[0], angles):
            at = plane.at_incidence(ti)
            curves, colours = {}, {}
            for r in results:
                mod = model(r.components or r.model)
                for label, _, p, colour in _channel_sets(at, r):
                    name = r.model + (f" {label}" if label else "")
                    curves[name] = (mod, p)
                    if colour is not None:
                        colours[name] = colour
            polar_in_plane(ax, curves, float(ti), data=(at.signed_theta_o, at.intensity), colours=colours,
                           title=f"θi = {ti:.4g}° (intensity)", legend=ax is axes[0][-1])
        return save(fig, path)


def _predict(model: Model, params: Mapping[str, float], geom: Geometry, quantity: str) -> np.ndarray:
    return np.asarray(model.evaluate(params, geom, quantity))


def channel_colours(labels: Sequence[str]) -> dict[str, object]:
    """A line colour per channel: its own colour for R, G, B and wavelengths, else matplotlib's cycle."""
    from .._data._colour import colour_kind, encode_srgb, to_linear_srgb

    kind = colour_kind(labels)
    if kind is None:
        return {c: f"C{i}" for i, c in enumerate(labels)}
    out = {}
    for i, c in enumerate(labels):
        if kind == "rgb":
            out[c] = {"R": "tab:red", "G": "tab:green", "B": "tab:blue"}[str(c).upper()]
        else:  # a monochromatic line's hue: that channel alone, scaled into the gamut, at a visible brightness
            rgb = to_linear_srgb(np.eye(len(labels))[i] * 50.0, labels)
            rgb = np.clip(rgb - min(rgb.min(), 0.0), 0, None)
            out[c] = tuple(encode_srgb(0.8 * rgb / max(rgb.max(), 1e-12)))
    return out


MAX_CHANNELS_DRAWN = 5  # a spectral file's curves at this many wavelengths, spread over its range (legends stay legible)


def _channel_sets(m, r):
    """(label, that channel's samples, its parameters, line colour) for each channel drawn (at most
    MAX_CHANNELS_DRAWN, spread over the channels); one entry for a plain fit."""
    if not r.channels:
        return [(None, m, r.params, None)]
    colours = channel_colours(r.channels)
    pick = np.unique(np.linspace(0, len(r.channels) - 1, min(MAX_CHANNELS_DRAWN, len(r.channels))).round().astype(int))
    drawn = [r.channels[i] for i in pick]
    return [(c, m.select(m.channel == c), r.channel_params(c), colours[c]) for c in drawn]


def fit_curves(m, results, path, samples=None, sample_names=(), n_draws: int = 200) -> list[Path]:
    """Data and fitted models against viewing angle in the plane of incidence, one panel per incidence angle.

    ``results`` is a list of FitResult; with ``samples`` (posterior draws of the first result)
    a 95 % posterior predictive band of the mean is drawn around it.
    """
    plane = m.in_plane()
    angles = m.scanned_incidences()
    if len(angles) == 0:
        return predicted_vs_measured(m, results, path)
    q = results[0].quantity
    with plt.rc_context(STYLE):
        cols = min(len(angles), PANELS_PER_ROW)  # rows of at most five: a file of 13 incidences was 4 000 px wide
        rows = -(-len(angles) // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.2 * rows), squeeze=False, sharey=True,
                                 layout="constrained")
        for ax in axes.flat[len(angles):]:
            ax.set_visible(False)
        v = np.linspace(-85, 85, 341)
        styles = ["-", "--", "-.", ":"]
        for ax, ti in zip(axes.flat, angles):
            at = plane.at_incidence(ti)
            geom = in_plane_geometry(ti, v)
            for label, part, _, colour in _channel_sets(at, results[0]):
                ax.semilogy(part.signed_theta_o, part.values_of(q), ".", ms=3, color=colour or "k",
                            label="data" + (f" {label}" if label else ""))
            for j, r in enumerate(results):
                mod = model(r.components or r.model)
                for label, _, p, colour in _channel_sets(at, r):
                    ax.semilogy(v, _predict(mod, p, geom, q), styles[j % 4] if label else "-",
                                color=colour or COLOURS.get(mod.name), label=r.model + (f" {label}" if label else ""))
            if samples is not None and not results[0].channels:  # per channel, bands would hide the data
                mod = model(results[0].components or results[0].model)
                rng = np.random.default_rng(0)
                draws = samples[rng.choice(len(samples), size=min(n_draws, len(samples)), replace=False)]
                fixed = {k: e.value for k, e in results[0].estimates.items() if e.fixed}
                curves = [_predict(mod, {**fixed, **{k: d[i] for i, k in enumerate(sample_names) if k != "noise"}},
                                   geom, q) for d in draws]
                lo, hi = np.percentile(curves, [2.5, 97.5], axis=0)
                ax.fill_between(v, lo, hi, color="tab:blue", alpha=0.3, lw=0, label="95 % posterior band")
            ax.axvline(ti, ls=":", color="0.5", lw=0.8)
            ax.set_title(f"θi = {ti:g}°")
            ax.set_xlabel("viewing angle θo (°, + mirror side)")
        for row in axes:
            row[0].set_ylabel(q + (" (1/sr)" if q == "brdf" else ""))
        axes.flat[len(angles) - 1].legend()
        return save(fig, path)


def predicted_vs_measured(m, results, path) -> list[Path]:
    q = results[0].quantity
    y = m.values_of(q)
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(4, 4))
        for r in results:
            ax.loglog(y, r.predict(m), ".", ms=2, label=r.model, color=COLOURS.get(r.model))
        lim = [max(y.min(), 1e-6), y.max()]
        ax.plot(lim, lim, "k--", lw=0.8)
        ax.set_xlabel("measured")
        ax.set_ylabel("model")
        ax.legend()
        return save(fig, path)


def residual_map(m, result, path) -> list[Path]:
    """Residuals over (theta_i, theta_o): where in the domain the model misses. In standard errors of the
    noise when the fit knows it (sigma, or its noise model), else relative; averaged over channels."""
    y = m.values_of(result.quantity)
    f = result.predict(m)
    if result.noise is not None:
        from .._fit._noise import noise_sigma

        z, label = (y - f) / m.replace(sigma=noise_sigma(m, result)).sigma_of(result.quantity), "(data - model) / σ"
    elif m.sigma is not None and result.residual == "absolute":
        z, label = (y - f) / m.sigma_of(result.quantity), "(data - model) / σ"
    else:
        z, label = (y - f) / np.where(y > 0, y, 1.0), "(data - model) / data"
    key = np.stack([m.theta_i, m.phi_i, m.theta_o, m.phi_o], axis=1)
    geometries, inverse = unique_rows(key)
    mean_z = np.bincount(inverse, z) / np.bincount(inverse)
    lim = float(np.percentile(np.abs(mean_z), 98)) or 1.0
    colour = dict(c=mean_z, cmap="RdBu_r", vmin=-lim, vmax=lim)
    label += " (channel mean)" if m.channel is not None else ""
    with plt.rc_context(STYLE):
        if len(m.incidence_angles) == 1:  # one incidence: over the viewing hemisphere, the mirror at 180 degrees
            fig, ax = plt.subplots(figsize=(4.6, 3.8), subplot_kw={"projection": "polar"})
            sc = ax.scatter(np.radians(geometries[:, 3] - geometries[:, 1]), geometries[:, 2], s=2, **colour)
            ax.set_rmax(90)
            ax.set_title(f"{result.model}: residuals, θi = {m.incidence_angles[0]:.4g}° (radius θo)")
        else:
            fig, ax = plt.subplots(figsize=(4.4, 3.6))
            sc = ax.scatter(geometries[:, 0], geometries[:, 2], s=8, **colour)
            ax.set_xlabel("θi (°)")
            ax.set_ylabel("θo (°)")
            ax.set_title(f"{result.model}: residuals")
        fig.colorbar(sc, ax=ax, label=label)
        return save(fig, path)


def trace_plot(chain: np.ndarray, names, path) -> list[Path]:
    """Walkers' traces (sampling space, after burn-in and thinning), one row per parameter."""
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.4 * len(names)), sharex=True, squeeze=False)
        for i, (ax, k) in enumerate(zip(axes[:, 0], names)):
            ax.plot(chain[:, :, i], color="k", alpha=0.15, lw=0.5)
            ax.set_ylabel(k)
        axes[-1, 0].set_xlabel("draw (thinned)")
        return save(fig, path)


def corner_plot(samples: np.ndarray, names, path, truths=None) -> list[Path]:
    import corner

    with plt.rc_context(STYLE):
        fig = corner.corner(samples, labels=list(names), quantiles=[0.025, 0.5, 0.975], show_titles=True,
                            title_fmt=".4g", truths=truths)
        return save(fig, path)


def residuals_by_incidence(m, results, path) -> list[Path]:
    """Relative residuals against the signed viewing angle, one panel per incidence angle, every model."""
    plane = m.in_plane()
    angles = m.scanned_incidences()
    q = results[0].quantity
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, max(len(angles), 1), figsize=(3.6 * max(len(angles), 1), 3.0), squeeze=False,
                                 sharey=True)
        for ax, ti in zip(axes[0], angles):
            part = plane.at_incidence(ti)
            y = part.values_of(q)
            order = np.argsort(part.signed_theta_o)
            for r in results:
                rel = (y - r.predict(part)) / np.where(y > 0, y, 1.0)
                ax.plot(part.signed_theta_o[order], rel[order], lw=1, label=r.model, color=COLOURS.get(r.model))
            ax.axhline(0, color="k", lw=0.6)
            ax.axvline(ti, ls=":", color="0.5", lw=0.8)
            ax.set_title(f"θi = {ti:g}°")
            ax.set_xlabel("θo (°, + mirror side)")
        axes[0][0].set_ylabel("(data - model) / data")
        axes[0][-1].legend()
        return save(fig, path)


def render_spheres(results, path, angles: Sequence[float] = (0.0, 80.0)) -> list[Path]:
    """Spheres of each fitted material lit perpendicularly and tangentially (Blinn's metal vs ceramic figure).

    Fits with R, G, B or spectral channels are rendered in colour, the others in grey."""
    from .._data._colour import colour_kind

    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(angles), len(results), figsize=(2.4 * len(results), 2.4 * len(angles)),
                                 squeeze=False)
        for j, (label, r) in enumerate(results.items()):
            mod = model(r.components or r.model)
            for i, ang in enumerate(angles):
                ax = axes[i][j]
                if r.channels and colour_kind(r.channels):
                    ax.imshow(sphere_rgb(r, ang))
                else:
                    img = sphere_image(mod, r.channel_params(r.channels[0]) if r.channels else r.params, ang)
                    scale = np.percentile(img[img > 0], 99.5) if np.any(img > 0) else 1.0
                    ax.imshow(np.clip(img / scale, 0, 1) ** (1 / 2.2), cmap="gray", vmin=0, vmax=1)
                ax.set_xticks([])
                ax.set_yticks([])
                ax.grid(False)
                ax.set_title(f"{label}, light {ang:g}° from view", fontsize=8)
        return save(fig, path)


def hemisphere_map(m, path, bins: int = 4) -> list[Path]:
    """The data themselves over the viewing hemisphere: one polar panel per incidence angle (or range of them
    for scattered data), angle = phi_o - phi_i (the mirror direction at 180 degrees), radius = theta_o,
    colour = log10 of the value."""
    angles = m.incidence_angles
    if len(angles) <= 8:
        groups = [(f"θi = {t:.4g}°", np.abs(m.theta_i - t) <= ANGLE_TOLERANCE) for t in angles]
    else:
        edges = np.quantile(m.theta_i, np.linspace(0, 1, bins + 1))
        groups = [(f"θi {lo:.0f}–{hi:.0f}°", (m.theta_i >= lo) & ((m.theta_i < hi) | (i == bins - 1)))
                  for i, (lo, hi) in enumerate(zip(edges[:-1], edges[1:]))]
    q = m.quantity
    y = m.values_of(q)
    positive = y[y > 0]
    lo, hi = (np.log10(np.percentile(positive, [1, 99.5])) if positive.size else (0.0, 1.0))
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(groups), figsize=(3.0 * len(groups), 3.3), squeeze=False,
                                 subplot_kw={"projection": "polar"})
        for ax, (title, sel) in zip(axes[0], groups):
            rel = np.radians(np.mod(m.phi_o[sel] - m.phi_i[sel], 360.0))
            with np.errstate(divide="ignore"):
                c = np.log10(np.where(y[sel] > 0, y[sel], np.nan))
            sc = ax.scatter(rel, m.theta_o[sel], c=c, s=4, cmap="magma", vmin=lo, vmax=hi)
            ax.set_rmax(90)
            ax.set_rticks([30, 60, 90])
            ax.set_rlabel_position(112)
            ax.set_title(title)
        fig.colorbar(sc, ax=axes[0].tolist(), shrink=0.8, label=f"log10 {q}")
        fig.suptitle("data over the viewing hemisphere (angle φo − φi, radius θo; mirror at 180°)", fontsize=9)
        return save(fig, path)


def channel_parameters(r, path) -> list[Path]:
    """Each per-channel parameter against its channel (wavelength when spectral), with 95 % intervals."""
    from .._data._channels import base_name, channel_of
    from .._data._colour import colour_kind

    bases = list(dict.fromkeys(base_name(k) for k in r.params if channel_of(k) is not None))
    spectral = colour_kind(r.channels) == "spectral"
    x = np.array([float(c) for c in r.channels]) if spectral else np.arange(len(r.channels))
    colours = channel_colours(r.channels)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(bases), figsize=(3.2 * len(bases), 2.8), squeeze=False)
        for ax, b in zip(axes[0], bases):
            est = [r.estimates[f"{b}[{c}]"] for c in r.channels]
            v = np.array([e.value for e in est])
            err = np.array([[e.value - e.ci95[0], e.ci95[1] - e.value] if e.ci95 else [np.nan, np.nan] for e in est]).T
            ax.plot(x, v, "-", color="0.6", lw=0.8)
            for i, c in enumerate(r.channels):
                ax.errorbar(x[i], v[i], yerr=err[:, i:i + 1], fmt="o", ms=4, color=colours[c], capsize=2)
            ax.set_title(b)
            if spectral:
                ax.set_xlabel("wavelength (nm)")
            else:
                ax.set_xticks(x, list(r.channels))
        return save(fig, path)


def swatches(rows: Sequence[tuple[str, Sequence[tuple[str, str]]]], path) -> list[Path]:
    """Colour swatches: rows of (title, [(label, '#rrggbb'), ...])."""
    width = max(len(items) for _, items in rows)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(len(rows), 1, figsize=(1.5 * width + 1.0, 1.3 * len(rows)), squeeze=False)
        for ax, (title, items) in zip(axes[:, 0], rows):
            for i, (label, colour) in enumerate(items):
                ax.add_patch(plt.Rectangle((i, 0), 0.9, 1, color=colour))
                ax.text(i + 0.45, -0.15, f"{label}\n{colour}", ha="center", va="top", fontsize=7)
            ax.set_xlim(-0.1, width)
            ax.set_ylim(-0.7, 1.05)
            ax.set_axis_off()
            ax.set_title(title, loc="left", fontsize=8)
        return save(fig, path)
