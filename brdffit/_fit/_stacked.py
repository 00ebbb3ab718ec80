"""The covariance algebra of a batch of fits, stacked: the textbook covariance and the sandwich's CR3 and CR2 for
every problem of a batch in a few NumPy calls, instead of a few dozen calls a problem.

It covers the common case of a batch: every parameter determined, and every sample its own cluster (scattered
incidences). There CR3's delete-one steps and CR2's adjustment follow from the leverages alone
(Sherman-Morrison: brdffit._fit._sandwich.sherman_morrison_steps). A problem outside it gets None, and
``_lsq._result`` computes its own (the general path, which also says which parameters a cluster leaves blind).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ._sandwich import LEVERAGE_LIMIT, Clusters, sherman_morrison_steps

TSQR_ROWS = 2048  # rows of each block of the tall-skinny QR (measured best of 1024-8192 on 44609 x 64)


def _triangular_factor(jac: np.ndarray) -> np.ndarray:
    """R of J = QR, up to the signs of its rows (which leave R's singular values and right vectors alone), by the
    tall-skinny QR (Demmel et al. 2012): the R of each block of rows, then the R of those Rs stacked. LAPACK's
    QR of the whole 44609 x 64 Jacobian of a 31-channel fit took 0.26-0.32 s, the blocks 0.09 s (same R to 3e-16)."""
    rows = max(TSQR_ROWS, 4 * jac.shape[1])
    if jac.shape[0] <= 2 * rows:
        return np.linalg.qr(jac, mode="r")
    blocks = [np.linalg.qr(jac[i:i + rows], mode="r") for i in range(0, jac.shape[0], rows)]
    return np.linalg.qr(np.vstack(blocks), mode="r")


@dataclasses.dataclass(frozen=True, eq=False)
class Sandwich:
    """One problem's covariances: textbook (``cov``, with its Jacobian's ``singular_values``), the CR3
    jackknife over clusters (``robust``, from the delete-one ``steps`` and ``leverage`` in cluster order) and CR2."""

    cov: np.ndarray
    singular_values: np.ndarray
    steps: np.ndarray
    leverage: np.ndarray
    robust: np.ndarray
    cr2: np.ndarray


def _padded(jacobians: Sequence[np.ndarray], residuals: Sequence[np.ndarray], counts: Sequence[int]):
    """(P, N, k) Jacobians and (P, N) residuals of the real samples, zero rows after them (they change no sum and
    no singular value; a batch's solutions carry their own chunk's padding), non-finite problems zeroed, and
    which were finite."""
    width, k = max(counts), jacobians[0].shape[1]
    jac, r = np.zeros((len(counts), width, k)), np.zeros((len(counts), width))
    for p, (j, res, n) in enumerate(zip(jacobians, residuals, counts)):
        jac[p, :n], r[p, :n] = np.asarray(j)[:n], np.asarray(res)[:n]
    finite = np.all(np.isfinite(jac), axis=(1, 2)) & np.all(np.isfinite(r), axis=1)
    jac[~finite], r[~finite] = 0.0, 0.0
    return jac, r, finite


def _inverse_information(jac: np.ndarray):
    """(J^T J)^-1 of each problem by the SVD of J (the rule of ``_lsq._covariance``: singular values below 1e-12
    of the largest carry no information), its singular values, and the parameters each leaves undetermined."""
    # the SVD of R from J = QR where J is tall: the same s and V without U, the most of the work on a large file
    if jac.shape[1] > 2 * max(TSQR_ROWS, 4 * jac.shape[2]):  # a large file: each problem by blocks of rows
        r = np.stack([_triangular_factor(j) for j in jac])
    else:
        r = np.linalg.qr(jac, mode="r") if jac.shape[1] > 2 * jac.shape[2] else jac
    _, s, vt = np.linalg.svd(r, full_matrices=False)
    kept = (s > s[:, :1] * 1e-12) & (s[:, :1] > 0)
    inv_s2 = np.where(kept, 1.0 / np.where(kept, s, 1.0) ** 2, 0.0)
    undetermined = np.einsum("pji,pj->pi", (np.abs(vt) > 1e-6).astype(float), (~kept).astype(float)) > 0
    return np.swapaxes(vt, 1, 2) @ (vt * inv_s2[:, :, None]), s, undetermined


def stacked_standard_errors(jacobians: Sequence[np.ndarray], residuals: Sequence[np.ndarray],
                            counts: Sequence[int]) -> np.ndarray:
    """(P, k) textbook standard errors, the residuals' own variance as the scale; inf where undetermined or not
    finite."""
    jac, r, finite = _padded(jacobians, residuals, counts)
    diagonal, undetermined = _well_conditioned_inverse_diagonal(jac)
    rest = np.flatnonzero(np.isnan(diagonal[:, 0]))
    if rest.size:
        a_inv, _, undetermined[rest] = _inverse_information(jac[rest])
        diagonal[rest] = np.diagonal(a_inv, axis1=1, axis2=2)
    dof = np.maximum(np.asarray(counts) - jac.shape[2], 1)
    var = diagonal * (np.sum(r * r, axis=1) / dof)[:, None]
    return np.where(undetermined | ~finite[:, None], np.inf, np.sqrt(np.maximum(var, 0.0)))


GRAM_CONDITION = 1e6  # the largest condition number of the equilibrated J^T J whose inverse is taken from it


def _well_conditioned_inverse_diagonal(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """diag((J^T J)^-1) of each problem from J^T J itself (one matrix product and a k x k eigh, against the QR of
    every block of a tall J), where that is exact enough: the equilibrated J^T J's condition number at most
    GRAM_CONDITION, so that forming it costs at most k eps GRAM_CONDITION (1.4e-8 for 64 parameters) in the
    variances, and J's own singular values within 1e-10 of each other, far inside the rule that calls a
    direction undetermined (below 1e-12 of the largest). Elsewhere NaN rows, for the SVD of J to decide."""
    gram = np.swapaxes(jac, 1, 2) @ jac
    scale = np.sqrt(np.diagonal(gram, axis1=1, axis2=2))
    positive = np.all(scale > 0, axis=1)
    safe = np.where(positive[:, None], scale, 1.0)
    w, v = np.linalg.eigh(gram / (safe[:, :, None] * safe[:, None, :]))
    spread = (safe.max(axis=1) / safe.min(axis=1)) ** 2
    good = positive & (w[:, 0] > 0) & (w[:, -1] <= GRAM_CONDITION * w[:, 0]) & (
        w[:, -1] * spread <= 1e20 * w[:, 0])
    diagonal = np.einsum("pij,pj->pi", v * v, 1.0 / np.where(good[:, None], w, 1.0)) / safe ** 2
    return np.where(good[:, None], diagonal, np.nan), np.zeros(diagonal.shape, dtype=bool)


def stacked_sandwiches(jacobians: Sequence[np.ndarray], residuals: Sequence[np.ndarray], counts: Sequence[int],
                       scales: Sequence[float], clusters: Sequence[Clusters]) -> list[Sandwich | None]:
    """Each problem's :class:`Sandwich` (None where the stacked path does not apply). ``jacobians[p]`` and
    ``residuals[p]`` may carry padding after their ``counts[p]`` real samples; ``scales[p]`` multiplies the
    textbook covariance (1 with sigma, else the residual variance)."""
    out: list[Sandwich | None] = [None] * len(jacobians)
    usable = [p for p, (c, n) in enumerate(zip(clusters, counts)) if c.count == n >= 2]
    if not usable:
        return out
    k = jacobians[usable[0]].shape[1]
    if k == 0:
        return out
    jac, r, finite = _padded([jacobians[p] for p in usable], [residuals[p] for p in usable],
                             [counts[p] for p in usable])
    a_inv, s, undetermined = _inverse_information(jac)
    determined = finite & ~undetermined.any(axis=1)
    try:
        steps, leverage = sherman_morrison_steps(jac, r, determined)
    except np.linalg.LinAlgError:
        return out
    ok = determined & np.all(leverage < LEVERAGE_LIMIT, axis=1)
    g = np.asarray([counts[p] for p in usable], dtype=float)
    robust = ((g - 1) / g)[:, None, None] * (np.swapaxes(steps, 1, 2) @ steps)
    # CR2: each sample's residual adjusted by (1 - h_i)^-1/2
    scores = jac * (r / np.sqrt(np.maximum(1.0 - leverage, 1e-12)))[:, :, None]
    cr2 = a_inv @ (np.swapaxes(scores, 1, 2) @ scores) @ a_inv
    for row, p in enumerate(usable):
        if not ok[row]:
            continue
        n, order = counts[p], clusters[p].order
        out[p] = Sandwich(a_inv[row] * scales[p], s[row], steps[row, :n][order], leverage[row, :n][order],
                          robust[row], cr2[row])
    return out
