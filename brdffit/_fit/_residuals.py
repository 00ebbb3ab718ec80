"""Residuals for least squares and the Gaussian likelihood.

Every kind is ``weight * (y - f) / divisor`` or a difference of logs,
``log(f + eps) - log(y + eps)``, with per-sample ``divisor`` and ``eps``:

- ``floor-proportional`` (the default without sigma): maximum-likelihood-weighted least squares under
  the noise model of real instruments, sigma_i^2 = (a s_i)^2 + (b f_i)^2 — an additive detector floor a
  plus a part proportional to the signal, both estimated with the parameters (brdffit._noise). s_i
  converts the detector floor to the fitted quantity (1/cos(theta_o) for BRDF). Zeros and negative
  values need no special case: their sigma is the floor.
- ``absolute``: (y - f) / sigma, with sigma from the file, or 1 when it has none (the default with sigma:
  maximum likelihood).
- ``relative``: (y - f) / (|y| + eps), eps = 1e-6 max|y|. Unsuited to data with zeros or noise near zero
  (those samples then dominate the cost).
- ``log``: log(f + eps) - log(y + eps), eps = 1e-3 median|y|; where the data hold zeros or negative values
  (a noise floor) eps rises to the floor as the data show it: the 1st percentile of the positive values,
  and at least twice the most negative value, so y + eps > 0.
- ``e1``: Löw et al. 2012's E1, (y - f) cos(theta_i): the error in reflected radiance.
- ``e2``: Löw et al. 2012's E2, log(1 + f cos(theta_i)) - log(1 + y cos(theta_i)), compressing the highlight
  (the 1 is in 1/sr: the metric is not scale-free).
- ``ngan``: Ngan et al. 2005's solid-angle weighting, (y - f) cos(theta_i) sqrt(w_i), w_i the solid angle
  each sample represents on its incidence's outgoing hemisphere (equal-area cells), normalised to mean 1.

References:
    Löw, J., Kronander, J., Ynnerman, A. & Unger, J. (2012). BRDF models for accurate and efficient
    rendering of glossy surfaces. ACM Trans. Graph. 31(1), 9.
    Ngan, A., Durand, F. & Matusik, W. (2005). Experimental analysis of BRDF models. EGSR 2005, 117-126.
    Carroll, R. J. & Ruppert, D. (1988). Transformation and Weighting in Regression. Chapman & Hall
    (generalized least squares with a variance function estimated from the fit, chapter 2).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from .._data._measurements import Measurements

NOISE_MODEL = "floor-proportional"
KINDS = (NOISE_MODEL, "absolute", "relative", "log", "e1", "e2", "ngan")
LOG_KINDS = ("log", "e2")
_CELLS_PER_SAMPLE = 0.25  # equal-area cells per sample for the solid-angle weights (about 4 samples a cell)


def default_kind(has_sigma: bool) -> str:
    return "absolute" if has_sigma else NOISE_MODEL


def check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"unknown residual {kind!r}; choose one of: {', '.join(KINDS)}")
    return kind


def uses_file_sigma(kind: str, has_sigma: bool) -> bool:
    """Whether the residual is sigma-normalised, so that chi^2 is a likelihood with known noise."""
    return has_sigma and kind == "absolute"


def scales(kind: str, y: np.ndarray, sigma: np.ndarray | None, cos_theta_i: np.ndarray | None = None,
           solid_angle: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(per-sample divisor for the linear residuals, per-sample eps for the log residuals).

    ``cos_theta_i`` converts the fitted quantity to reflected radiance (cos(theta_i) for BRDF, 1 for
    intensity); ``solid_angle``: the Ngan weights. The noise-model kind arrives here as 'absolute' with
    its sigma.
    """
    y = np.asarray(y, dtype=float)
    ones = np.ones_like(y)
    c = ones if cos_theta_i is None else np.asarray(cos_theta_i, dtype=float)
    if kind in ("absolute", NOISE_MODEL):
        return (ones if sigma is None else np.asarray(sigma, dtype=float)), ones * 0.0
    if kind == "e1":
        return 1.0 / c, ones * 0.0
    if kind == "ngan":
        w = ones if solid_angle is None else np.asarray(solid_angle, dtype=float)
        return 1.0 / (c * np.sqrt(w)), ones * 0.0
    if kind == "e2":
        return np.abs(y) + 1.0 / c, 1.0 / c  # eps = 1/cos: log(1 + f c) - log(1 + y c) = log(f + 1/c) - log(y + 1/c)
    if kind == "log":
        eps = _log_eps(y)
        return np.abs(y) + eps, ones * eps
    eps_rel = 1e-6 * float(np.max(np.abs(y))) if y.size else 1.0
    return np.abs(y) + max(eps_rel, 1e-300), ones * 0.0


def _log_eps(y: np.ndarray) -> float:
    if not y.size:
        return 1.0
    eps = 1e-3 * float(np.median(np.abs(y)))
    if np.any(y <= 0):
        positive = y[y > 0]
        if positive.size:
            eps = max(eps, float(np.quantile(positive, 0.01)))
        eps = max(eps, 2.0 * float(-np.min(y)))
    return max(eps, 1e-300)


def residual(kind: str, f, y, divisor, eps):
    """Residuals, elementwise (jit-friendly; ``kind`` is static)."""
    if kind in LOG_KINDS:
        return jnp.log(f + eps) - jnp.log(y + eps)
    return (y - f) / divisor


def solid_angle_weights(m: Measurements) -> np.ndarray:
    """The solid angle each sample represents on its incidence's outgoing hemisphere, normalised to mean 1.

    Per incidence group: an in-plane scan (every sample in the plane of incidence) gets the spacing of its
    signed theta_o; scattered directions the area of their equal-area cell (Lambert azimuthal projection,
    about 1/_CELLS_PER_SAMPLE samples a cell) shared among the samples in it.
    """
    w = np.ones(len(m))
    for g in m.incidence_groups:
        part = m.select(g)
        if len(part.in_plane()) == len(part):
            order = np.argsort(part.signed_theta_o)
            s = np.radians(part.signed_theta_o[order])
            w[g[order]] = np.maximum(np.gradient(s) if s.size > 1 else np.ones(1), 1e-12)
            continue
        phi = np.radians(part.phi_o - part.phi_i)
        r = 2.0 * np.sin(np.radians(part.theta_o) / 2.0)  # equal-area: the disk of radius sqrt(2) is the hemisphere
        k = max(1, int(np.sqrt(_CELLS_PER_SAMPLE * g.size * 4.0 / np.pi)))
        edge = np.sqrt(2.0)
        ix, iy = (np.clip(((v + edge) / (2 * edge) * k).astype(int), 0, k - 1) for v in (r * np.cos(phi), r * np.sin(phi)))
        cell = ix * k + iy
        w[g] = 1.0 / np.bincount(cell, minlength=k * k)[cell]
    return w / w.mean()
