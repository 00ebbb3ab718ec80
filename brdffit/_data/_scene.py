"""A scene's angular domain: the incidence and view ranges a renderer will show, with weights.

A scene is a list of regions, each a range of theta_i (where the light comes from) and of theta_o (where it is
seen from), in degrees from the normal, with a weight. A direction pair in several regions takes the largest
weight; one in none has weight 0 and is left out of the fit and of the visual verdict. ``--max-theta T`` is
the scene of one region, theta_i and theta_o both within [0, T]. The file form (``--scene FILE.json``)::

    {"name": "product shot",
     "regions": [{"theta_i": [30, 60], "theta_o": [0, 40], "weight": 1.0},
                 {"theta_i": [0, 30], "theta_o": [0, 40], "weight": 0.25}]}

``name`` is optional; ``weight`` defaults to 1. Any other key is an error, so a misspelt one cannot silently
widen the domain.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Any

import numpy as np


class SceneError(ValueError):
    """A scene that cannot be used; the message names the file and the field."""


@dataclasses.dataclass(frozen=True)
class Region:
    """One range of incidence and of view angles (degrees from the normal) and its weight in a scene."""

    theta_i: tuple[float, float]
    theta_o: tuple[float, float]
    weight: float = 1.0

    def to_json(self) -> dict[str, Any]:
        return {"theta_i": list(self.theta_i), "theta_o": list(self.theta_o), "weight": self.weight}


@dataclasses.dataclass(frozen=True)
class Scene:
    """A scene's angular domain (module docstring): ``Scene.read(path)``, ``Scene.within(max_theta)``,
    ``Scene.everything()``; ``weight(theta_i, theta_o)`` gives each direction pair's weight, 0 outside."""

    regions: tuple[Region, ...]
    name: str = "the whole hemisphere"

    @classmethod
    def everything(cls) -> Scene:
        return cls((Region((0.0, 90.0), (0.0, 90.0)),))

    @classmethod
    def within(cls, max_theta: float) -> Scene:
        if not (math.isfinite(max_theta) and 0 < max_theta <= 90):
            raise SceneError(f"--max-theta must be in (0, 90] degrees, not {max_theta:g}")
        return cls((Region((0.0, max_theta), (0.0, max_theta)),), f"theta_i and theta_o <= {max_theta:g} deg")

    @classmethod
    def from_json(cls, data: Any, source: str = "scene") -> Scene:
        if not isinstance(data, dict):
            raise SceneError(f"{source}: a scene is a JSON object with 'regions', not {type(data).__name__}")
        unknown = sorted(set(data) - {"name", "regions"})
        if unknown:
            raise SceneError(f"{source}: unknown key(s) {', '.join(unknown)}; a scene has 'name' and 'regions'")
        raw = data.get("regions")
        if not isinstance(raw, list) or not raw:
            raise SceneError(f"{source}: 'regions' must be a non-empty list of "
                             '{"theta_i": [lo, hi], "theta_o": [lo, hi], "weight": w}')
        regions = tuple(_region(r, f"{source}: regions[{k}]") for k, r in enumerate(raw))
        name = data.get("name", os.path.basename(source))
        if not isinstance(name, str):
            raise SceneError(f"{source}: 'name' must be a string")
        return cls(regions, name)

    @classmethod
    def read(cls, path: str | os.PathLike) -> Scene:
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as f:
                data = json.load(f)
        except OSError as e:
            raise SceneError(f"{path}: cannot read the scene file ({e.strerror or e})") from None
        except json.JSONDecodeError as e:
            raise SceneError(f"{path}: line {e.lineno}, column {e.colno}: not JSON ({e.msg})") from None
        return cls.from_json(data, path)

    @property
    def max_theta_o(self) -> float:
        return max(r.theta_o[1] for r in self.regions)

    def weight(self, theta_i, theta_o) -> np.ndarray:
        """The scene's weight of each direction pair (broadcast), 0 outside every region."""
        theta_i, theta_o = np.asarray(theta_i, dtype=float), np.asarray(theta_o, dtype=float)
        w = np.zeros(np.broadcast(theta_i, theta_o).shape)
        for r in self.regions:
            inside = ((theta_i >= r.theta_i[0] - 1e-9) & (theta_i <= r.theta_i[1] + 1e-9)
                      & (theta_o >= r.theta_o[0] - 1e-9) & (theta_o <= r.theta_o[1] + 1e-9))
            w = np.where(inside, np.maximum(w, r.weight), w)
        return w

    def contains(self, m) -> np.ndarray:
        """Which samples of the Measurements ``m`` the scene shows."""
        return self.weight(m.theta_i, m.theta_o) > 0

    @property
    def is_everything(self) -> bool:
        return all(r.theta_i == (0.0, 90.0) and r.theta_o == (0.0, 90.0) for r in self.regions)

    def to_json(self) -> dict[str, Any]:
        return {"name": self.name, "regions": [r.to_json() for r in self.regions]}


def _range(value: Any, where: str) -> tuple[float, float]:
    ok = (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int | float) and not isinstance(v, bool)
                                                              for v in value))
    if ok:
        lo, hi = float(value[0]), float(value[1])
        ok = math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi <= 90
    if not ok:
        raise SceneError(f"{where}: expected [lo, hi] in degrees with 0 <= lo < hi <= 90, not {json.dumps(value)}")
    return lo, hi


def _region(raw: Any, where: str) -> Region:
    if not isinstance(raw, dict):
        raise SceneError(f"{where}: a region is an object with theta_i, theta_o and weight")
    unknown = sorted(set(raw) - {"theta_i", "theta_o", "weight"})
    if unknown:
        raise SceneError(f"{where}: unknown key(s) {', '.join(unknown)}; a region has theta_i, theta_o, weight")
    for key in ("theta_i", "theta_o"):
        if key not in raw:
            raise SceneError(f"{where}: '{key}' is missing ([lo, hi] in degrees)")
    w = raw.get("weight", 1.0)
    if isinstance(w, bool) or not isinstance(w, int | float) or not (math.isfinite(w) and w > 0):
        raise SceneError(f"{where}.weight: expected a positive number, not {json.dumps(w)}")
    return Region(_range(raw["theta_i"], f"{where}.theta_i"), _range(raw["theta_o"], f"{where}.theta_o"), float(w))
