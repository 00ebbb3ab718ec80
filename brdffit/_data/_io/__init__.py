"""load / save: the reader chosen by the file's content, then its extension; writes are atomic."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements
from ..._files import write_atomic as write_atomic
from ._alta import is_alta, read_alta
from ._astm import format_astm, read_astm
from ._csv import format_csv, read_csv
from ._merl import format_merl, read_merl
from ._pbrt import read_pbrt
from ._pgii import is_pgii, read_pgii
from ._rgl import is_rgl_tensor, read_rgl
from ._zemax import is_zemax, read_zemax

FORMATS = {".csv": "CSV", ".astm": "ASTM E1392", ".binary": "MERL binary", ".brdf": "pbrt-v2 irregular isotropic text"}
SNIFFED = ("a pab pgII export (first line '#pgII')", "a Zemax OpticStudio ASCII BSDF (.bsdf text)",
           "an RGL material database tensor file (.bsdf binary, 'tensor_file')", "an ALTA .dat file (#DIM, #PARAM_IN)")


def _unknown(path: Path, why: str) -> MeasurementError:
    return MeasurementError(f"{path}: {why}; brdffit reads " + ", ".join(f"{k} ({v})" for k, v in FORMATS.items())
                            + ", and by content " + ", ".join(SNIFFED))


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise _unknown(path, f"unknown extension {suffix or '(none)'!r}")
    return suffix


def sniff(path: Path) -> str:
    """The reader for ``path``: by content first (two unrelated formats share .bsdf), then by extension."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if is_pgii(head[:16]):
        return "pgii"
    if is_rgl_tensor(head):
        return "rgl"
    if is_zemax(head):
        return "zemax"
    if is_alta(head):
        return "alta"
    suffix = path.suffix.lower()
    if suffix in (".bsdf", ".dat"):
        raise _unknown(path, f"a {suffix} file that is none of the formats that use the extension")
    return _suffix(path)


def load(path: str | os.PathLike, *, max_samples: int | None = None, seed: int = 0,
         columns: Mapping[str, str] | str | None = None) -> Measurements:
    """Read measurements: CSV, ASTM E1392, MERL .binary, pbrt-v2 .brdf, a pgII export, a Zemax ASCII BSDF, an RGL
    tensor file or an ALTA .dat (recognised by content where formats share an extension; docs/conventions.md §4).
    ``columns`` maps brdffit's column names to a foreign CSV's (``{"theta_i": "thetai", "channel": "lambda*1000"}``);
    ``max_samples`` sub-samples reproducibly."""
    path = Path(path)
    if not path.is_file():
        raise MeasurementError(f"{path}: no such file")
    kind = sniff(path)
    if columns is not None and kind != ".csv":
        raise MeasurementError(f"{path}: columns= maps the columns of a CSV file; this is {kind.lstrip('.')}")
    if kind == ".binary":
        return read_merl(path, max_samples=max_samples, seed=seed)
    readers = {"pgii": read_pgii, "rgl": read_rgl, "zemax": read_zemax, "alta": read_alta, ".astm": read_astm,
               ".brdf": read_pbrt, ".csv": lambda p: read_csv(p, columns)}
    m = readers[kind](path)
    if max_samples is None or max_samples >= len(m):
        return m
    return m.select(np.sort(np.random.default_rng(seed).choice(len(m), max_samples, replace=False)))


def save(m: Measurements, path: str | os.PathLike) -> Path:
    """Write measurements as .csv (everything), .astm (BRDF, channels as columns) or .binary (MERL)."""
    path = Path(path)
    suffix = _suffix(path)
    if suffix == ".brdf":
        raise MeasurementError(f"{path}: brdffit reads pbrt-v2 .brdf files but writes .csv, .astm or .binary")
    if suffix == ".csv":
        return write_atomic(path, format_csv(m))
    if suffix == ".astm":
        return write_atomic(path, format_astm(m))
    return write_atomic(path, format_merl(m))
