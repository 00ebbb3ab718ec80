"""ALTA ``.dat`` text (the ALTA BRDF library's data format; Belcour et al., https://alta.gitlabpages.inria.fr).

Layout: ``#`` header lines, ``#DIM in out`` (input and output dimensions), ``#PARAM_IN NAME`` (the
parametrisation of the directions), ``#PARAM_OUT NAME`` (the value's meaning), optional ``#VS``, ``#SAMPLE``,
``#ORIGIN``, ``#URL``; then rows of ``in + out`` whitespace-separated numbers.

brdffit reads ``ISOTROPIC_TL_TV_PROJ_DPHI`` (rows theta_L, theta_V cos dphi, theta_V sin dphi, in radians; the
light at phi_i = 0, the view at phi_o = dphi, so dphi = 0 is back towards the source) with ``INV_STERADIAN``
(the value is the BRDF) or ``INV_STERADIAN_COSINE_FACTOR`` (the value is BRDF cos theta_V: divided by it),
one output dimension (one channel; several become channels '0', '1', ...). Rows at theta_V >= 90 degrees are
dropped and counted. Other parametrisations are refused in one line naming them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ._csv import decode_text, finite_float

PARAMS_IN = ("ISOTROPIC_TL_TV_PROJ_DPHI",)
PARAMS_OUT = ("INV_STERADIAN", "INV_STERADIAN_COSINE_FACTOR")


def is_alta(head: bytes) -> bool:
    """True when the file's first header lines are ALTA's (``#DIM``, ``#PARAM_IN`` or ``#ALTA``)."""
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff")
    keys = [ln.split()[0] for ln in text.splitlines()[:20] if ln.startswith("#") and ln.split()]
    return any(k in ("#DIM", "#PARAM_IN", "#PARAM_OUT", "#ALTA") for k in keys)


def read_alta(path: str | Path) -> Measurements:
    source = str(path)
    text = decode_text(Path(path).read_bytes(), source)
    header: dict[str, tuple[int, str]] = {}
    rows: list[list[float]] = []
    first_row = 0
    width = None
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, _, val = line[1:].partition(" ")
            header[key.strip()] = (lineno, val.strip())
            continue
        if width is None:
            width, first_row = _width(header, source), lineno
        cells = line.split()
        if len(cells) != width:
            raise MeasurementError(f"{source}: line {lineno}: {len(cells)} values; #DIM says {width} a row")
        rows.append([finite_float(c, f"{source}: line {lineno}, column {col}") for col, c in enumerate(cells, 1)])
    if width is None:
        _width(header, source)
        raise MeasurementError(f"{source}: an ALTA header but no data rows")
    data = np.array(rows)
    theta_l, u, v = data[:, 0], data[:, 1], data[:, 2]
    theta_v, dphi = np.hypot(u, v), np.arctan2(v, u)
    bad = (theta_l < 0) | (theta_l >= math.pi / 2)
    if bad.any():
        i = int(np.argmax(bad))
        raise MeasurementError(f"{source}: line {first_row + i} (data row {i + 1}), column 1: theta_L "
                               f"{math.degrees(theta_l[i]):.4g} degrees is outside [0, 90)")
    keep = theta_v < math.pi / 2 - 1e-9
    dropped = int((~keep).sum())
    out = data[:, 3:]
    if header["PARAM_OUT"][1].split()[0] == "INV_STERADIAN_COSINE_FACTOR":
        out = out / np.cos(np.minimum(theta_v, math.pi / 2))[:, None]
    n_out = out.shape[1]
    keep_idx = np.flatnonzero(keep)
    reps = lambda a: np.repeat(a[keep_idx], n_out)  # noqa: E731
    metadata = {"format": f"ALTA .dat ({header['PARAM_IN'][1]}, {header['PARAM_OUT'][1]})", "units": "1/sr"}
    for key, mine in (("SAMPLE", "sample"), ("ORIGIN", "origin"), ("URL", "url")):
        if key in header:
            metadata[mine] = header[key][1].strip('"')
    if dropped:
        metadata["reader_notes"] = f"{dropped} rows at theta_V >= 90 degrees (at or below the horizon) dropped"
    m = Measurements(np.degrees(reps(theta_l)), np.zeros(keep_idx.size * n_out), np.degrees(reps(theta_v)),
                     np.degrees(reps(dphi)), out[keep_idx].ravel(),
                     channel=None if n_out == 1 else np.tile(np.arange(n_out).astype(str), keep_idx.size),
                     metadata=metadata, source=source)
    m.check_warnings()
    return m


def _width(header: dict[str, tuple[int, str]], source: str) -> int:
    for key in ("DIM", "PARAM_IN", "PARAM_OUT"):
        if key not in header:
            raise MeasurementError(f"{source}: the ALTA header has no #{key} line before the data")
    lineno, dim = header["DIM"]
    try:
        d_in, d_out = (int(x) for x in dim.split())
    except ValueError:
        raise MeasurementError(f"{source}: line {lineno}: #DIM {dim!r}: expected two integers, e.g. '#DIM 3 1'") from None
    lineno, p_in = header["PARAM_IN"]
    if p_in.split()[0] not in PARAMS_IN:
        raise MeasurementError(f"{source}: line {lineno}: #PARAM_IN {p_in}: brdffit reads ALTA's "
                               f"{', '.join(PARAMS_IN)}, not this parametrisation")
    lineno, p_out = header["PARAM_OUT"]
    if p_out.split()[0] not in PARAMS_OUT:
        raise MeasurementError(f"{source}: line {lineno}: #PARAM_OUT {p_out}: brdffit reads {' or '.join(PARAMS_OUT)}")
    if d_in != 3 or d_out < 1:
        raise MeasurementError(f"{source}: line {header['DIM'][0]}: #DIM {dim}: {p_in.split()[0]} has 3 input "
                               "dimensions and at least one output")
    return d_in + d_out
