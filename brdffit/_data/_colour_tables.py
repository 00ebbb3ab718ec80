"""colour-science's numbers, kept between processes, and the colour arithmetic on them (NumPy or JAX).

colour-science is the reference for every colour constant brdffit uses: the CIE 1931 2° observer under D65
integrated at a file's wavelengths, the sRGB and ITU-R BT.2020 matrices, the ICtCp matrices of ITU-R BT.2100
and the PQ (SMPTE ST 2084) constants. Importing it costs about 2 s (colour-science 0.4 imports its plotting,
and so matplotlib, unconditionally): more than a warm fit's whole solve. So the numbers it gives are asked of
it once and kept, as compiled programs are (brdffit._programs), in a ``brdffit-colour`` folder inside JAX's
compilation cache directory, one JSON file per table, named by a SHA-256 of what it holds and colour-science's
version. Without a cache directory the tables are computed in the process (and colour-science imported). The
matrices and PQ constants are also shipped with brdffit (``colour_constants.json``, with the colour-science version
that gave them; tests/test_colour_tables.py holds them to it): with that version installed, an empty cache is filled
from them, and a first run imports colour-science only for a spectral file's observer weights.

The arithmetic on them (matrices, PQ, ΔE_ITP) is written once for NumPy and JAX (``xp``): the visual verdict
runs it in NumPy, a differentiable objective in JAX. tests/test_colour_tables.py checks every table and
every function against colour-science's own.

References:
    CIE 015:2018 Colorimetry, 4th ed.; IEC 61966-2-1:1999 (sRGB); ITU-R BT.2020-2 (2015);
    ITU-R BT.2100-2 (2018) (PQ, ICtCp); ITU-R BT.2124-0 (2019) (ΔE_ITP).
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from .._files import write_atomic

OBSERVER = "CIE 1931 2 Degree Standard Observer"
ILLUMINANT = "D65"
FOLDER = "brdffit-colour"
PEAK = 10000.0  # cd/m², the PQ peak


@functools.lru_cache(maxsize=1)
def _colour_version() -> str:
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        for line in (distribution("colour-science").read_text("METADATA") or "").splitlines():
            if line.startswith("Version:"):
                return line.partition(":")[2].strip()
    except PackageNotFoundError:
        pass
    import colour

    return str(colour.__version__)


def _folder() -> Path | None:
    import jax

    root = jax.config.jax_compilation_cache_dir
    return Path(root) / FOLDER if root else None


def _kept(what: str, compute) -> dict[str, Any]:
    """``compute()`` (a dict of arrays and numbers from colour-science), read from the cache when it is there."""
    folder = _folder()
    path = None
    if folder is not None:
        key = hashlib.sha256(f"{what};colour-science={_colour_version()}".encode()).hexdigest()[:32]
        path = folder / f"{key}.json"
        try:
            stored = json.loads(path.read_text())
            if stored.get("what") == what:
                return {k: np.asarray(v) for k, v in stored["tables"].items()}
        except (OSError, ValueError, KeyError, TypeError):
            pass  # absent or unreadable: ask colour-science again
    tables = {k: np.asarray(v, dtype=float) for k, v in compute().items()}
    if path is not None:
        try:
            write_atomic(path, json.dumps({"what": what, "tables": {k: v.tolist() for k, v in tables.items()}}))
        except OSError:
            pass  # a read-only cache: the next process asks colour-science again
    return tables


def _constants_from_colour() -> dict[str, Any]:
    import colour
    from colour.models.rgb import ictcp
    from colour.models.rgb.transfer_functions.st_2084 import CONSTANTS_ST2084 as pq

    srgb, bt2020 = colour.RGB_COLOURSPACES["sRGB"], colour.RGB_COLOURSPACES["ITU-R BT.2020"]
    return {"srgb_rgb_to_xyz": srgb.matrix_RGB_to_XYZ, "srgb_xyz_to_rgb": srgb.matrix_XYZ_to_RGB,
            "bt2020_xyz_to_rgb": bt2020.matrix_XYZ_to_RGB, "ictcp_rgb_to_lms": ictcp.MATRIX_ICTCP_RGB_TO_LMS,
            "ictcp_lms_p_to_ictcp": ictcp.MATRIX_ICTCP_LMS_P_TO_ICTCP,
            "pq": [pq.m_1, pq.m_2, pq.c_1, pq.c_2, pq.c_3]}


# the constants as the colour-science named in it gave them (write_packaged_constants), shipped with brdffit: a first
# run on an empty cache need not import colour-science (1.8 s of a cold fit) when that is the version installed
PACKAGED = Path(__file__).with_name("colour_constants.json")


def _packaged_or_colour() -> dict[str, Any]:
    try:
        stored = json.loads(PACKAGED.read_text())
        if stored.get("colour-science") == _colour_version():
            return stored["tables"]
    except (OSError, ValueError, KeyError, TypeError):
        pass  # absent, unreadable, or from another colour-science: ask the installed one
    return _constants_from_colour()


def write_packaged_constants(path: Path = PACKAGED) -> None:
    """Write the installed colour-science's constants to ``path`` (the file shipped with brdffit)."""
    tables = {k: np.asarray(v, dtype=float).tolist() for k, v in _constants_from_colour().items()}
    write_atomic(path, json.dumps({"colour-science": _colour_version(), "tables": tables}, indent=1) + "\n")


@functools.lru_cache(maxsize=1)
def constants() -> dict[str, np.ndarray]:
    """The matrices and PQ constants (m1, m2, c1, c2, c3), as colour-science gives them."""
    return _kept("constants", _packaged_or_colour)


def _weights_from_colour(wavelengths: tuple[float, ...]) -> dict[str, Any]:
    """ASTM E308-style integration at 1 nm after linear interpolation between the measured wavelengths (held
    constant beyond the first and last). XYZ is linear in the reflectance, so the weights are the XYZ of each
    channel's interpolation basis function (1 at its wavelength, 0 at the others)."""
    import colour

    cmfs = colour.MSDS_CMFS[OBSERVER]
    illuminant = colour.SDS_ILLUMINANTS[ILLUMINANT]
    grid = np.arange(360.0, 781.0)
    wl = np.asarray(wavelengths)
    order = np.argsort(wl)
    weights = np.zeros((len(wl), 3))
    for c in range(len(wl)):
        basis = np.interp(grid, wl[order], (np.arange(len(wl)) == c)[order].astype(float))
        sd = colour.SpectralDistribution(dict(zip(grid, basis)))
        weights[c] = colour.sd_to_XYZ(sd, cmfs, illuminant, method="Integration") / 100.0
    return {"weights": weights}


@functools.lru_cache(maxsize=32)
def xyz_weights(wavelengths: tuple[float, ...]) -> np.ndarray:
    """(C, 3): XYZ (Y = 1 for a perfect white) = reflectance per channel @ W, under D65 with the 2° observer."""
    what = f"xyz weights;{OBSERVER};{ILLUMINANT};" + ",".join(repr(float(w)) for w in wavelengths)
    return _kept(what, functools.partial(_weights_from_colour, wavelengths))["weights"]


def pq_encode(luminance, xp=np):
    """SMPTE ST 2084's inverse EOTF of absolute luminance (cd/m²; negative taken as 0), in [0, 1]. Its
    derivative is infinite at 0 (Y^m1, m1 ≈ 0.16): at exactly 0 the double ``where`` keeps the gradient at 0."""
    m1, m2, c1, c2, c3 = (float(v) for v in constants()["pq"])
    y = luminance / PEAK
    positive = y > 0
    y_p = xp.where(positive, xp.where(positive, y, 1.0) ** m1, 0.0)
    return ((c1 + c2 * y_p) / (1.0 + c3 * y_p)) ** m2


def bt2020_ictcp(rgb, xp=np):
    """ICtCp (..., 3) of linear BT.2020 RGB (..., 3) in cd/m², clipped at 0 (ITU-R BT.2100 PQ, 10 000 cd/m² peak)."""
    tables = constants()
    lms = xp.maximum(rgb, 0.0) @ tables["ictcp_rgb_to_lms"].T
    return pq_encode(lms, xp) @ tables["ictcp_lms_p_to_ictcp"].T


def xyz_ictcp(xyz, xp=np):
    """ICtCp (..., 3) of absolute XYZ (cd/m²) through BT.2020 RGB."""
    return bt2020_ictcp(xyz @ constants()["bt2020_xyz_to_rgb"].T, xp)


def delta_e_itp(a, b, xp=np):
    """ΔE_ITP (ITU-R BT.2124) between ICtCp arrays (..., 3): 720 |ΔI, ΔCt / 2, ΔCp|."""
    d = a - b
    return 720.0 * xp.sqrt(d[..., 0] ** 2 + 0.25 * d[..., 1] ** 2 + d[..., 2] ** 2)


def srgb_encode(linear, xp=np):
    """IEC 61966-2-1's encoding of linear sRGB, clipped to [0, 1] first."""
    x = xp.clip(linear, 0.0, 1.0)
    return xp.where(x <= 0.0031308, 12.92 * x, 1.055 * xp.maximum(x, 0.0031308) ** (1 / 2.4) - 0.055)
