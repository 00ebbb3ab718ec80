"""The noise model of real goniophotometers: an additive detector floor plus a proportional part.

    sigma_i^2 = (a s_i)^2 + (b f_i)^2

f_i is the model's prediction (not the noisy datum, which may be zero or negative), a the floor in
detector units (value x cos(theta_o): a detector collects BRDF x cos(theta_o), so a constant detector
floor is a / cos(theta_o) in BRDF), b the relative part (source flicker, speckle, calibration). Both are
estimated per channel, since a spectrometer's floor depends on the wavelength.

Estimation: for fixed residuals the negative log-likelihood
    sum_i r_i^2 / sigma_i^2 + log sigma_i^2
is profiled over a (a^2 = mean(r^2 / (s^2 + rho^2 f^2)) given rho = b / a), then minimised over log rho
on a grid (0.5 decades), then by golden section between the best point's neighbours (exact zeros left out: a
clamp, not noise). The fit alternates weighted least squares with this estimate (generalized least squares with an
estimated variance function: Carroll & Ruppert 1988, chapter 2) until the weights settle (every sigma within
2 % between passes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .._data._measurements import Measurements, unique_rows

MAX_PASSES = 5  # weighted passes at most; two or three usually settle (Carroll & Ruppert's advice)
SETTLED = 0.02  # relative change of every sample's sigma between passes below which the weights have settled
_LOG_RHO = np.linspace(-4.0, 10.0, 29)  # rho * max(f / s) from 1e-4 (floor only) to 1e10 (proportional only)
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_GOLDEN_STEPS = 16  # 1 decade x 0.618^18 (with the two first points): 2e-4 decades, 4e-4 in rho


def floor_scale(m: Measurements, quantity: str) -> np.ndarray:
    """s_i: a detector floor of 1 in ``quantity`` units (1/cos(theta_o) for BRDF, cos(theta_i)/cos(theta_o) for
    intensity), computed without cancellation near grazing."""
    s = 1.0 / m.cos_theta_o
    return s * m.cos_theta_i if quantity == "intensity" else s


@dataclasses.dataclass(frozen=True)
class NoiseModel:
    """Estimated noise: ``floor[c]`` (a, in detector units) and ``proportional[c]`` (b) for each channel label."""

    channels: tuple[str, ...]
    floor: tuple[float, ...]
    proportional: tuple[float, ...]
    passes: int = 0
    settled: bool = True
    applied: bool = True  # False: estimated, but the reported fit is unweighted (brdffit._judge._noise_passes)

    def sigma(self, f: np.ndarray, s: np.ndarray, index: np.ndarray) -> np.ndarray:
        a, b = np.asarray(self.floor)[index], np.asarray(self.proportional)[index]
        return np.sqrt((a * s) ** 2 + (b * f) ** 2)

    def close_to(self, other: NoiseModel | None, f: np.ndarray, s: np.ndarray, index: np.ndarray) -> bool:
        """Whether the weights have settled: every sample's sigma under ``self`` within SETTLED of ``other``'s at
        the predictions ``f``. The weights, not a and b: on a few hundred samples the floor and the proportional
        part trade along a ridge of the likelihood, a and b wander by more than 2 % a pass while the weights do
        not (200-sample problems: half had not 'settled' after five passes)."""
        if other is None:
            return False
        mine, theirs = self.sigma(f, s, index), other.sigma(f, s, index)
        return bool(np.all(np.abs(mine - theirs) <= SETTLED * theirs))

    @property
    def n_params(self) -> int:
        return 2 * len(self.floor)

    def to_json(self) -> dict[str, Any]:
        rows = {c: {"floor": a, "proportional": b} for c, a, b in zip(self.channels, self.floor, self.proportional)}
        return {"model": "sigma^2 = (floor / cos(theta_o))^2 + (proportional * f)^2 (floor in detector units, "
                         "value x cos(theta_o))", "channels": rows, "passes": self.passes, "settled": self.settled,
                "weights": "the noise model" if self.applied else
                "the floor alone: the model does not describe the data, and the floor-weighted fit reproduces the "
                "signal better"}

    def describe(self) -> str:
        if len(self.floor) == 1:
            return f"noise: floor {self.floor[0]:.3g} (detector units), proportional {100 * self.proportional[0]:.3g} %"
        a, b = np.asarray(self.floor), np.asarray(self.proportional)
        return (f"noise per channel: floor {a.min():.3g}-{a.max():.3g} (detector units), proportional "
                f"{100 * b.min():.3g}-{100 * b.max():.3g} %")


def estimate_one(r: np.ndarray, f: np.ndarray, s: np.ndarray) -> tuple[float, float]:
    """Maximum-likelihood (a, b) for residuals ``r`` of predictions ``f`` with floor scales ``s``."""
    a, b = _estimate_rows(r[None] ** 2, f[None] ** 2, s[None] ** 2, np.ones((1, r.size), dtype=bool))
    return float(a[0]), float(b[0])


def _estimate_rows(r2: np.ndarray, f2: np.ndarray, s2: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(a, b) per row of padded (G, N) squared residuals, predictions and floor scales (``mask``: the real
    samples): the profile likelihood over rho = b / a on a grid of log rho (and rho = 0), then a golden-section
    search between the best grid point's neighbours (1 decade -> 2e-4 decades), every row at once. Against the
    former 0.1-decade grid refined three times (208 profile points a row, not 49): the same likelihood to 3e-5 on
    300 varied problems, and better where b is the whole noise (b had been computed from the floored a)."""
    count = mask.sum(axis=1)
    # in units of the floor: sigma^2 / (a s)^2 = 1 + rho^2 q^2 with q = f / s. The padding (q = t = 0) then adds
    # nothing to either sum without a mask, and sum(log s^2), the same at every rho, is left out of the profile.
    s2 = np.where(mask, s2, 1.0)
    q2 = np.where(mask, f2 / s2, 0.0)
    t = np.where(mask, r2 / s2, 0.0)
    width = r2.shape[1]
    q_max = np.sqrt(np.max(q2, axis=1, initial=0.0))
    q_max = np.where(q_max > 0, q_max, 1.0)
    log_q = np.log10(q_max)[:, None]
    divisor = np.maximum(count, 1)[:, None]

    def profile(log_rho, zero=None):  # (G, R) -> (G, R) negative log-likelihoods (less sum(log s^2)) and a^2 (a
        # column of rho = 0 first where ``zero``), in blocks of about 2**22 numbers
        rho2 = 10.0 ** (2.0 * (log_rho - log_q))
        if zero is not None:
            rho2 = np.concatenate([np.zeros((len(rho2), 1)), rho2], axis=1)
        nll, a2 = np.empty(rho2.shape), np.empty(rho2.shape)
        step = max(1, (1 << 22) // max(width * rho2.shape[1], 1))
        for lo in range(0, rho2.shape[0], step):
            sl = slice(lo, lo + step)
            w = rho2[sl, :, None] * q2[sl, None, :]
            w += 1.0
            a2[sl] = np.einsum("grn,gn->gr", 1.0 / w, t[sl]) / divisor[sl]
            np.log(w, out=w)
            nll[sl] = count[sl, None] * np.log(np.maximum(a2[sl], 1e-300)) + w.sum(axis=2)
        return nll, a2

    grid = np.broadcast_to(_LOG_RHO, (len(r2), _LOG_RHO.size))
    nll = profile(grid, zero=True)[0]
    floor_only = nll[:, 0]
    j = np.argmin(nll[:, 1:], axis=1)
    lo = _LOG_RHO[np.maximum(j - 1, 0)]
    hi = _LOG_RHO[np.minimum(j + 1, _LOG_RHO.size - 1)]
    # golden section on [lo, hi] (the profile is smooth on the grid's scale: one minimum between the neighbours)
    c, d = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    fc, fd = (profile(x[:, None])[0][:, 0] for x in (c, d))
    for _ in range(_GOLDEN_STEPS):
        left = fc < fd  # the minimum lies in [lo, d]
        hi, lo = np.where(left, d, hi), np.where(left, lo, c)
        c_new, d_new = np.where(left, hi - _GOLDEN * (hi - lo), d), np.where(left, c, lo + _GOLDEN * (hi - lo))
        f_new = profile(np.where(left, c_new, d_new)[:, None])[0][:, 0]
        fc, fd = np.where(left, f_new, fd), np.where(left, fc, f_new)
        c, d = c_new, d_new
    best = np.where(fc < fd, c, d)
    use_zero = floor_only <= np.minimum(fc, fd)
    rho = np.where(use_zero, 0.0, 10.0 ** (best - log_q[:, 0]))
    a2 = profile(best[:, None], zero=True)[1]
    a2 = np.where(use_zero, a2[:, 0], a2[:, 1])
    # exact data (no noise): keep sigma positive, at a level far below any real noise
    tiny = 1e-12 * np.sqrt(np.sum(q2, axis=1) / np.maximum(count, 1)) + 1e-300
    a = np.where(count > 0, np.maximum(np.sqrt(a2), tiny), 1.0)
    return a, np.where(count > 0, rho * np.sqrt(a2), 0.0)  # b from the profile's own a (not the kept-positive one)


def _estimate_groups(rs: Sequence[np.ndarray], fs: Sequence[np.ndarray], ss: Sequence[np.ndarray]):
    """(a, b) of each group of residuals ``rs[i]``, predictions ``fs[i]`` and floor scales ``ss[i]``, on one padded
    array (:func:`_estimate_rows`)."""
    width = max((r.size for r in rs), default=1) or 1
    r2, f2, s2 = (np.zeros((len(rs), width)) for _ in range(3))
    mask = np.zeros((len(rs), width), dtype=bool)
    for i, (r, f, s) in enumerate(zip(rs, fs, ss)):
        r2[i, :r.size], f2[i, :r.size], s2[i, :r.size], mask[i, :r.size] = r * r, f * f, s * s, True
    return _estimate_rows(r2, f2, s2, mask)


def _groups_of(y: np.ndarray, index: np.ndarray, n_labels: int) -> list[np.ndarray]:
    """Each channel's samples, values that are exactly 0 left out (unless a channel has nothing else): an instrument
    that clamps its readings at 0, or subtracts a dark level and clamps, reports them, and their residual -f is the
    clamp, not the noise. Counted as noise, 40 % zeros under a near-mirror lobe gave a proportional noise b = 1.26
    (true 0.02): every misfit at the peak was then 'noise', and the fit was judged adequate."""
    out = []
    for c in range(n_labels):
        mine = index == c
        if np.any(mine & (y != 0)):
            mine &= y != 0
        out.append(np.flatnonzero(mine))
    return out


def estimate(y: np.ndarray, f: np.ndarray, s: np.ndarray, index: np.ndarray, labels: Sequence[str],
             passes: int = 0, settled: bool = True) -> NoiseModel:
    """One (a, b) per channel label (``index`` maps each sample to its label) from the values ``y`` and the
    predictions ``f`` (exact zeros left out: :func:`_groups_of`)."""
    return estimate_batch([y], [f], [s], [index], labels, passes)[0]


def estimate_batch(ys, fs, ss, indices, labels: Sequence[str], passes: int = 0) -> list[NoiseModel]:
    """:func:`estimate` for many problems at once: every (problem, channel) profiled on one padded array, the
    same profile as :func:`estimate_one` (:func:`_estimate_rows`), a few NumPy calls in all rather
    than a few per problem (per problem in a batch of 200-sample fits: 0.8 ms of host work a pass)."""
    rows = [(k, g) for k, (y, index) in enumerate(zip(ys, indices)) for g in _groups_of(y, index, len(labels))]
    a, b = _estimate_groups([ys[k][g] - fs[k][g] for k, g in rows], [fs[k][g] for k, g in rows],
                            [ss[k][g] for k, g in rows])
    out, i = [], 0
    for _ in ys:
        n = len(labels)
        out.append(NoiseModel(tuple(labels), tuple(float(x) for x in a[i:i + n]), tuple(float(x) for x in b[i:i + n]),
                              passes, True))
        i += n
    return out


def log_likelihood_terms(sigma: np.ndarray) -> float:
    """sum log(2 pi sigma^2): the normalisation that chi^2 alone leaves out when sigma is estimated."""
    return float(np.sum(np.log(2 * math.pi * sigma * sigma)))


def noise_sigma(m: Measurements, r, f: np.ndarray | None = None) -> np.ndarray:
    """The sigma of fit ``r``'s noise model at the samples of ``m``, in the units of ``m``'s values (``f``: the
    fit's predictions there, when known)."""
    index = r.channel_index(m)
    f, s = (r.predict(m) if f is None else f), floor_scale(m, r.quantity)
    if r.noise.applied:
        sigma = r.noise.sigma(f, s, index)
    else:  # the fit was weighted by the floor alone: its level per channel from the fit's own residuals
        z = (m.values_of(r.quantity) - f) / s
        level = np.sqrt(np.bincount(index, z * z) / np.maximum(np.bincount(index), 1))
        sigma = level[index] * s
    return m.sigma_from(sigma, r.quantity)


MIN_SCAN = 20  # samples per incidence and channel, at the median, for the neighbours to be close enough
HIGHLIGHT_CONE = 10.0  # degrees from the mirror direction whose differences hold a highlight's curvature
CLIP = 4.0  # pseudo-residuals beyond this many sigma of a first estimate are curvature or outliers, not noise


def neighbour_noise(m: Measurements, quantity: str) -> NoiseModel | None:
    """The noise of ``m`` estimated without any model, from differences between neighbouring samples; None when
    the data are not scans (fewer than MIN_SCAN samples per incidence and channel at the median: scattered
    incidences, whose nearest neighbours differ by the signal's own variation, not by the noise).

    Within each incidence and channel, each sample is compared with the mean of its two nearest outgoing
    directions: for a smooth signal the pseudo-residual e = y - (y1 + y2) / 2 has variance 1.5 sigma^2
    (Gasser, Sroka & Jennen-Steinmetz 1986, Biometrika 73: residual variance by differences). The floor and
    proportional parts are then estimated from the e as from a fit's residuals, robustly to the signal's
    curvature: the samples within HIGHLIGHT_CONE of the mirror direction are left out (across a lobe narrower
    than the sampling, neighbours differ by the lobe, not by the noise: a clear-coated car paint's highlight had
    raised the floor to 394 JND), and so, after a first estimate, are the e beyond CLIP sigma (the curvature left
    elsewhere, and outliers; for Gaussian noise 6e-5 of the samples)."""
    from scipy.spatial import cKDTree

    y = m.values_of(quantity)
    s = floor_scale(m, quantity)
    labels = m.channels or ("all",)
    index = m.channel_codes[1] if m.channels else np.zeros(len(m), dtype=np.int32)
    key = np.round(np.stack([m.theta_i, m.phi_i], axis=1), 2)
    incidence = unique_rows(key)[1]
    group = incidence * len(labels) + index
    sizes = np.bincount(group)
    if np.median(sizes[sizes > 0]) < MIN_SCAN:
        return None
    t, p = np.radians(m.theta_o), np.radians(m.phi_o - m.phi_i)
    vectors = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], axis=1)
    ti = np.radians(m.theta_i)
    cos_mirror = -np.sin(ti) * vectors[:, 0] + np.cos(ti) * vectors[:, 2]
    away = cos_mirror < math.cos(math.radians(HIGHLIGHT_CONE))
    e = np.zeros(len(m))
    local = np.abs(y).astype(float)
    usable = np.zeros(len(m), dtype=bool)
    neighbours: dict[bytes, np.ndarray] = {}  # a spectral file's channels share an incidence's directions: one search
    order = np.argsort(group, kind="stable")
    starts = np.searchsorted(group[order], np.arange(len(sizes) + 1))
    for g in np.flatnonzero(sizes >= 3):
        members = order[starts[g]:starts[g + 1]]
        points = vectors[members]
        near = neighbours.get(points.tobytes())
        if near is None:
            near = neighbours[points.tobytes()] = cKDTree(points).query(points, k=3)[1]
        mean = 0.5 * (y[members[near[:, 1]]] + y[members[near[:, 2]]])
        e[members] = (y[members] - mean) / math.sqrt(1.5)
        local[members] = np.abs(mean)
        usable[members] = True
    takes = []
    for c in range(len(labels)):
        take = np.flatnonzero(usable & away & (index == c))
        if take.size < 3:  # every sample near the mirror direction: nothing else to estimate from
            take = np.flatnonzero(usable & (index == c))
        takes.append(take)
    floors, proportionals = _estimate_groups([e[t] for t in takes], [local[t] for t in takes], [s[t] for t in takes])
    clipped = {}  # then without the e beyond CLIP sigma, every channel at once
    for c, (t, a, b) in enumerate(zip(takes, floors, proportionals)):
        inside = np.abs(e[t]) <= CLIP * np.sqrt((a * s[t]) ** 2 + (b * local[t]) ** 2)
        if 3 <= inside.sum() < inside.size:
            clipped[c] = t[inside]
    if clipped:
        again = _estimate_groups([e[t] for t in clipped.values()], [local[t] for t in clipped.values()],
                                 [s[t] for t in clipped.values()])
        for c, a, b in zip(clipped, *again):
            floors[c], proportionals[c] = a, b
    return NoiseModel(tuple(labels), tuple(float(a) for a in floors), tuple(float(b) for b in proportionals),
                      applied=True)
