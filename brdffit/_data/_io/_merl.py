"""The MERL BRDF database's binary format (Matusik et al. 2003).

Reference:
    Matusik, W., Pfister, H., Brand, M. & McMillan, L. (2003). A data-driven
    reflectance model. ACM TOG 22(3), 759-769.

Layout: three int32 dimensions (90, 90, 180) over theta_half (square-root
spacing), theta_diff and phi_diff (in [0, pi), by reciprocity); then three
float64 tables (R, G, B), each scaled: brdf = stored * (1/1500, 1.15/1500,
1.66/1500). Negative entries were not measured. Each cell is read back at its
centre in index space, which maps to the same cell again; the writer picks stored numbers
that scale back to the same BRDF bits, so file -> Measurements -> file -> Measurements is exact
(the stored numbers themselves agree to an ulp).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..._data._measurements import MeasurementError, Measurements, unit_vectors

DIMS = (90, 90, 180)
SCALES = np.array([1.0 / 1500.0, 1.15 / 1500.0, 1.66 / 1500.0])
CHANNELS = ("R", "G", "B")


def _cell_angles() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    i = np.arange(DIMS[0]) + 0.5
    theta_half = (i / DIMS[0]) ** 2 * (np.pi / 2)
    theta_diff = (np.arange(DIMS[1]) + 0.5) / DIMS[1] * (np.pi / 2)
    phi_diff = (np.arange(DIMS[2]) + 0.5) / DIMS[2] * np.pi
    return np.meshgrid(theta_half, theta_diff, phi_diff, indexing="ij")


def _half_diff_to_directions(th, td, pd):
    """(theta_h, phi_h = 0, theta_d, phi_d) -> L, E as unit vectors."""
    d = np.stack([np.sin(td) * np.cos(pd), np.sin(td) * np.sin(pd), np.cos(td)], axis=-1)
    c, s = np.cos(th), np.sin(th)
    light = np.stack([c * d[..., 0] + s * d[..., 2], d[..., 1], -s * d[..., 0] + c * d[..., 2]], axis=-1)
    h = np.stack([s, np.zeros_like(s), c], axis=-1)
    eye = 2.0 * np.sum(light * h, axis=-1, keepdims=True) * h - light
    return light, eye


def _spherical(v):
    theta = np.degrees(np.arccos(np.clip(v[..., 2], -1.0, 1.0)))
    phi = np.degrees(np.arctan2(v[..., 1], v[..., 0]))
    return theta, phi


def _cell_index(light, eye):
    """MERL's lookup: directions -> flat cell index (Matusik's reference code, vectorised)."""
    h = light + eye
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    th = np.arccos(np.clip(h[..., 2], -1, 1))
    ph = np.arctan2(h[..., 1], h[..., 0])
    # rotate L into the half-vector frame: about z by -phi_h, then about y by -theta_h
    cp, sp = np.cos(-ph), np.sin(-ph)
    x = cp * light[..., 0] - sp * light[..., 1]
    y = sp * light[..., 0] + cp * light[..., 1]
    z = light[..., 2]
    ct, st = np.cos(-th), np.sin(-th)
    dx, dz = ct * x + st * z, -st * x + ct * z
    td = np.arccos(np.clip(dz, -1, 1))
    pd = np.arctan2(y, dx)
    pd = np.where(pd < 0, pd + np.pi, pd)
    i = np.clip(np.floor(np.sqrt(th / (np.pi / 2) * DIMS[0] * DIMS[0])), 0, DIMS[0] - 1).astype(np.int64)
    j = np.clip(np.floor(td / (np.pi / 2) * DIMS[1]), 0, DIMS[1] - 1).astype(np.int64)
    k = np.clip(np.floor(pd / np.pi * DIMS[2]), 0, DIMS[2] - 1).astype(np.int64)
    return (i * DIMS[1] + j) * DIMS[2] + k


def read_merl(path: str | Path, max_samples: int | None = None, seed: int = 0) -> Measurements:
    """Read a MERL .binary file; optionally a reproducible random subset of ``max_samples`` cells."""
    source = str(path)
    data = Path(path).read_bytes()
    n_cells = int(np.prod(DIMS))
    if len(data) < 12:
        raise MeasurementError(f"{source}: {len(data)} bytes: too short for a MERL header (12 bytes)")
    dims = tuple(int(x) for x in np.frombuffer(data[:12], dtype="<i4"))
    if dims != DIMS:
        raise MeasurementError(f"{source}: dimensions {dims}, expected {DIMS}: not a MERL BRDF file")
    expected = 12 + 3 * 8 * n_cells
    if len(data) != expected:
        raise MeasurementError(f"{source}: {len(data)} bytes, a MERL file has {expected} (truncated or padded)")
    tables = np.frombuffer(data, dtype="<f8", offset=12).reshape(3, n_cells) * SCALES[:, None]
    if not np.all(np.isfinite(tables)):
        raise MeasurementError(f"{source}: non-finite values in the tables")
    th, td, pd = (a.reshape(-1) for a in _cell_angles())
    light, eye = _half_diff_to_directions(th, td, pd)
    usable = (light[:, 2] > 1e-12) & (eye[:, 2] > 1e-12) & np.all(tables >= 0, axis=0)
    cells = np.flatnonzero(usable)
    if max_samples is not None and max_samples < cells.size:
        cells = np.sort(np.random.default_rng(seed).choice(cells, size=max_samples, replace=False))
    ti, pi = _spherical(light[cells])
    to, po = _spherical(eye[cells])
    n = cells.size
    m = Measurements(
        np.tile(ti, 3), np.tile(pi, 3), np.tile(to, 3), np.tile(po, 3),
        value=tables[:, cells].reshape(-1), quantity="brdf", channel=np.repeat(CHANNELS, n),
        metadata={"format": "MERL binary", "cells": str(n)}, source=source,
    )
    return m


def format_merl(m: Measurements) -> bytes:
    """Cells not covered by ``m`` are written as -1 (not measured). Channels R, G, B, or one channel for all."""
    n_cells = int(np.prod(DIMS))
    tables = -np.ones((3, n_cells))
    for k, label in enumerate(CHANNELS):
        part = m.of_channel(label) if m.channels else m
        light = np.stack(_unit(part.theta_i, part.phi_i), axis=-1)
        eye = np.stack(_unit(part.theta_o, part.phi_o), axis=-1)
        tables[k, _cell_index(light, eye)] = _unscale(part.brdf, SCALES[k])
    return np.array(DIMS, dtype="<i4").tobytes() + tables.astype("<f8").tobytes()


def _unscale(brdf: np.ndarray, scale: float) -> np.ndarray:
    """Stored numbers r with fl(r * scale) == brdf exactly, so reading back gives the same BRDF bits."""
    raw = brdf / scale
    for _ in range(4):
        off = raw * scale != brdf
        if not np.any(off):
            break
        raw = np.where(off, np.nextafter(raw, np.where(raw * scale < brdf, np.inf, -np.inf)), raw)
    return raw


def _unit(theta_deg, phi_deg):
    return tuple(np.moveaxis(unit_vectors(theta_deg, phi_deg), -1, 0))
