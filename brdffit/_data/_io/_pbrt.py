"""pbrt-v2 irregular isotropic measured BRDF text (``.brdf``; the Cornell data shipped with pbrt-v2's scenes).

Layout (pbrt-v2's ``readFloatFile`` and ``MeasuredMaterial``): whitespace-separated numbers, ``#`` to the end of
a line a comment; the number of wavelengths W, the W wavelengths (nm), then one record per geometry of
theta_i phi_i theta_o phi_o (radians) followed by W BRDF values (1/sr). Channels are the wavelengths.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ._csv import decode_text, finite_float

_TOKEN = re.compile(r"\S+")


def _numbers(text: str, source: str) -> tuple[np.ndarray, np.ndarray]:
    """Every number of the file and its line, comments skipped."""
    values, lines = [], []
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0]
        for tok in _TOKEN.findall(line):
            values.append(finite_float(tok, f"{source}: line {lineno}"))
            lines.append(lineno)
    return np.array(values), np.array(lines, dtype=np.int64)


def read_pbrt(path: str | Path) -> Measurements:
    source = str(path)
    values, lines = _numbers(decode_text(Path(path).read_bytes(), source), source)
    if values.size < 1:
        raise MeasurementError(f"{source}: no numbers: a pbrt-v2 .brdf file starts with its number of wavelengths")
    w = values[0]
    if w != int(w) or w < 1:
        raise MeasurementError(f"{source}: line {lines[0]}: the number of wavelengths {w:g} is not a positive integer")
    w = int(w)
    record = 4 + w
    rest = values.size - 1 - w
    if rest <= 0 or rest % record:
        extra = rest % record if rest > 0 else rest
        raise MeasurementError(f"{source}: {values.size} numbers: after the {w} wavelengths they do not make whole "
                               f"records of {record} (theta_i phi_i theta_o phi_o and {w} values; {extra} left over: "
                               "truncated?)")
    wavelengths = values[1:1 + w]
    data = values[1 + w:].reshape(-1, record)
    rec_lines = lines[1 + w::record]
    angles = data[:, :4]
    for col, name in ((0, "theta_i"), (2, "theta_o")):
        bad = (angles[:, col] < 0) | (angles[:, col] >= math.pi / 2)
        if bad.any():
            i = int(np.argmax(bad))
            raise MeasurementError(f"{source}: line {rec_lines[i]}: {name} {angles[i, col]:.6g} rad is outside [0, pi/2)")
    n = data.shape[0]
    deg = np.degrees(angles)
    labels = np.array([f"{x:g}" for x in wavelengths])
    rep = lambda a: np.repeat(a, w)  # noqa: E731
    m = Measurements(rep(deg[:, 0]), rep(deg[:, 1]), rep(deg[:, 2]), rep(deg[:, 3]), data[:, 4:].ravel(),
                     channel=np.tile(labels, n) if w > 1 else None,
                     metadata={"format": "pbrt-v2 irregular isotropic BRDF", "units": "1/sr",
                               "wavelengths_nm": ",".join(labels)}, source=source)
    m.check_warnings()
    return m
