"""RGL material database tensor files (``.bsdf`` binary, magic ``tensor_file\\0``; Dupuy & Jakob 2018, "An
Adaptive Parameterization for Efficient Material Acquisition and Rendering", ACM TOG 37(6)).

The file holds, per incidence (``theta_i`` x ``phi_i``), the BRDF on a grid that is regular in the *warped*
domain of the visible-normal distribution (``vndf``): brdffit reads every node of that grid as a sample. A
node's direction comes from the VNDF's marginal-conditional warp (the algorithm of RGL's reference code,
``powitacq_rgb.h`` in rgl-epfl/brdf-loader, written here in NumPy): the node's position in the unit square
maps to a microfacet normal, and the outgoing direction is the incidence reflected about it. Its value is
``rgb x ndf / (4 sigma)`` (the reference's ``eval``, which is f_r cos theta_o), divided by cos theta_o.
Channels ``R``, ``G``, ``B`` (the ``rgb`` field; negative out-of-gamut values clipped to 0 as the reference
does) or one per wavelength (``spectra`` with ``wavelengths``). Nodes whose direction falls at or below the
horizon are dropped and counted.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements

MAGIC = b"tensor_file\x00"
_DTYPES = {1: "u1", 2: "i1", 3: "<u2", 4: "<i2", 5: "<u4", 6: "<i4", 7: "<u8", 8: "<i8", 9: "<f2", 10: "<f4", 11: "<f8"}
_EPS = 1.0 - 0.999999940395355225  # the reference's OneMinusEpsilon margin
REQUIRED = ("theta_i", "phi_i", "ndf", "sigma", "vndf")


def is_rgl_tensor(head: bytes) -> bool:
    return head.startswith(MAGIC)


def read_tensor(path: str | Path) -> dict[str, np.ndarray]:
    """The fields of a tensor file as arrays; a MeasurementError naming the byte offset where it is malformed."""
    source = str(path)
    raw = Path(path).read_bytes()
    if not raw.startswith(MAGIC):
        raise MeasurementError(f"{source}: byte 0: not an RGL tensor file (magic {raw[:12]!r}, expected {MAGIC!r})")
    if len(raw) < 18:
        raise MeasurementError(f"{source}: {len(raw)} bytes: too small for a tensor file's header (truncated?)")
    if raw[12:14] != b"\x01\x00":
        raise MeasurementError(f"{source}: byte 12: tensor file version {raw[12]}.{raw[13]}, brdffit reads 1.0")
    (n_fields,) = struct.unpack_from("<I", raw, 14)
    pos, fields = 18, {}
    try:
        for _ in range(n_fields):
            (name_len,) = struct.unpack_from("<H", raw, pos)
            name = raw[pos + 2:pos + 2 + name_len].decode("utf-8")
            pos += 2 + name_len
            ndim, dtype, offset = struct.unpack_from("<HBQ", raw, pos)
            pos += 11
            shape = struct.unpack_from(f"<{ndim}Q", raw, pos)
            pos += 8 * ndim
            if dtype not in _DTYPES:
                raise MeasurementError(f"{source}: field {name!r}: unknown data type code {dtype}")
            dt = np.dtype(_DTYPES[dtype])
            count = int(np.prod(shape)) if shape else 1
            end = offset + count * dt.itemsize
            if end > len(raw):
                raise MeasurementError(f"{source}: field {name!r} needs bytes {offset}-{end}, the file has {len(raw)} "
                                       "(truncated?)")
            fields[name] = np.frombuffer(raw, dtype=dt, count=count, offset=offset).reshape(shape).astype(
                np.float64 if dt.kind == "f" else dt.newbyteorder("="))
    except struct.error:
        raise MeasurementError(f"{source}: byte {pos}: the field table ends early ({n_fields} fields announced; "
                               "truncated?)") from None
    return fields


class _Warp:
    """The reference's Marginal2D warp of one slice (rows x cols), built with normalised CDFs."""

    def __init__(self, data: np.ndarray):
        self.ny, self.nx = data.shape
        cond = np.zeros_like(data)
        cond[:, 1:] = np.cumsum(0.5 * (data[:, :-1] + data[:, 1:]), axis=1)
        marg = np.zeros(self.ny)
        marg[1:] = np.cumsum(0.5 * (cond[:-1, -1] + cond[1:, -1]))
        norm = 1.0 / marg[-1]
        self.cond, self.marg, self.data = cond * norm, marg * norm, data * norm

    @staticmethod
    def _interval(cdf_at, size, value):
        """The largest index i with cdf(i) < value, clamped to [0, size - 2] (the reference's find_interval)."""
        idx = np.zeros(value.shape, dtype=np.int64)
        for i in range(1, size - 1):
            idx = np.where(cdf_at(i) < value, i, idx)
        return idx

    @staticmethod
    def _solve(s, a, b):
        const = np.abs(a - b) < 1e-4 * (a + b)
        with np.errstate(invalid="ignore", divide="ignore"):
            lin = (a - np.sqrt(np.maximum(a * a - 2.0 * s * (a - b), 0.0))) / np.where(const, 1.0, a - b)
        return np.where(const, 2.0 * s / np.where(a + b > 0, a + b, 1.0), lin)

    def sample(self, sx: np.ndarray, sy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit-square points (x, y) to the warped domain: the inversion method, marginal over rows first."""
        sx, sy = np.clip(sx, _EPS, 1 - _EPS), np.clip(sy, _EPS, 1 - _EPS)
        row = self._interval(lambda i: self.marg[i], self.ny, sy)
        sy = sy - self.marg[row]
        r0, r1 = self.cond[row, -1], self.cond[row + 1, -1]
        y = self._solve(sy, r0, r1)
        sx = sx * ((1 - y) * r0 + y * r1)
        cond_at = lambda i: (1 - y) * self.cond[row, i] + y * self.cond[row + 1, i]  # noqa: E731
        col = self._interval(cond_at, self.nx, sx)
        sx = sx - cond_at(col)
        c0 = (1 - y) * self.data[row, col] + y * self.data[row + 1, col]
        c1 = (1 - y) * self.data[row, col + 1] + y * self.data[row + 1, col + 1]
        x = self._solve(sx, c0, c1)
        return (col + x) / (self.nx - 1), (row + y) / (self.ny - 1)


def _bilinear(grid: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The reference's eval of an unnormalised interpolant: grid (rows, cols) at unit-square (x, y)."""
    ny, nx = grid.shape
    px, py = x * (nx - 1), y * (ny - 1)
    ix, iy = np.minimum(px.astype(np.int64), nx - 2), np.minimum(py.astype(np.int64), ny - 2)
    wx, wy = px - ix, py - iy
    return ((1 - wy) * ((1 - wx) * grid[iy, ix] + wx * grid[iy, ix + 1])
            + wy * ((1 - wx) * grid[iy + 1, ix] + wx * grid[iy + 1, ix + 1]))


def read_rgl(path: str | Path) -> Measurements:
    source = str(path)
    f = read_tensor(path)
    missing = [k for k in REQUIRED if k not in f]
    if "rgb" in f:
        values, labels = f["rgb"], ["R", "G", "B"]
    elif "spectra" in f and "wavelengths" in f:
        values, labels = f["spectra"], [f"{w:g}" for w in f["wavelengths"].ravel()]
    else:
        missing.append("rgb (or spectra and wavelengths)")
    if missing:
        raise MeasurementError(f"{source}: the tensor file has no field {', '.join(missing)}: not an RGL BRDF")
    theta_i, phi_i, vndf = f["theta_i"].ravel(), f["phi_i"].ravel(), f["vndf"]
    expected = (phi_i.size, theta_i.size)
    if vndf.ndim != 4 or vndf.shape[:2] != expected or values.ndim != 5 or values.shape[:2] != expected \
            or values.shape[2] != len(labels):
        raise MeasurementError(f"{source}: field shapes vndf {vndf.shape}, values {values.shape} do not match "
                               f"{phi_i.size} phi_i x {theta_i.size} theta_i x {len(labels)} channels")
    isotropic = phi_i.size <= 2
    ndf, sigma = f["ndf"], f["sigma"]
    ny, nx = values.shape[3:]
    gy, gx = np.meshgrid(np.arange(ny) / (ny - 1), np.arange(nx) / (nx - 1), indexing="ij")
    gx, gy = gx.ravel(), gy.ravel()
    cols: dict[str, list] = {k: [] for k in ("ti", "pi", "to", "po", "v", "c")}
    below = 0
    grazing = theta_i >= math.radians(89.9)  # an incidence at the horizon lights nothing: not read
    for a, phi in enumerate(phi_i[:1] if isotropic else phi_i):
        for b, theta in enumerate(theta_i):
            if grazing[b]:
                continue
            ux, uy = _Warp(vndf[a, b]).sample(gx, gy)
            theta_m, phi_m = ux * ux * (math.pi / 2), (2 * uy - 1) * math.pi + (phi if isotropic else 0.0)
            wm = np.stack([np.cos(phi_m) * np.sin(theta_m), np.sin(phi_m) * np.sin(theta_m), np.cos(theta_m)], -1)
            wi = np.array([math.cos(phi) * math.sin(theta), math.sin(phi) * math.sin(theta), math.cos(theta)])
            wo = 2 * (wm @ wi)[:, None] * wm - wi
            ok = wo[:, 2] > 1e-6
            below += int((~ok).sum())
            u_wi = (math.sqrt(theta * 2 / math.pi), (phi + math.pi) / (2 * math.pi))
            scale = _bilinear(ndf, ux, uy) / (4 * _bilinear(sigma, np.array(u_wi[0]), np.array(u_wi[1])))
            theta_o = np.degrees(np.arccos(np.clip(wo[ok, 2], -1, 1)))
            phi_o = np.degrees(np.arctan2(wo[ok, 1], wo[ok, 0]))
            for c, label in enumerate(labels):
                fr_cos = np.maximum(values[a, b, c].ravel(), 0.0) * scale
                cols["v"].append(fr_cos[ok] / wo[ok, 2])
                cols["c"].append(np.full(int(ok.sum()), label))
                cols["ti"].append(np.full(int(ok.sum()), math.degrees(theta)))
                cols["pi"].append(np.full(int(ok.sum()), math.degrees(phi)))
                cols["to"].append(theta_o)
                cols["po"].append(phi_o)
    data = {k: np.concatenate(v) for k, v in cols.items()}
    description = f.get("description")
    metadata = {"format": "RGL material database tensor file", "units": "1/sr",
                "grid": f"{theta_i.size} theta_i x {1 if isotropic else phi_i.size} phi_i x {ny} x {nx} nodes"}
    if description is not None:
        metadata["description"] = bytes(description.astype(np.uint8)).decode("utf-8", errors="replace").strip("\x00 \n")
    notes = [f"{below} grid nodes whose direction lies at or below the horizon dropped"] if below else []
    if grazing.any():
        notes.append(f"the incidence at {math.degrees(theta_i[grazing].max()):.4g} degrees (the horizon) not read")
    if notes:
        metadata["reader_notes"] = "; ".join(notes)
    return Measurements(data["ti"], data["pi"], data["to"], data["po"], data["v"], channel=data["c"],
                        metadata=metadata, source=source)
