"""load / save, the format chosen by the file's extension; writes are atomic."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ..._files import write_atomic as write_atomic
from ._astm import format_astm, read_astm
from ._csv import format_csv, read_csv
from ._merl import format_merl, read_merl
from ._pgii import is_pgii, read_pgii

FORMATS = {".csv": "CSV", ".astm": "ASTM E1392", ".binary": "MERL binary"}
SNIFFED = "a pab pgII export (first line '#pgII', any extension)"


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise MeasurementError(f"{path}: unknown extension {suffix or '(none)'!r}; brdffit reads "
                               + ", ".join(f"{k} ({v})" for k, v in FORMATS.items()) + f", and {SNIFFED}")
    return suffix


def load(path: str | os.PathLike, *, max_samples: int | None = None, seed: int = 0) -> Measurements:
    """Read measurements from .csv, .astm, .binary (MERL) or a pgII export (recognised by its first line);
    ``max_samples`` sub-samples reproducibly."""
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: no such file")
    with open(path, "rb") as fh:
        pgii = is_pgii(fh.read(16))
    suffix = None if pgii else _suffix(path)
    if suffix == ".binary":
        return read_merl(path, max_samples=max_samples, seed=seed)
    m = read_pgii(path) if pgii else read_csv(path) if suffix == ".csv" else read_astm(path)
    if max_samples is None or max_samples >= len(m):
        return m
    return m.select(np.sort(np.random.default_rng(seed).choice(len(m), max_samples, replace=False)))


def save(m: Measurements, path: str | os.PathLike) -> Path:
    """Write measurements as .csv (everything), .astm (BRDF, channels as columns) or .binary (MERL)."""
    path = Path(path)
    suffix = _suffix(path)
    if suffix == ".csv":
        return write_atomic(path, format_csv(m))
    if suffix == ".astm":
        return write_atomic(path, format_astm(m))
    return write_atomic(path, format_merl(m))
