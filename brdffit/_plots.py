"""Figures in one style: the seed's polar plot in the plane of incidence, Cartesian curves."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ._geometry import Geometry  # noqa: E402
from ._models import Model, model  # noqa: E402

STYLE = {"figure.dpi": 110, "axes.grid": True, "grid.alpha": 0.3, "font.size": 9, "legend.fontsize": 8}
COLOURS = {"phong": "tab:orange", "blinn-phong": "tab:green", "torrance-sparrow": "tab:purple", "blinn": "tab:blue"}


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
                   data: tuple[np.ndarray, np.ndarray] | None = None, title: str = ""):
    """The seed's figure: intensity against viewing direction in the plane of incidence, normal up."""
    v = np.linspace(-85.0, 85.0, 681)  # the measured range of the in-plane pattern
    geom = in_plane_geometry(theta_i, v)
    rmax = 0.0
    for label, (m, p) in curves.items():
        r = np.asarray(m.intensity(p, geom))
        rmax = max(rmax, float(r.max()))
        ax.plot(np.radians(v), r, label=label, color=COLOURS.get(m.name))
    if data is not None:
        ax.plot(np.radians(data[0]), data[1], ".", ms=2.5, color="k", label="data")
        rmax = max(rmax, float(np.max(data[1])))
    ax.set_rmax(rmax * 1.05)
    ax.plot([math.radians(theta_i)] * 2, [0, rmax * 1.05], ":", color="0.5", lw=0.8)
    _polar_axes(ax, theta_i, title or f"incidence {theta_i:g}°")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.15))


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
    from ._materials import material

    card = material(material_name)
    curves = {}
    ref = model("blinn")
    mirror = in_plane_geometry(angles[0], np.array([angles[0]]))
    peak = float(ref.intensity(card.params("blinn"), mirror)[0]) - card.kd / math.pi * math.cos(math.radians(angles[0]))
    for name in ("phong", "blinn-phong", "torrance-sparrow", "blinn"):
        p = card.params(name)
        if not model(name).lobe.facet:
            p = dict(p, ks=peak)
        curves[name] = (model(name), p)
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(1, len(angles), subplot_kw={"projection": "polar"}, figsize=(5 * len(angles), 3.6))
        for ax, theta_i in zip(np.atleast_1d(axes), angles):
            polar_in_plane(ax, curves, theta_i, title=f"{card.name}: incidence {theta_i:g}°")
        fig.suptitle("Phong-type vs facet models in the plane of incidence (intensity, normal up)")
        return save(fig, path)
