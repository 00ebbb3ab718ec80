"""Residuals for least squares and the Gaussian likelihood.

- ``absolute``: (y - f) / sigma, with sigma from the file, or 1 when it has none.
- ``relative``: (y - f) / (|y| + eps), eps = 1e-6 max|y| (only guards y = 0).
- ``log``: log(f + eps) - log(y + eps), eps = 1e-3 median(y): the usual choice for
  high-dynamic-range BRDFs, ~relative for values well above eps.

The default is ``absolute`` when the file has sigma (then the fit is maximum
likelihood and chi^2 is meaningful), else ``relative`` (goniophotometer noise
is mostly proportional to the signal). Optional cosine weighting multiplies
every residual by cos(theta_i), down-weighting grazing incidence.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

KINDS = ("absolute", "relative", "log")


def default_kind(has_sigma: bool) -> str:
    return "absolute" if has_sigma else "relative"


def check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"unknown residual {kind!r}; choose one of: {', '.join(KINDS)}")
    return kind


def scales(kind: str, y: np.ndarray, sigma: np.ndarray | None) -> tuple[np.ndarray, float]:
    """(per-sample divisor for the linear residuals, eps for the log residual)."""
    y = np.asarray(y, dtype=float)
    if kind == "absolute":
        return (np.ones_like(y) if sigma is None else np.asarray(sigma, dtype=float)), 0.0
    eps_rel = 1e-6 * float(np.max(np.abs(y))) if y.size else 1.0
    eps_log = 1e-3 * float(np.median(y)) if y.size else 1.0
    return np.abs(y) + max(eps_rel, 1e-300), max(eps_log, 1e-300)


def residual(kind: str, f, y, divisor, eps):
    """Residuals, elementwise (jit-friendly; ``kind`` is static)."""
    if kind == "log":
        return jnp.log(f + eps) - jnp.log(y + eps)
    return (y - f) / divisor
