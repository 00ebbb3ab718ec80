"""ASTM E1392-style goniophotometer text files.

Layout (as described by libbsdf's AstmReader): header lines ``KEYWORD value``
(SOURCE, SAMPLE, NUM_POINTS, ...), then ``VARS theta_i,phi_i,theta_s,phi_s,<values>``
and comma-separated data rows. Angles are in radians; the value columns are
one BRDF column (monochrome), R,G,B, or wavelengths such as ``550nm``: each
value column becomes one channel. ASTM files hold BRDF only (no sigma).
"""

from __future__ import annotations

import io
import math
import warnings
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements, MeasurementWarning
from ._csv import decode_text

ANGLE_VARS = ("theta_i", "phi_i", "theta_s", "phi_s")


def read_astm(path: str | Path) -> Measurements:
    source = str(path)
    text = decode_text(Path(path).read_bytes(), source)
    metadata: dict[str, str] = {}
    names: list[str] | None = None
    rows: list[list[float]] = []
    n_points = None
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line:
            continue
        if names is None:
            key, _, val = line.partition(" ")
            if key.upper() == "VARS":
                names = [v.strip() for v in val.split(",")]
                if [v.lower() for v in names[:4]] != list(ANGLE_VARS) or len(names) < 5:
                    raise MeasurementError(f"{source}: line {lineno}: VARS must start with "
                                           f"{','.join(ANGLE_VARS)} and name at least one value column")
            elif key.upper() == "NUM_POINTS":
                try:
                    n_points = int(val)
                except ValueError:
                    raise MeasurementError(f"{source}: line {lineno}: NUM_POINTS {val!r} is not an integer") from None
            elif key and key.replace("_", "").isalnum():
                metadata[key.lower()] = val.strip().strip('"')
            else:
                raise MeasurementError(f"{source}: line {lineno}: expected a 'KEYWORD value' header line or VARS")
            continue
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != len(names):
            raise MeasurementError(f"{source}: line {lineno}: {len(cells)} cells, VARS names {len(names)}")
        row = []
        for col, cell in enumerate(cells, start=1):
            try:
                x = float(cell)
            except ValueError:
                raise MeasurementError(
                    f"{source}: line {lineno}, column {col} ({names[col - 1]}): {cell!r} is not a number") from None
            if not math.isfinite(x):
                raise MeasurementError(f"{source}: line {lineno}, column {col} ({names[col - 1]}): {cell!r} is not finite")
            row.append(x)
        rows.append(row)
    if names is None:
        raise MeasurementError(f"{source}: no VARS line: not an ASTM E1392 file")
    if not rows:
        raise MeasurementError(f"{source}: a header but no data rows")
    if n_points is not None and n_points != len(rows):
        raise MeasurementError(f"{source}: NUM_POINTS says {n_points} but the file has {len(rows)} rows (truncated?)")
    data = np.array(rows)
    angles = np.degrees(data[:, :4])
    n_values = data.shape[1] - 4
    labels = [_channel_label(nm) for nm in names[4:]]
    rep = lambda a: np.tile(a, n_values)  # noqa: E731
    m = Measurements(
        rep(angles[:, 0]), rep(angles[:, 1]), rep(angles[:, 2]), rep(angles[:, 3]),
        value=data[:, 4:].T.reshape(-1), quantity="brdf",
        channel=None if n_values == 1 else np.repeat(labels, len(rows)),
        metadata=metadata, source=source,
    )
    m.check_warnings()
    return m


def _channel_label(name: str) -> str:
    return name[:-2] if name.lower().endswith("nm") else name


def format_astm(m: Measurements) -> str:
    """One value column per channel; every channel must sample the same geometries in the same order."""
    if m.sigma is not None:
        warnings.warn(f"{m.source}: ASTM files cannot hold sigma; it is not saved (save as .csv to keep it)",
                      MeasurementWarning, stacklevel=3)
    labels = m.channels or ("BRDF",)
    parts = [m] if not m.channels else [m.of_channel(c) for c in labels]
    first = parts[0]
    for p in parts[1:]:
        if len(p) != len(first) or not all(np.array_equal(getattr(p, a), getattr(first, a))
                                            for a in ("theta_i", "phi_i", "theta_o", "phi_o")):
            raise MeasurementError(f"{m.source}: channels sample different geometries; ASTM needs one geometry list")
    out = io.StringIO()
    for k, v in m.metadata.items():
        out.write(f"{k.upper().replace(' ', '_')} {v}\n")
    out.write(f"NUM_POINTS {len(first)}\n")
    cols = [_is_number(c) and f"{c}nm" or c for c in labels]
    out.write("VARS " + ",".join(ANGLE_VARS + tuple(cols)) + "\n")
    ang = np.radians(np.stack([first.theta_i, first.phi_i, first.theta_o, first.phi_o], axis=1))
    vals = np.stack([p.brdf for p in parts], axis=1)
    for a, v in zip(ang, vals):
        out.write(",".join(repr(float(x)) for x in (*a, *v)) + "\n")
    return out.getvalue()


def _is_number(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False
