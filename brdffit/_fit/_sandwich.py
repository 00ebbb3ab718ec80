"""Error bars that hold when the model is wrong: a cluster-robust sandwich covariance (docs/conventions.md §5b).

On a real surface the model's misfit is shared by neighbouring directions, so the textbook covariance
``(J^T J)^-1 s^2``, which counts every residual as independent noise, is far too small. The sandwich
``A (sum_g s_g s_g^T) A`` with ``A = (J^T J)^-1`` and ``s_g = J_g^T r_g`` the score of cluster ``g`` does not
need the residuals to be independent within a cluster, nor the model to be right (Huber 1967; White 1980;
Liang & Zeger 1986). The clusters are the incidence directions: every sample of one incidence shares its
misfit. Over a few unequal clusters the plain (CR1) sandwich is biased low and misses one influential
cluster, so brdffit uses the jackknife-type CR3 form (Bell & McCaffrey 2002; MacKinnon & White 1985):

    V = (G - 1) / G * sum_g d_g d_g^T,     d_g = (J^T J - J_g^T J_g)^-1 J_g^T r_g,

where ``d_g`` is the Gauss-Newton step that deleting cluster ``g`` makes from the optimum (the linearised
delete-one-cluster jackknife; for one sample a cluster it is HC3), and t-quantiles with G - 1 degrees of
freedom. Everything is k x k per cluster: a 44 609-sample fit of 64 parameters costs milliseconds.

References:
    Huber, P. J. (1967). The behavior of maximum likelihood estimates under nonstandard conditions. Proc. Fifth
    Berkeley Symp. 1, 221-233.  White, H. (1980). Econometrica 48, 817-838.  Liang, K.-Y. & Zeger, S. L. (1986).
    Biometrika 73, 13-22.  Bell, R. M. & McCaffrey, D. F. (2002). Survey Methodology 28, 169-181.
    MacKinnon, J. G. & White, H. (1985). J. Econometrics 29, 305-325.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._data._measurements import ANGLE_TOLERANCE, Measurements

METHODS = ("sandwich", "jackknife", "bootstrap", "model")
SECTOR_DEG = 30.0  # one incidence: the outgoing azimuth (phi_o - phi_i) in sectors of this many degrees
LEVERAGE_REFIT = 0.8  # a cluster holding more than this share of the information in some direction: refitted
# (its one-step linearisation amplifies the step 5x or more; the real files' grazing incidences hold 0.94-0.96)
MIN_CLUSTERS = 4  # fewer incidence directions than this: split each by azimuth sector, then by ranges of theta_o
_Z975 = 1.959963984540054
_Z95 = 1.6448536269514722


def _t_two_sided(t: float, dof: int) -> float:
    """P(|T| < t) for Student's t with an integer number of degrees of freedom (Abramowitz & Stegun 26.7.3-4)."""
    theta = math.atan(t / math.sqrt(dof))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if dof % 2 == 0:
        term, total = 1.0, 1.0
        for j in range(1, dof // 2):
            term *= c2 * (2 * j - 1) / (2 * j)
            total += term
        return s * total
    if dof == 1:
        return 2 * theta / math.pi
    term, total = math.cos(theta), math.cos(theta)
    for j in range(1, (dof - 1) // 2):
        term *= c2 * (2 * j) / (2 * j + 1)
        total += term
    return 2 / math.pi * (theta + s * total)


def t_quantile_975(dof: float) -> float:
    """Student t 97.5 % quantile: the exact CDF inverted by bisection up to 200 degrees of freedom, the
    Cornish-Fisher expansion beyond (error < 1e-6 there); the normal one for infinite dof."""
    if not dof > 0:
        return math.inf
    if not math.isfinite(dof) or dof > 200:
        z, v = _Z975, float(dof)
        return z + (z**3 + z) / (4 * v) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * v**2) + (
            3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * v**3)
    return _t_exact(int(round(dof)))


@functools.lru_cache(maxsize=512)
def _t_exact(dof: int) -> float:
    lo, hi = _Z975, 13.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _t_two_sided(mid, dof) < 0.95 else (lo, mid)
    return 0.5 * (lo + hi)


def chance_inflation(dof: int) -> float:
    """The variance ratio robust/textbook that a correct model exceeds with 5 % chance: the 95 % quantile of
    chi^2_dof / dof (Wilson-Hilferty), the spread of a variance estimated from dof + 1 clusters."""
    if dof <= 0:
        return math.inf
    a = 2.0 / (9.0 * dof)
    return (1.0 - a + _Z95 * math.sqrt(a)) ** 3


@dataclasses.dataclass(frozen=True)
class Clusters:
    """Samples grouped by what shares a misfit: ``order`` sorts the samples by cluster, ``starts`` is where each
    cluster begins in that order (np.add.reduceat's convention); ``by`` says in words how they were formed."""

    order: np.ndarray
    starts: np.ndarray
    by: str

    @property
    def count(self) -> int:
        return int(self.starts.size)

    def labels(self, n: int) -> np.ndarray:
        """Each sample's cluster index (0 .. count - 1)."""
        out = np.empty(n, dtype=np.int64)
        sizes = np.diff(np.append(self.starts, n))
        out[self.order] = np.repeat(np.arange(self.count), sizes)
        return out


def _runs(key: np.ndarray, tol: float) -> np.ndarray:
    """Group labels of the values of ``key``, values within ``tol`` of the previous sorted one joined."""
    order = np.argsort(key, kind="stable")
    labels = np.empty(key.size, dtype=np.int64)
    labels[order] = np.concatenate([[0], np.cumsum(np.diff(key[order]) > tol)]) if key.size else []
    return labels


def clusters_of(m: Measurements) -> Clusters:
    """The clusters of the robust errors (:func:`_clusters`), computed once per set of directions."""
    return m.by_direction(_clusters)


def _clusters(m: Measurements) -> Clusters:
    """The incidence directions (theta_i, phi_i within ANGLE_TOLERANCE; every channel of one incidence together).
    Fewer than MIN_CLUSTERS: each incidence split into SECTOR_DEG sectors of outgoing azimuth phi_o - phi_i
    (a one-incidence hemisphere: contiguous sectors); still fewer (in-plane data at one or two incidences):
    each of those split into contiguous ranges of the signed outgoing angle, to MIN_CLUSTERS * 2 in all."""
    n = len(m)
    phi_i = np.where(m.theta_i > ANGLE_TOLERANCE, np.mod(m.phi_i, 360.0), 0.0)
    incidence = _runs(m.theta_i, ANGLE_TOLERANCE) * 4096 + _runs(phi_i, ANGLE_TOLERANCE)
    key, by = incidence, "incidence direction"
    if np.unique(key).size < MIN_CLUSTERS:
        sector = np.floor(np.mod(m.phi_o - m.phi_i + 1e-9, 360.0) / SECTOR_DEG).astype(np.int64)
        key, by = key * 64 + sector, f"incidence direction and {SECTOR_DEG:g}-degree sector of outgoing azimuth"
    groups = np.unique(key, return_inverse=True)[1]
    if groups.max(initial=-1) + 1 < MIN_CLUSTERS and n >= 2 * MIN_CLUSTERS:
        per = -(-2 * MIN_CLUSTERS // (groups.max() + 1))
        signed = m.signed_theta_o
        sub = np.zeros(n, dtype=np.int64)
        for g in range(groups.max() + 1):
            idx = np.flatnonzero(groups == g)
            rank = np.empty(idx.size, dtype=np.int64)
            rank[np.argsort(signed[idx], kind="stable")] = np.arange(idx.size)
            sub[idx] = rank * per // max(idx.size, 1)
        groups = np.unique(groups * 4096 + sub, return_inverse=True)[1]
        by += ", each in contiguous ranges of theta_o"
    order = np.argsort(groups, kind="stable")
    starts = np.flatnonzero(np.diff(groups[order], prepend=-1)) if n else np.zeros(0, dtype=np.int64)
    return Clusters(order, starts, by)


def _cluster_sums(jac: np.ndarray, r: np.ndarray, cl: Clusters) -> tuple[np.ndarray, np.ndarray]:
    """Each cluster's score J_g^T r_g (G, k) and information J_g^T J_g (G, k, k)."""
    j, rr = jac[cl.order], r[cl.order]
    scores = np.add.reduceat(j * rr[:, None], cl.starts, axis=0)
    k = jac.shape[1]
    if j.shape[0] * k * k <= 4_000_000:
        info = np.add.reduceat(j[:, :, None] * j[:, None, :], cl.starts, axis=0)
    else:  # a large fit of many parameters: cluster by cluster (few clusters there)
        ends = np.append(cl.starts[1:], j.shape[0])
        info = np.stack([j[a:b].T @ j[a:b] for a, b in zip(cl.starts, ends)])
    return scores, info


def cr3_steps(jac: np.ndarray, r: np.ndarray, cl: Clusters, determined: np.ndarray):
    """Each cluster's delete-one Gauss-Newton step d_g (G, m) over the m determined parameters ``idx``, its leverage
    (the largest share of the information in any direction that cluster g carries: the step's linearisation is
    good when it is small), and the parameters some cluster alone determines (``blind``)."""
    idx = np.flatnonzero(determined)
    if cl.count == jac.shape[0]:  # every sample its own cluster (scattered incidences): Sherman-Morrison
        fast = _singleton_steps(jac[cl.order][:, idx], r[cl.order])
        if fast is not None:
            return (*fast, idx, np.zeros(idx.size, dtype=bool))
    scores, info = _cluster_sums(jac[:, idx], r, cl)
    total = info.sum(axis=0)
    scale = np.sqrt(np.maximum(np.diagonal(total), 1e-300))
    tnorm, bnorm = total / np.outer(scale, scale), info / np.outer(scale, scale)  # equilibrated
    lnorm = tnorm[None] - bnorm  # the information without cluster g
    w, v = np.linalg.eigh(lnorm)
    lost = w < 1e-10 * np.max(np.abs(w), axis=-1, keepdims=True)
    inv_w = np.where(lost, 0.0, 1.0 / np.where(lost, 1.0, w))
    steps = (v @ (inv_w * (np.swapaxes(v, -1, -2) @ (scores / scale)[:, :, None])[:, :, 0])[:, :, None])[:, :, 0] / scale
    try:
        li = np.linalg.inv(np.linalg.cholesky(tnorm))
        leverage = np.linalg.eigvalsh(li @ bnorm @ li.T)[:, -1]
    except np.linalg.LinAlgError:
        leverage = np.ones(cl.count)
    blind = np.zeros(idx.size, dtype=bool)
    for c in np.flatnonzero(lost.any(axis=-1)):
        blind |= (np.abs(v[c][:, lost[c]]) > 1e-6).any(axis=1)
    return steps, leverage, idx, blind


LEVERAGE_LIMIT = 1.0 - 1e-6  # one sample's leverage above which it nearly determines a direction alone


def sherman_morrison_steps(j: np.ndarray, r: np.ndarray, usable: np.ndarray | None = None):
    """CR3's delete-one steps and leverages (..., N, k), (..., N) for clusters of one sample each (rows of zeros,
    padding, give zeros), without a k x k eigendecomposition per cluster: with A = J^T J and leverage
    h_i = j_i A^-1 j_i^T, (A - j_i^T j_i)^-1 j_i^T r_i = A^-1 j_i^T r_i / (1 - h_i), and the largest share of
    information one sample carries is h_i itself. Equilibrated columns, A by Cholesky (LinAlgError where it has
    none; ``usable``, for a stack: the problems to factor, the others get the identity). Leverages at or above
    LEVERAGE_LIMIT are the caller's to reject: their steps are not meaningful."""
    scale = np.sqrt(np.maximum(np.sum(j * j, axis=-2), 1e-300))
    jn = j / scale[..., None, :]
    info = np.swapaxes(jn, -1, -2) @ jn
    if usable is not None:
        info = np.where(usable[:, None, None], info, np.eye(j.shape[-1]))
    factor = np.linalg.cholesky(info)
    solved = np.linalg.solve(factor, np.swapaxes(jn, -1, -2))  # L^-1 j_i^T: their squared norms are the leverages
    leverage = np.sum(solved * solved, axis=-2)
    a_inv_j = np.swapaxes(np.linalg.solve(np.swapaxes(factor, -1, -2), solved), -1, -2)  # A^-1 j_i (equilibrated)
    denominator = 1.0 - np.minimum(leverage, LEVERAGE_LIMIT)
    return a_inv_j * (r / denominator)[..., None] / scale[..., None, :], leverage


def _singleton_steps(j: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`sherman_morrison_steps` of one problem; None where A has no Cholesky factor or some sample nearly
    determines a direction alone: the general path then says which parameters it leaves blind."""
    try:
        steps, leverage = sherman_morrison_steps(j, r)
    except np.linalg.LinAlgError:
        return None
    return (steps, leverage) if np.all(leverage < LEVERAGE_LIMIT) else None


def jackknife_covariance(steps: np.ndarray, idx: np.ndarray, blind: np.ndarray, k: int) -> np.ndarray:
    """(G - 1)/G sum_g d_g d_g^T on the parameters ``idx`` (of k), infinite where ``blind`` or undetermined."""
    out = np.full((k, k), np.inf)
    g = steps.shape[0]
    if idx.size == 0 or g < 2:
        return out
    cov = (g - 1) / g * np.einsum("gi,gj->ij", steps, steps)
    cov[blind, :] = np.inf
    cov[:, blind] = np.inf
    out[np.ix_(idx, idx)] = cov
    return out


def cr3_covariance(jac: np.ndarray, r: np.ndarray, cl: Clusters, determined: np.ndarray) -> np.ndarray:
    """The CR3 cluster-robust covariance of the parameters (docstring of this module). ``determined``: the
    parameters the data determine (finite textbook variance); the others get infinite variance. A cluster
    without which some parameter would not be determined gives that parameter infinite variance too."""
    k = jac.shape[1]
    if not determined.any() or cl.count < 2:
        return np.full((k, k), np.inf)
    steps, _, idx, blind = cr3_steps(jac, r, cl, determined)
    return jackknife_covariance(steps, idx, blind, k)


def cr2_covariance(jac: np.ndarray, r: np.ndarray, cl: Clusters, determined: np.ndarray) -> np.ndarray:
    """The CR2 (Bell & McCaffrey 2002) covariance: residuals adjusted by (I - H_gg)^-1/2, which makes the sandwich
    unbiased when the model is right and the noise independent (CR3's (I - H_gg)^-1 overshoots then, the more so
    the fewer the clusters). brdffit tests with it whether the clusters scatter more than the noise allows.
    With J_g = U S W^T, H_gg = U M U^T (M = S W^T A W S), so the adjustment needs only each cluster's thin SVD:
    J_g^T (I - H_gg)^-1/2 r_g = J_g^T r_g + W S ((I - M)^-1/2 - I) U^T r_g; clusters of one size are batched."""
    k = jac.shape[1]
    out = np.full((k, k), np.inf)
    idx = np.flatnonzero(determined)
    if idx.size == 0 or cl.count < 2:
        return out
    j, rr = jac[cl.order][:, idx], r[cl.order]
    a = np.linalg.pinv(j.T @ j, hermitian=True)
    sizes = np.diff(np.append(cl.starts, j.shape[0]))
    scores = np.zeros((cl.count, idx.size))
    for size in np.unique(sizes):
        which = np.flatnonzero(sizes == size)
        if size == 1:  # H_gg = h_g, a number: no SVD
            jg, rg = j[cl.starts[which]], rr[cl.starts[which]]
            h = np.sum((jg @ a) * jg, axis=1)
            scores[which] = jg * (rg / np.sqrt(np.maximum(1.0 - h, 1e-12)))[:, None]
            continue
        rows = cl.starts[which][:, None] + np.arange(size)[None, :]
        jg, rg = j[rows], rr[rows]  # (c, size, k), (c, size)
        u, sv, wt = np.linalg.svd(jg, full_matrices=False)
        ws = np.swapaxes(wt, -1, -2) * sv[:, None, :]  # W S: (c, k, q)
        # as matrix products: einsum contracts a chain of three or more operands in one loop (k^4 a cluster)
        m = np.swapaxes(ws, -1, -2) @ a @ ws
        mu, ev = np.linalg.eigh(0.5 * (m + np.swapaxes(m, -1, -2)))
        adjust = 1.0 / np.sqrt(np.maximum(1.0 - mu, 1e-12)) - 1.0
        ur = (np.swapaxes(u, -1, -2) @ rg[:, :, None])[:, :, 0]
        corr = (ev @ (adjust[:, :, None] * (np.swapaxes(ev, -1, -2) @ ur[:, :, None])))[:, :, 0]
        scores[which] = (np.swapaxes(jg, -1, -2) @ rg[:, :, None])[:, :, 0] + (ws @ corr[:, :, None])[:, :, 0]
    meat = scores.T @ scores
    out[np.ix_(idx, idx)] = a @ meat @ a
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Uncertainty:
    """How the stated errors were made: ``method`` ('sandwich', 'jackknife', 'bootstrap' or 'model'), the
    clusters, the textbook (model-based, Jacobian) and the robust standard errors per parameter, their ratio,
    whether the robust ones are the stated ones (``applied``) and why, in words."""

    method: str
    clusters: int
    cluster_by: str
    textbook: Mapping[str, float | None]
    robust: Mapping[str, float | None]
    applied: bool = False
    reason: str = ""
    dof: int = 0
    seconds: float | None = None  # the resampling's refits
    failed: int = 0  # refits that did not converge (excluded)
    textbook_t: float = _Z975  # the textbook interval's quantile (t with n - k dof without sigma)
    unbiased: Mapping[str, float | None] = dataclasses.field(default_factory=dict)  # CR2 stderr: the test's
    # the sandwich's delete-one-cluster steps (clusters x step_names), their leverage, the parameters some cluster
    # alone determines, and which clusters' steps are exact refits (brdffit._judge._resample.refit_influential)
    steps: np.ndarray | None = None
    leverage: np.ndarray | None = None
    step_names: tuple[str, ...] = ()
    blind: tuple[str, ...] = ()
    refitted: int = 0

    @property
    def inflation(self) -> dict[str, float | None]:
        """robust / textbook standard error per parameter (None where either is undefined)."""
        out = {}
        for k, t in self.textbook.items():
            rob = self.robust.get(k)
            out[k] = None if (t is None or rob is None or not t > 0 or not math.isfinite(rob)) else rob / t
        return out

    def to_json(self) -> dict[str, Any]:
        from ._results import _num

        return {"method": self.method, "clusters": self.clusters, "cluster_by": self.cluster_by, "dof": self.dof,
                "applied": self.applied, "reason": self.reason,
                "inflation": {k: _num(v) for k, v in self.inflation.items()},
                "textbook_stderr": {k: _num(v) for k, v in self.textbook.items()},
                "robust_stderr": {k: _num(v) for k, v in self.robust.items()},
                "cr2_stderr": {k: _num(v) for k, v in self.unbiased.items()},
                "seconds": _num(self.seconds), "failed_refits": self.failed, "exact_refits": self.refitted}

    def describe(self, keys: tuple[str, ...] = ()) -> str:
        """One sentence for the summary: which error bars are stated, and how much the misfit inflated them."""
        if self.method == "model":
            return "error bars: the textbook (Jacobian) ones, which assume the model describes the data"
        what = {"sandwich": "cluster-robust (CR3 sandwich)", "jackknife": "delete-one-cluster jackknife",
                "bootstrap": "cluster bootstrap"}[self.method]
        head = f"error bars: {what} over {self.clusters} clusters ({self.cluster_by}), t with {self.dof} dof"
        if self.refitted:
            head += f"; {self.refitted} influential cluster{'s' if self.refitted > 1 else ''} refitted exactly"
        elif self.method == "sandwich" and self.applied and self.leverage is not None:
            heavy = int(np.sum(self.leverage > LEVERAGE_REFIT))
            if heavy:
                head += f"; {heavy} influential cluster{'s' if heavy > 1 else ''} linearised, not refitted"
        if self.seconds is not None:
            head += f", {self.seconds:.3g} s of refits"
        if self.failed:
            head += f" ({self.failed} refits did not converge and were left out)"
        infl = {k: v for k, v in self.inflation.items() if v is not None and (not keys or k in keys)}
        big = sorted(infl.items(), key=lambda kv: -kv[1])[:4]
        ratio = ", ".join(f"{k} x{v:.3g}" for k, v in big)
        if self.applied:
            return f"{head}: the misfit inflated the textbook errors ({ratio}); {self.reason}"
        return f"{head}: {self.reason}" + (f" (robust/textbook: {ratio})" if ratio else "")
