"""Zemax OpticStudio ASCII BSDF (``.bsdf`` text; the scatterometers' interchange format).

Layout: ``#`` comments; keywords ``Source``, ``Symmetry`` (``PlaneSymmetrical`` or ``Asymmetrical``),
``SpectralContent`` (``Monochrome``), ``ScatterType`` (``BRDF``; ``BTDF`` is refused), ``SampleRotation N``
followed by N rotations (degrees), ``AngleOfIncidence N`` followed by N angles, ``ScatterAzimuth N`` and
``ScatterRadial N`` each followed by their N angles; then ``DataBegin``, for every rotation and incidence a
``TIS value`` line and one row per scatter azimuth of one value per scatter radial angle, and ``DataEnd``.

Angles are in the **specular frame** (docs/conventions.md §4): the sample frame rotated about the normal of
the plane of incidence by the incidence angle so that the specular ray is the pole; "radial" is the polar angle
from the specular ray, "azimuth" the angle around it, azimuth 0 towards the surface normal's side.
``PlaneSymmetrical`` data cover azimuth 0-180 degrees and are mirrored. Directions at or below the horizon are
not samples; in a block that holds non-zero values an exact 0 is a cell the instrument did not see (dropped and
counted); the radial-0 cells of one block are one sample, the mirror direction. ``TIS`` is kept per incidence
in the metadata (``tis``: "theta_i:value,..."). The sample rotation is the incidence azimuth phi_i.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ._csv import decode_text, finite_float

KEYWORDS = ("Source", "Symmetry", "SpectralContent", "ScatterType", "SampleRotation", "AngleOfIncidence",
            "ScatterAzimuth", "ScatterRadial", "DataBegin")
_LISTS = ("SampleRotation", "AngleOfIncidence", "ScatterAzimuth", "ScatterRadial")


def is_zemax(head: bytes) -> bool:
    """True when a file's first bytes, past '#' comments, begin with one of the Zemax BSDF keywords."""
    try:
        text = head.decode("utf-8", errors="strict").lstrip("\ufeff")
    except UnicodeDecodeError:
        return False
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        return line.split()[0] in KEYWORDS
    return False


class _Lines:
    """The file's meaningful lines (comments and blanks skipped), with their numbers, for error messages."""

    def __init__(self, text: str, source: str):
        self.items = [(i, ln.strip()) for i, ln in enumerate(text.split("\n"), start=1)
                      if ln.strip() and not ln.strip().startswith("#")]
        self.pos, self.source = 0, source

    def next(self, what: str) -> tuple[int, str]:
        if self.pos >= len(self.items):
            raise MeasurementError(f"{self.source}: the file ends before {what} (truncated?)")
        self.pos += 1
        return self.items[self.pos - 1]

    def numbers(self, count: int, what: str) -> tuple[int, np.ndarray]:
        lineno, line = self.next(what)
        cells = line.split()
        if len(cells) != count:
            raise MeasurementError(f"{self.source}: line {lineno}: {len(cells)} values for {what}, expected {count}")
        out = [finite_float(c, f"{self.source}: line {lineno}, column {col} ({what})") for col, c in enumerate(cells, 1)]
        return lineno, np.array(out)


def _directions(theta_i: float, rotation: float, radial: np.ndarray, azimuth: np.ndarray) -> tuple[np.ndarray, ...]:
    """(theta_o, phi_o, above-horizon mask) of specular-frame (radial, azimuth) in degrees, incidence at phi = 0
    rotated by ``rotation``."""
    ti, rho, az = math.radians(theta_i), np.radians(radial), np.radians(azimuth)
    xp, yp, zp = np.sin(rho) * np.cos(az), np.sin(rho) * np.sin(az), np.cos(rho)
    x = xp * math.cos(ti) - zp * math.sin(ti)  # the pole goes to the specular ray (-sin ti, 0, cos ti)
    z = xp * math.sin(ti) + zp * math.cos(ti)
    theta = np.degrees(np.arctan2(np.hypot(x, yp), z))
    phi = np.degrees(np.arctan2(yp, x)) + rotation
    return theta, phi, z > 1e-12


def read_zemax(path: str | Path) -> Measurements:
    source = str(path)
    lines = _Lines(decode_text(Path(path).read_bytes(), source), source)
    head: dict[str, str] = {}
    lists: dict[str, np.ndarray] = {}
    while True:
        lineno, line = lines.next("DataBegin")
        key, _, rest = line.partition(" ")
        key, rest = key.strip(), rest.strip()
        if key == "DataBegin":
            break
        if key in _LISTS:
            try:
                count = int(rest)
            except ValueError:
                raise MeasurementError(f"{source}: line {lineno}: {key} needs a count, not {rest!r}") from None
            lists[key] = lines.numbers(count, key)[1] if count else np.zeros(0)
        elif key in KEYWORDS:
            head[key] = rest
        elif key in ("Monochrome",):  # the spectral block's label before DataBegin
            continue
        else:
            raise MeasurementError(f"{source}: line {lineno}: unknown keyword {key!r} before DataBegin")
    scatter = head.get("ScatterType", "BRDF")
    if scatter.upper() != "BRDF":
        raise MeasurementError(f"{source}: ScatterType {scatter}: brdffit reads reflection (BRDF) data, not "
                               "transmission (BTDF)")
    spectral = head.get("SpectralContent", "Monochrome")
    if spectral.lower() != "monochrome":
        raise MeasurementError(f"{source}: SpectralContent {spectral}: brdffit reads Monochrome Zemax BSDF files")
    symmetry = head.get("Symmetry", "PlaneSymmetrical")
    if symmetry not in ("PlaneSymmetrical", "Asymmetrical"):
        raise MeasurementError(f"{source}: Symmetry {symmetry}: brdffit reads PlaneSymmetrical and Asymmetrical data")
    for key in ("AngleOfIncidence", "ScatterAzimuth", "ScatterRadial"):
        if key not in lists or not lists[key].size:
            raise MeasurementError(f"{source}: the header has no {key} list")
    rotations = lists.get("SampleRotation", np.zeros(1))
    rotations = rotations if rotations.size else np.zeros(1)
    incidences, azimuth, radial = lists["AngleOfIncidence"], lists["ScatterAzimuth"], lists["ScatterRadial"]
    if np.any((incidences < 0) | (incidences >= 90)):
        raise MeasurementError(f"{source}: an AngleOfIncidence is outside [0, 90) degrees")
    cols: dict[str, list] = {k: [] for k in ("theta_i", "phi_i", "theta_o", "phi_o", "value")}
    tis, unseen, below = [], 0, 0
    for rot in rotations:
        for theta_i in incidences:
            lineno, line = lines.next(f"the TIS line of incidence {theta_i:g}")
            key, _, rest = line.partition(" ")
            if key != "TIS":
                raise MeasurementError(f"{source}: line {lineno}: expected 'TIS value' for incidence {theta_i:g}, "
                                       f"found {line[:40]!r}")
            try:
                tis.append(f"{theta_i:g}:{float(rest):.6g}")
            except ValueError:
                raise MeasurementError(f"{source}: line {lineno}: TIS {rest!r} is not a number") from None
            block = np.stack([lines.numbers(radial.size, f"the scatter radial values at incidence {theta_i:g}")[1]
                              for _ in azimuth])  # (azimuth, radial)
            az, rad = np.meshgrid(azimuth, radial, indexing="ij")
            values = block
            if symmetry == "PlaneSymmetrical":
                mirror = (azimuth > 0) & (azimuth < 180)
                az = np.concatenate([az, 360.0 - az[mirror]])
                rad = np.concatenate([rad, rad[mirror]])
                values = np.concatenate([values, values[mirror]])
            az, rad, values = az.ravel(), rad.ravel(), values.ravel()
            pole = rad == 0
            keep = ~pole
            if pole.any():  # one sample at the mirror direction
                keep[np.flatnonzero(pole)[0]] = True
                values = values.copy()
                same = np.all(values[pole] == values[pole][0])  # one direction: the file repeats its value
                values[np.flatnonzero(pole)[0]] = values[pole][0] if same else float(np.mean(values[pole]))
            theta_o, phi_o, above = _directions(theta_i, rot, rad, az)
            below += int(np.sum(keep & ~above))
            keep &= above
            if np.any(values[keep] != 0):
                zero = keep & (values == 0)
                unseen += int(zero.sum())
                keep &= ~zero
            n = int(keep.sum())
            cols["theta_i"].append(np.full(n, theta_i))
            cols["phi_i"].append(np.full(n, rot))
            cols["theta_o"].append(theta_o[keep])
            cols["phi_o"].append(phi_o[keep])
            cols["value"].append(values[keep])
    lineno, line = lines.next("DataEnd")
    if line != "DataEnd":
        raise MeasurementError(f"{source}: line {lineno}: expected DataEnd after {rotations.size * incidences.size} "
                               f"blocks, found {line[:40]!r} (more data than the header says?)")
    data = {k: np.concatenate(v) for k, v in cols.items()}
    metadata = {"format": "Zemax OpticStudio ASCII BSDF", "source": head.get("Source", ""), "symmetry": symmetry,
                "tis": ",".join(tis), "units": "1/sr"}
    notes = [f"{unseen} cells of exactly 0 beside measured ones were not seen by the instrument: dropped"] if unseen else []
    if below:
        notes.append(f"{below} directions at or below the horizon: not samples")
    if notes:
        metadata["reader_notes"] = "; ".join(notes)
    m = Measurements(data["theta_i"], data["phi_i"], data["theta_o"], data["phi_o"],
                     data["value"], metadata=metadata, source=source)
    m.check_warnings()
    return m


def tis_of(m: Measurements) -> dict[float, float]:
    """The file's TIS per incidence angle, from the metadata."""
    out = {}
    for item in m.metadata.get("tis", "").split(","):
        if item:
            a, _, b = item.partition(":")
            out[float(a)] = float(b)
    return out
