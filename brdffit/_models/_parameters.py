"""Model parameters: names, bounds, defaults and the starts a multi-start fit tries."""

from __future__ import annotations

import dataclasses
import math
import re


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One model parameter in natural units.

    ``lower``/``upper`` are the closed physical bounds (``math.inf`` when
    unbounded); ``open_lower`` marks a bound the value may approach but not
    reach (c2 > 0, c3 > 0). ``starts`` are the values a multi-start fit tries
    for nonlinear parameters; ``linear`` parameters (kd, ks) are solved exactly.
    ``transform`` 'reflectance' fits a real index n >= 1 through F0, 'sine' a bounded parameter by MINUIT's sine map
    (brdffit._fit._transforms);
    ``prior`` is the default posterior prior (kind, lower, upper) where the name alone does not fix it.
    """

    name: str
    lower: float
    upper: float
    default: float
    description: str
    open_lower: bool = False
    linear: bool = False
    starts: tuple[float, ...] = ()
    transform: str = "auto"
    prior: tuple[str, float, float] | None = None

    def for_lobe(self, suffix: str) -> Parameter:
        """The same parameter of a later lobe: 'ks' -> 'ks_2', with every other start (the multi-start grid is
        the product over all lobes: a second lobe's full set would multiply it by ~50)."""
        return self if not suffix else dataclasses.replace(self, name=self.name + suffix, starts=self.starts[::2])

    def contains(self, value: float) -> bool:
        above = value > self.lower if self.open_lower else value >= self.lower
        return above and value <= self.upper


KD = Parameter("kd", 0.0, 1.0, 0.5, "diffuse albedo (Lambert), 0..1", linear=True)
R_D = Parameter(
    "r_d", 0.0, 1.0, 0.3, "diffuse roughness: 0 is smooth (Lambert for eon), 1 the roughest",
    starts=(0.1, 0.5, 0.9), prior=("uniform", 0.0, 1.0), transform="sine",
)
K_M = Parameter(
    "k_m", 1.0, 4.0, 1.2, "Minnaert limb darkening: 1 is Lambert, larger darkens towards grazing light and view",
    starts=(1.05, 1.4, 2.0, 3.0), prior=("uniform", 1.0, 4.0),
)
KS = Parameter("ks", 0.0, math.inf, 1.0, "specular scale (dimensionless)", linear=True)
KS_S = Parameter("ks_s", 0.0, math.inf, 0.1, "sheen scale (the fibres' colour)", linear=True,
                 prior=("log-uniform", 1e-4, 1e3))
R_S = Parameter(
    "r_s", 0.0, 1.0, 0.3, "sheen roughness: small puts the fibres' reflection at the silhouette, 1 spreads it",
    open_lower=True, starts=(0.07, 0.15, 0.3, 0.5, 0.8), prior=("uniform", 1e-3, 1.0),
)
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
    starts=(1.1, 1.3, 1.6, 2.0, 3.0, 8.0, 50.0), transform="reflectance",
)
M = Parameter(
    "m", 0.0, 10.0, 0.35, "Beckmann rms facet slope: 0 mirror (= Mitsuba's beckmann alpha)",
    open_lower=True, starts=(0.03, 0.07, 0.15, 0.25, 0.35, 0.5, 0.7, 1.0), prior=("log-uniform", 1e-3, 10.0),
)
C3_U = dataclasses.replace(C3, name="c3_u", description="Trowbridge-Reitz eccentricity along the tangent (x, phi = 0)",
                           starts=(0.03, 0.08, 0.2, 0.4, 0.7), prior=("uniform", 1e-4, 1.0))
C3_V = dataclasses.replace(C3_U, name="c3_v", description="Trowbridge-Reitz eccentricity along the bitangent (y, phi = 90)")
N_CONDUCTOR = Parameter(
    "n", 0.0, 100.0, 1.0, "real part of a conductor's complex index n - ik", open_lower=True,
    starts=(0.15, 0.4, 1.0, 2.0, 4.0), prior=("log-uniform", 0.01, 100.0),
)
K = Parameter(
    "k", 0.0, 100.0, 3.0, "extinction coefficient, the imaginary part of n - ik",
    starts=(0.3, 1.0, 2.5, 4.5, 8.0), prior=("uniform", 0.0, 100.0),
)

_LOBE_SUFFIX = re.compile(r"_([2-9]|[1-9]\d+)$")


def lobe_of(name: str) -> int:
    """1 for 'ks' or 'c3', 2 for 'ks_2': which specular lobe a parameter belongs to."""
    found = _LOBE_SUFFIX.search(name)
    return int(found.group(1)) if found else 1


def lobe_base(name: str) -> str:
    """'ks_2' -> 'ks': the name without its lobe suffix."""
    return _LOBE_SUFFIX.sub("", name)
