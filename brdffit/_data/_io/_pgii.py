"""The pab pgII goniophotometer export ("mountain" text dump; pab advanced technologies Ltd, as used at
RGL, EPFL).

Layout: ``#`` header lines (``#key<TAB>value``: ``#intheta``, ``#inphi`` or
``#incident_angle theta phi``, the lamp, filters, sample name), the first of
them starting ``#pgII``; then one row per outgoing direction, ``theta phi
value``, whitespace-separated, angles in degrees. The value is the detector
current (µA): the flux the detector collects, proportional to BRDF·cos(θo) on
an uncalibrated scale. brdffit reads it as BRDF = value / cos(θo) in detector
units (kd and ks absorb the scale); dark-subtracted noise makes some values
negative, which are kept.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ._csv import decode_text, finite_float

MAGIC = "#pgII"
_METADATA_KEYS = {"sample_name": "sample", "sample_label": "sample_label", "lamp": "lamp", "filterlamp": "lamp_filter",
                  "filterdet": "detector_filter", "measured_at": "measured_at", "beamshape": "beam"}


def is_pgii(head: bytes) -> bool:
    """True when a file's first bytes are a pgII export's first line."""
    return head.lstrip(b"\xef\xbb\xbf").startswith(MAGIC.encode())


def read_pgii(path: str | Path) -> Measurements:
    source = str(path)
    text = decode_text(Path(path).read_bytes(), source)
    header: dict[str, str] = {}
    where: dict[str, int] = {}  # header key -> its line number
    rows: list[tuple[float, float, float]] = []
    theta_i = phi_i = None
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if rows:
                raise MeasurementError(f"{source}: line {lineno}: a header line after the data rows")
            key, _, val = line[1:].replace("\t", " ").partition(" ")
            header[key.strip().rstrip(":")] = val.strip()
            where[key.strip().rstrip(":")] = lineno
            continue
        cells = line.split()
        if len(cells) != 3:
            raise MeasurementError(f"{source}: line {lineno}: {len(cells)} cells; a pgII row is 'theta phi value'")
        row = [finite_float(cell, f"{source}: line {lineno}, column {col} ({name})")
               for col, (cell, name) in enumerate(zip(cells, ("theta", "phi", "value")), start=1)]
        if not 0.0 <= row[0] < 90.0:
            raise MeasurementError(f"{source}: line {lineno}, column 1 (theta): {row[0]:g} is outside [0, 90) degrees")
        rows.append((row[0], row[1], row[2]))
    theta_i, phi_i = _incidence(header, where, source)
    if not rows:
        raise MeasurementError(f"{source}: a pgII header but no data rows")
    data = np.array(rows)
    theta_o, phi_o, value = data.T
    metadata = {"format": "pab pgII export", "instrument": "pab pgII goniophotometer",
                "units": "detector current / cos(theta_o) (uncalibrated; from µA)"}
    metadata.update({mine: header[k].strip('"') for k, mine in _METADATA_KEYS.items() if k in header})
    n = len(value)
    detector = Measurements(np.full(n, theta_i), np.full(n, phi_i), theta_o, phi_o, value=value, metadata=metadata,
                            source=source)
    m = detector.replace(value=value / detector.cos_theta_o)  # detector current ~ BRDF cos(theta_o)
    m.check_warnings()
    return m


def _incidence(header: dict[str, str], where: dict[str, int], source: str) -> tuple[float, float]:
    key = "intheta" if "intheta" in header else "incident_angle"
    if key not in header:
        raise MeasurementError(f"{source}: the pgII header names no incidence (#intheta or #incident_angle)")
    try:
        if key == "intheta":
            theta, phi = float(header["intheta"]), float(header.get("inphi", "0"))
        else:
            theta, phi = (float(x) for x in (header[key].split() + ["0"])[:2])
    except ValueError:
        raise MeasurementError(f"{source}: line {where[key]}: the incidence {header[key]!r} is not a number") from None
    if not 0.0 <= theta < 90.0:
        raise MeasurementError(f"{source}: line {where[key]}: the incidence theta {theta:g} is outside [0, 90) degrees")
    return theta, phi
