"""Material cards synthesized from the source page (docs/conventions.md section 6).

Refractive indices from the seed's Fresnel table (glass ~1.5, aluminium ~200,
magnesium oxide ceramic 1.8); c3 = 0.35 from Blinn's comparison figures; c2
and the Phong exponent matched to the same half-maximum width (Blinn 1977).
kd and ks are chosen so the curves look like the seed's figures; see
data_synthetic/README.md for every value and its source.
"""

from __future__ import annotations

import dataclasses
import math


def matched_widths(c3: float) -> tuple[float, float, float]:
    """(beta, c2, shininess): the half-maximum angle of D3(c3) and the c2, shininess giving D2, D1 the same one.

    cos^2 beta = (1 - sqrt2 c3^2) / (1 - c3^2); c2 = sqrt(ln 2) / beta; shininess = -ln 2 / ln cos beta.
    """
    cos_sq = (1.0 - math.sqrt(2.0) * c3 * c3) / (1.0 - c3 * c3)
    beta = math.acos(math.sqrt(cos_sq))
    return beta, math.sqrt(math.log(2.0)) / beta, -math.log(2.0) / math.log(math.cos(beta))


@dataclasses.dataclass(frozen=True)
class Material:
    """True parameters of a synthetic material, for every preset."""

    name: str
    n: float
    c3: float
    kd: float
    ks: float
    description: str

    @property
    def c2(self) -> float:
        return round(matched_widths(self.c3)[1], 3)

    @property
    def shininess(self) -> float:
        return round(matched_widths(self.c3)[2], 2)

    @property
    def m(self) -> float:
        """The Beckmann slope with D3's half-maximum angle beta: exp(-tan^2 b / m^2) / cos^4 b = 1/2."""
        beta = matched_widths(self.c3)[0]
        return round(math.tan(beta) / math.sqrt(math.log(2.0) - 4.0 * math.log(math.cos(beta))), 4)

    def params(self, model_name: str) -> dict[str, float]:
        """The card's true parameters restricted to what ``model_name`` (a Model) uses. The card's index is
        real (the seed's tables): a conductor Fresnel gets k = 0; an anisotropic lobe c3_u = c3_v = c3;
        later lobes the first lobe's values; Minnaert's k_m = 1, Lambert; a diffuse roughness r_d = 0; no sheen
        (override them with ``synthesize(params=...)``)."""
        from .._models._names import model
        from .._models._parameters import lobe_base

        everything = dict(kd=self.kd, ks=self.ks, c3=self.c3, c2=self.c2, shininess=self.shininess, n=self.n, m=self.m,
                          k=0.0, c3_u=self.c3, c3_v=self.c3, k_m=1.0, r_d=0.0, ks_s=0.0, r_s=0.3)
        return {k: everything[lobe_base(k)] for k in model(model_name).param_names}


MATERIALS: dict[str, Material] = {
    "aluminium": Material(
        "aluminium", n=200.0, c3=0.35, kd=0.02, ks=0.25,
        description="roughened aluminium (Torrance & Sparrow's metal): n = 200 from the seed's table, "
                    "c3 = 0.35 from Blinn's figures, a small diffuse term",
    ),
    "mgo": Material(
        "mgo", n=1.8, c3=0.35, kd=0.6, ks=1.0,
        description="magnesium oxide ceramic: n = 1.8 from the seed's table, c3 = 0.35 from Blinn's figures, "
                    "a large diffuse 'hemisphere'",
    ),
    "glass": Material(
        "glass", n=1.5, c3=0.1, kd=0.01, ks=1.0,
        description="polished glass: n = 1.5 from the seed's table; c3 = 0.1 (a narrow highlight, "
                    "half maximum at 3.7 degrees) chosen here; nearly no diffuse term",
    ),
}


def material(name: str) -> Material:
    try:
        return MATERIALS[name.lower()]
    except KeyError:
        raise ValueError(f"unknown material {name!r}; choose one of: {', '.join(MATERIALS)}") from None
