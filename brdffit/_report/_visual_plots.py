"""Figures of the visual verdict: ΔE_ITP over the outgoing hemisphere, one panel per incidence."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._judge._visual import incidence_keys
from ._plots import save

MAX_PANELS = 8


def delta_e_map(visual, path: str | Path) -> list[Path]:
    """ΔE_ITP of every measured direction, in an azimuthal-equidistant view of the outgoing hemisphere
    (the radius is theta_o, the angle phi_o - phi_i; the mirror direction is marked), per incidence."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g, de, w = visual.geometry, visual.per_direction, visual.weight
    shown = w > 0
    if np.all(np.abs(np.sin(np.radians(g[shown, 3] - g[shown, 1]))) < 1e-3):
        return _in_plane(visual, path, plt)
    keys = incidence_keys(g)
    groups = [k for k in np.unique(keys[shown])]
    if len(groups) > MAX_PANELS:  # evenly spread over the incidences
        groups = [groups[i] for i in np.linspace(0, len(groups) - 1, MAX_PANELS).round().astype(int)]
    cols = min(4, len(groups))
    rows = math.ceil(len(groups) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols + 0.8, 3.2 * rows), squeeze=False)
    top = max(1.2 * float(np.quantile(de[shown], 0.95)), 2 * visual.threshold)  # brighter ones saturate
    scatter = None
    for ax, key in zip(axes.flat, groups):
        sel = shown & (keys == key)
        t, p = g[sel, 2], np.radians(g[sel, 3] - g[sel, 1])
        scatter = ax.scatter(t * np.cos(p), t * np.sin(p), c=de[sel], s=8 if sel.sum() < 3000 else 2, cmap="cividis",
                             vmin=0, vmax=top, linewidths=0)
        ti = float(np.median(g[sel, 0]))
        ax.plot([-ti], [0.0], marker="+", color="#d62728", markersize=10, mew=2)  # the mirror: phi_o - phi_i = 180
        ax.add_patch(plt.Circle((0, 0), 90, fill=False, color="0.6", lw=0.8))
        ax.set_xlim(-92, 92)
        ax.set_ylim(-92, 92)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"θi {ti:.3g}°", fontsize=9)
    for ax in list(axes.flat)[len(groups):]:
        ax.axis("off")
    if scatter is not None:
        bar = fig.colorbar(scatter, ax=axes, shrink=0.8)
        bar.set_label("ΔE_ITP (1 ≈ one just-noticeable difference)")
        bar.ax.axhline(visual.threshold, color="#d62728", lw=1.5)
    fig.suptitle(f"where the misfit shows: {_worst_words(visual)} (red line); + marks the mirror direction",
                 fontsize=10)
    return save(fig, path)


def _in_plane(visual, path, plt) -> list[Path]:
    """In-plane data: ΔE against the signed viewing angle (> 0 on the mirror side), one curve per incidence."""
    g, de, w = visual.geometry, visual.per_direction, visual.weight
    shown = w > 0
    fig, ax = plt.subplots(figsize=(7.5, 4))
    signed = np.where(np.cos(np.radians(g[:, 3] - g[:, 1])) < 0, g[:, 2], -g[:, 2])
    cmap = plt.get_cmap("cividis")
    incidences = np.unique(np.round(g[shown, 0], 2))
    for k, ti in enumerate(incidences):
        sel = shown & (np.abs(g[:, 0] - ti) < 0.01)
        order = np.argsort(signed[sel])
        ax.plot(signed[sel][order], de[sel][order], color=cmap(k / max(len(incidences) - 1, 1)), label=f"θi {ti:g}°")
        ax.axvline(ti, color=cmap(k / max(len(incidences) - 1, 1)), lw=0.6, ls=":")
    ax.axhline(visual.threshold, color="#d62728", lw=1.2, label=f"threshold {visual.threshold:.3g}")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("viewing angle θo (°; > 0 on the mirror side, dotted: the mirror direction)")
    ax.set_ylabel("ΔE_ITP")
    ax.set_title(f"where the misfit shows: {_worst_words(visual)}", fontsize=10)
    ax.legend(fontsize=8)
    return save(fig, path)


def _worst_words(visual) -> str:
    """The worst region's p95 against its bar (the verdict is by region; the overall p95 for a verdict without)."""
    if visual.worst is None:
        return f"p95 ΔE_ITP {visual.delta_e['p95']:.3g} against {visual.threshold:.3g}"
    region = visual.regions[visual.worst]
    return f"{visual.worst} p95 ΔE_ITP {region['p95']:.3g} against its bar {region['threshold']:.3g}"


def _display(image: np.ndarray, labels: tuple[str, ...], exposure: float) -> np.ndarray:
    from .._data._colour import encode_srgb, to_linear_srgb

    return np.clip(encode_srgb(to_linear_srgb(image, list(labels)) / exposure), 0.0, 1.0)


def rendered_figure(rendered, path: str | Path) -> list[Path]:
    """The rendered verdict: per scene, the measured sphere, the fitted sphere (one exposure for both: the
    measured sphere's brightest 0.5 % clip) and the ΔE_ITP image with its p95 over the sphere."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._data._colour import to_xyz

    rows = len(rendered.renders)
    fig, axes = plt.subplots(rows, 3, figsize=(10.5, 3.4 * rows), squeeze=False)
    top = max(max(float(np.nanpercentile(r.delta_e, 99)) for r in rendered.renders), 2.0)
    for ax_row, r in zip(axes, rendered.renders):
        y = to_xyz(r.measured, list(rendered.channels))[..., 1]
        exposure = float(np.percentile(y[y > 0], 99.5)) if np.any(y > 0) else 1.0
        for ax, image, title in zip(ax_row[:2], (r.measured, r.fitted), ("measured", "fitted")):
            ax.imshow(_display(image, rendered.channels, exposure), interpolation="nearest")
            ax.set_title(f"{title}, {r.scene}", fontsize=10)
        shown = ax_row[2].imshow(r.delta_e, cmap="cividis", vmin=0.0, vmax=top, interpolation="nearest")
        ax_row[2].set_title(f"ΔE_ITP: p95 {r.p95:.3g}, mean {r.mean:.3g}", fontsize=10)
        fig.colorbar(shown, ax=ax_row[2], fraction=0.046, pad=0.04, label="ΔE_ITP (1 ≈ one JND)")
        for ax in ax_row:
            ax.set_axis_off()
    fig.tight_layout()
    return save(fig, path)
