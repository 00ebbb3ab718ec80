"""The measurement CSV of docs/conventions.md section 4: strict reading, lossless writing."""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements

ANGLES = ("theta_i", "phi_i", "theta_o", "phi_o")
OPTIONAL = ("sigma", "channel")
KNOWN = ANGLES + ("brdf", "intensity") + OPTIONAL
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_DECIMAL_COMMA = re.compile(r"[+-]?\d+,\d+")
_NON_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


def decode_text(data: bytes, source: str) -> str:
    """UTF-8 text (a BOM is accepted) or a MeasurementError naming the line of the first bad byte."""
    if b"\x00" in data:
        line = data[: data.index(b"\x00")].count(b"\n") + 1
        raise MeasurementError(f"{source}: line {line}: binary data (a NUL byte), not a text file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[: err.start].count(b"\n") + 1
        raise MeasurementError(f"{source}: line {line}: not UTF-8 text (byte 0x{data[err.start]:02x})") from None
    return text[1:] if text.startswith("\ufeff") else text


def finite_float(cell: str, where: str) -> float:
    """``cell`` as a finite number, or a MeasurementError '<where>: '<cell>' is not a number' (or 'not finite')."""
    try:
        x = float(cell)
    except ValueError:
        raise MeasurementError(f"{where}: {cell!r} is not a number") from None
    if not math.isfinite(x):
        raise MeasurementError(f"{where}: {cell!r} is not finite")
    return x


def _split(line: str, lineno: int, source: str) -> list[str]:
    try:
        return [c.strip() for c in next(csv.reader([line], strict=True))]
    except csv.Error as err:
        raise MeasurementError(f"{source}: line {lineno}: malformed CSV row ({err})") from None


def _parse_header(cells: list[str], lineno: int, source: str) -> list[str]:
    names = [c.lower() for c in cells]
    where = lambda i: f"{source}: line {lineno}, column {i + 1}"  # noqa: E731
    for i, nm in enumerate(names):
        if nm not in KNOWN:
            raise MeasurementError(f"{where(i)}: unknown column {cells[i]!r}; the columns are {', '.join(KNOWN)}")
        if names.index(nm) != i:
            raise MeasurementError(f"{where(i)}: duplicate column {nm!r}")
    missing = [a for a in ANGLES if a not in names]
    if missing:
        raise MeasurementError(f"{source}: line {lineno}: missing column(s) {', '.join(missing)}")
    value_cols = [v for v in ("brdf", "intensity") if v in names]
    if len(value_cols) != 1:
        what = "both" if value_cols else "neither"
        raise MeasurementError(f"{source}: line {lineno}: the header has {what} of 'brdf' and 'intensity'; give exactly one")
    return names


def _number(cell: str, where: str, name: str) -> float:
    if _NUMBER.fullmatch(cell):
        return float(cell)
    if cell.lower() in _NON_FINITE:
        raise MeasurementError(f"{where} ({name}): {cell!r} is not a finite number")
    if _DECIMAL_COMMA.fullmatch(cell):
        raise MeasurementError(f"{where} ({name}): {cell!r} uses a decimal comma; write {cell.replace(',', '.')!r}")
    if cell == "":
        raise MeasurementError(f"{where} ({name}): empty cell")
    raise MeasurementError(f"{where} ({name}): {cell!r} is not a number")


def _check_range(x: float, where: str, name: str) -> None:
    if name in ("theta_i", "theta_o") and not 0.0 <= x < 90.0:
        raise MeasurementError(f"{where} ({name}): {x:g} is outside [0, 90) degrees")
    if name in ("phi_i", "phi_o") and not -360.0 <= x <= 360.0:
        raise MeasurementError(f"{where} ({name}): {x:g} is outside [-360, 360] degrees")
    if name == "sigma" and not x > 0:
        raise MeasurementError(f"{where} ({name}): {x:g} must be > 0")


def parse_columns(spec: str | Mapping[str, str] | None) -> dict[str, tuple[str, float]] | None:
    """brdffit's column name -> (the file's column, factor), from ``{"theta_i": "thetai", "channel": "lambda*1000"}``
    or the command line's ``theta_i=thetai,...,channel=lambda*1000``; a ValueError naming what is wrong."""
    if spec is None:
        return None
    if isinstance(spec, str):
        items = {}
        for part in (p.strip() for p in spec.split(",") if p.strip()):
            name, sep, col = part.partition("=")
            if not sep or not name.strip() or not col.strip():
                raise ValueError(f"--columns {part!r}: expected NAME=COLUMN or NAME=COLUMN*FACTOR")
            items[name.strip()] = col.strip()
        spec = items
    out = {}
    for name, col in spec.items():
        if name not in KNOWN:
            raise ValueError(f"columns: {name!r} is not one of brdffit's columns ({', '.join(KNOWN)})")
        column, star, factor = str(col).partition("*")
        try:
            scale = float(factor) if star else 1.0
        except ValueError:
            raise ValueError(f"columns: {name}={col}: the factor {factor!r} is not a number") from None
        if not (math.isfinite(scale) and scale != 0):
            raise ValueError(f"columns: {name}={col}: the factor must be a finite non-zero number")
        out[name] = (column.strip().lower(), scale)
    return out


def _mapped_header(cells: list[str], mapping: dict[str, tuple[str, float]], lineno: int, source: str):
    """The targets of a foreign header: [(brdffit name, index, factor)], and the file's columns left unread."""
    lower = [c.lower() for c in cells]
    targets = []
    for name, (column, factor) in mapping.items():
        if column not in lower:
            raise MeasurementError(f"{source}: line {lineno}: no column {column!r} (for {name}); the header has "
                                   f"{', '.join(cells)}")
        targets.append((name, lower.index(column), factor))
    names = [t[0] for t in targets]
    missing = [a for a in ANGLES if a not in names]
    if missing:
        raise MeasurementError(f"{source}: line {lineno}: --columns maps no column to {', '.join(missing)}")
    if sum(v in names for v in ("brdf", "intensity")) != 1:
        raise MeasurementError(f"{source}: line {lineno}: --columns must map exactly one of brdf and intensity")
    used = {t[1] for t in targets}
    return targets, [c for i, c in enumerate(cells) if i not in used]


def read_csv(path: str | Path, columns: Mapping[str, str] | str | None = None) -> Measurements:
    """brdffit's CSV, or any CSV with ``columns`` mapping brdffit's names to the file's (``COLUMN*FACTOR``
    scales it; a negative polar angle means the direction lies at phi + 180 degrees; unmapped columns are ignored
    and named in the metadata's reader_notes)."""
    source = str(path)
    mapping = parse_columns(columns)
    text = decode_text(Path(path).read_bytes(), source)
    metadata: dict[str, str] = {}
    names: list[str] | None = None
    cols: dict[str, list] = {}
    targets: list[tuple[str, int, float]] = []
    width = 0
    for lineno, raw in enumerate(text.split("\n"), start=1):
        line = raw.rstrip("\r")
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if names is None and ":" in stripped:
                key, _, val = stripped[1:].partition(":")
                if key.strip():
                    metadata[key.strip()] = val.strip()
            continue
        if names is None:
            if ";" in stripped and "," not in stripped:
                raise MeasurementError(f"{source}: line {lineno}: semicolon-separated; brdffit reads comma-separated CSV")
            header = _split(line, lineno, source)
            width = len(header)
            if mapping is None:
                names = _parse_header(header, lineno, source)
                targets = [(nm, i, 1.0) for i, nm in enumerate(names)]
            else:
                targets, ignored = _mapped_header(header, mapping, lineno, source)
                names = [t[0] for t in targets]
                if ignored:
                    metadata["reader_notes"] = f"columns not read: {', '.join(ignored)}"
            cols = {nm: [] for nm in names}
            continue
        cells = _split(line, lineno, source)
        if len(cells) != width:
            hint = " (semicolons? brdffit reads comma-separated CSV)" if ";" in line else (
                " (decimal commas? write 0.5, not 0,5)" if len(cells) > width and re.search(r"\d,\d", line) else "")
            raise MeasurementError(f"{source}: line {lineno}: {len(cells)} cells, the header has {width}{hint}")
        for nm, i, factor in targets:
            cell = cells[i]
            where = f"{source}: line {lineno}, column {i + 1}"
            if nm == "channel" and (factor == 1.0 or not _NUMBER.fullmatch(cell)):
                if not cell:
                    raise MeasurementError(f"{where} (channel): empty label")
                cols[nm].append(cell)
                continue
            x = _number(cell, where, nm) * factor
            if nm == "channel":
                cols[nm].append(f"{x:.10g}")
                continue
            _check_range(abs(x) if mapping is not None and nm in ("theta_i", "theta_o") else x, where, nm)
            cols[nm].append(x)
    if names is None:
        raise MeasurementError(f"{source}: empty file (no header row)")
    if not cols[names[0]]:
        raise MeasurementError(f"{source}: a header but no data rows")
    quantity = "brdf" if "brdf" in names else "intensity"
    if mapping is not None:  # a signed polar angle: the direction lies on the other side of the normal
        for theta, phi in (("theta_i", "phi_i"), ("theta_o", "phi_o")):
            t, p = np.array(cols[theta]), np.array(cols[phi])
            flip = t < 0
            p = np.where(flip, p + 180.0, p)
            cols[theta], cols[phi] = np.abs(t), np.where(p > 360.0, p - 360.0, p)
    m = Measurements(
        *(np.array(cols[a]) for a in ANGLES), value=np.array(cols[quantity]), quantity=quantity,
        sigma=np.array(cols["sigma"]) if "sigma" in names else None,
        channel=np.array(cols["channel"], dtype=str) if "channel" in names else None,
        metadata=metadata, source=source,
    )
    m.check_warnings()
    return m


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else str(x)


def format_csv(m: Measurements) -> str:
    out = io.StringIO()
    for k, v in m.metadata.items():
        out.write(f"# {k}: {v}\n")
    header = list(ANGLES) + [m.quantity] + (["sigma"] if m.sigma is not None else []) + (
        ["channel"] if m.channel is not None else [])
    out.write(",".join(header) + "\n")
    w = csv.writer(out, lineterminator="\n")
    for i in range(len(m)):
        row = [_fmt(m.theta_i[i]), _fmt(m.phi_i[i]), _fmt(m.theta_o[i]), _fmt(m.phi_o[i]), _fmt(m.value[i])]
        if m.sigma is not None:
            row.append(_fmt(m.sigma[i]))
        if m.channel is not None:
            row.append(m.channel[i])
        w.writerow(row)
    return out.getvalue()
