"""Model parameters: names, bounds, defaults and the starts a multi-start fit tries."""

from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One model parameter in natural units.

    ``lower``/``upper`` are the closed physical bounds (``math.inf`` when
    unbounded); ``open_lower`` marks a bound the value may approach but not
    reach (c2 > 0, c3 > 0). ``starts`` are the values a multi-start fit tries
    for nonlinear parameters; ``linear`` parameters (kd, ks) are solved exactly.
    """

    name: str
    lower: float
    upper: float
    default: float
    description: str
    open_lower: bool = False
    linear: bool = False
    starts: tuple[float, ...] = ()

    def contains(self, value: float) -> bool:
        above = value > self.lower if self.open_lower else value >= self.lower
        return above and value <= self.upper


KD = Parameter("kd", 0.0, 1.0, 0.5, "diffuse albedo (Lambert), 0..1", linear=True)
KS = Parameter("ks", 0.0, math.inf, 1.0, "specular scale (dimensionless)", linear=True)
SHININESS = Parameter(
    "shininess", 0.0, math.inf, 20.0, "Phong exponent: larger is shinier",
    starts=(1.0, 3.0, 8.0, 20.0, 50.0, 130.0, 350.0, 1000.0),
)
C2 = Parameter(
    "c2", 0.0, math.inf, 3.428, "Gaussian facet sharpness (rad^-1): larger is shinier; sd of alpha = 1/(c2 sqrt 2)",
    open_lower=True, starts=(0.7, 1.2, 2.0, 3.4, 6.0, 10.0, 18.0, 30.0),
)
C3 = Parameter(
    "c3", 0.0, 1.0, 0.35, "Trowbridge-Reitz eccentricity: 0 mirror, 1 diffuse (= GGX alpha)",
    open_lower=True, starts=(0.03, 0.07, 0.15, 0.25, 0.35, 0.5, 0.7, 0.9),
)
N = Parameter(
    "n", 1.0, math.inf, 1.5, "relative refractive index (real)",
    starts=(1.1, 1.3, 1.6, 2.0, 3.0, 8.0, 50.0),
)
