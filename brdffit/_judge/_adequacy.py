"""Whether a fitted model describes the data: a verdict on the fit, not on the optimizer (docs/conventions.md section 5).

Judged from the residuals against the noise — sigma from the file, the noise model the fit estimated, or,
for the other residual kinds, the noise model estimated from the fit's residuals here — so it means the
same whichever residual was minimised:

1. **Trivial models.** Against the same sigma, chi^2 of the fit must beat predicting zero and, for a model
   with a specular lobe, Lambert alone (the best kd/pi per channel, weighted).
2. **Structure beyond the noise.** The normalised residuals z = (y - f)/sigma are grouped, in equal-count
   bins, by the angle between the viewing and the mirror direction (within MIRROR_REGION degrees) and, at
   grazing (theta_i or theta_o >= GRAZING degrees), by the steeper of the two, and, towards the source (a
   retro-reflector's lobe), by the angle from the light's direction. In each bin sum(z)/sqrt(count) is N(0, 1) if
   the model is right; one beyond the Bonferroni bound at family level FAMILY_ALPHA means a systematic misfit.
3. **Spectral plausibility.** In a fit of several channels, kd or ks at a bound in every channel.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

from .._data._channels import base_name
from .._data._measurements import Measurements
from .._fit._noise import estimate as estimate_noise
from .._fit._noise import floor_scale
from .._fit._results import FitResult
from .._models._parameters import KD, KS, Parameter, lobe_base

TRY_SECOND_LOBE = "try a second lobe"  # select() reads this: the verdict that makes it try two lobes

MIRROR_REGION = 40.0  # degrees from the mirror direction that the lobe test looks at
GRAZING = 70.0  # degrees: theta_i or theta_o at least this is 'grazing'
FAMILY_ALPHA = 1e-3  # chance that a correct model is called inadequate by the structure test (before correlations)
MIN_BIN = 30  # samples per bin at least
DESCRIBED_NOT = "the model does not describe the data"


def _sigma(m: Measurements, r: FitResult, f: np.ndarray, index: np.ndarray, labels) -> np.ndarray:
    if m.sigma is not None and r.residual == "absolute":
        return m.sigma_of(r.quantity)
    s = floor_scale(m, r.quantity)
    noise = r.noise
    if noise is None:
        noise = estimate_noise(m.values_of(r.quantity), f, s, index, labels)
    return noise.sigma(f, s, index)


def _bin_stats(z: np.ndarray, key: np.ndarray, max_bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Equal-count bins of ``key``: (each bin's sum(z)/sqrt(count), each bin's central key)."""
    n_bins = int(min(max_bins, z.size // MIN_BIN))
    if n_bins < 1:
        return np.zeros(0), np.zeros(0)
    order = np.argsort(key, kind="stable")
    # np.array_split's bins, summed and their medians taken on the sorted keys at once (a loop over bins cost
    # more than the fit of a 200-sample problem in a batch)
    size, extra = divmod(z.size, n_bins)
    counts = np.full(n_bins, size) + (np.arange(n_bins) < extra)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = key[order]
    return (np.add.reduceat(z[order], starts) / np.sqrt(counts),
            0.5 * (k[starts + (counts - 1) // 2] + k[starts + counts // 2]))


def _mirror_angle(m: Measurements) -> np.ndarray:
    """Degrees between the viewing direction and the mirror direction (theta_i, phi_i + 180)."""
    # Vincenty's form of the angle between two directions on the sphere, in NumPy (a verdict needs no JAX
    # computation): atan2 of |cross| and the dot product, accurate near the mirror where arccos is not, without
    # building the vectors (per problem in a batch, np.cross of the unit vectors was 40 % of the verdict)
    ti, to = np.radians(m.theta_i), np.radians(m.theta_o)
    dphi = np.radians(m.phi_o - m.phi_i - 180.0)
    si, ci, so, co = np.sin(ti), np.cos(ti), np.sin(to), np.cos(to)
    cd = np.cos(dphi)
    cross = np.hypot(so * np.sin(dphi), si * co - ci * so * cd)
    return np.degrees(np.arctan2(cross, ci * co + si * so * cd))


def _source_angle(m: Measurements) -> np.ndarray:
    """Degrees between the viewing direction and the light's (Vincenty's form, as for the mirror angle)."""
    ti, to = np.radians(m.theta_i), np.radians(m.theta_o)
    dphi = np.radians(m.phi_o - m.phi_i)
    si, ci, so, co = np.sin(ti), np.cos(ti), np.sin(to), np.cos(to)
    cd = np.cos(dphi)
    cross = np.hypot(so * np.sin(dphi), si * co - ci * so * cd)
    return np.degrees(np.arctan2(cross, ci * co + si * so * cd))


def _at_bound(value: float, p: Parameter) -> bool:
    tol = 1e-6 * max(abs(value), 1.0)
    return value <= p.lower + tol or (math.isfinite(p.upper) and value >= p.upper - tol)


def judge(m: Measurements, r: FitResult, f: np.ndarray | None = None) -> FitResult:
    """``r`` with ``adequate`` set and, when it is False, a warning saying how the model fails and what to try.
    ``f``: the fitted values at ``m``'s samples when the caller has them (else ``r.predict(m)``)."""
    labels = r.channels if r.channels else ("all",)
    index = r.channel_index(m)
    f = r.predict(m) if f is None else np.asarray(f)
    y = m.values_of(r.quantity)
    if not (np.all(np.isfinite(f)) and r.converged):
        return r.replace(adequate=False if not np.all(np.isfinite(f)) else None)
    sigma = _sigma(m, r, f, index, labels)
    z = (y - f) / sigma
    problems: list[str] = []
    chi2 = float(np.sum(z * z))
    chi2_zero = float(np.sum((y / sigma) ** 2))
    w = 1.0 / sigma**2
    lam = np.zeros_like(y)
    for c in range(len(labels)):  # the best Lambert (kd/pi in BRDF, kd cos/pi in intensity) per channel
        sel = index == c
        basis = (m.cos_theta_i[sel] if r.quantity == "intensity" else np.ones(sel.sum())) / math.pi
        kd = float(np.clip(np.sum(w[sel] * basis * y[sel]) / max(np.sum(w[sel] * basis * basis), 1e-300), 0, 1))
        lam[sel] = kd * basis
    chi2_lambert = float(np.sum(((y - lam) / sigma) ** 2))
    has_lobe = any(lobe_base(base_name(k)) == "ks" for k in r.estimates)
    if chi2 >= chi2_zero:
        problems.append(f"the fit is no better than predicting zero (chi^2 {chi2:.4g} against {chi2_zero:.4g})")
    elif has_lobe and chi2 >= chi2_lambert:
        problems.append(f"the fit is no better than Lambert alone (chi^2 {chi2:.4g} against {chi2_lambert:.4g})")
    psi = m.by_direction(_mirror_angle)
    near = psi <= MIRROR_REGION
    graze = (m.theta_o >= GRAZING) | (m.theta_i >= GRAZING)
    lobe_stats, lobe_at = _bin_stats(z[near], psi[near], 20)
    steepest = np.maximum(m.theta_i, m.theta_o)
    graze_stats, graze_at = _bin_stats(z[graze], steepest[graze], 8)
    # towards the source, clearly nearer it than the mirror direction: where a retro-reflector's lobe is
    source = m.by_direction(_source_angle)
    retro = (source <= MIRROR_REGION) & (psi >= 2.0 * source + 10.0)
    retro_stats, retro_at = _bin_stats(z[retro], source[retro], 8)
    n_tests = max(lobe_stats.size + graze_stats.size + retro_stats.size, 1)
    bound = NormalDist().inv_cdf(1 - FAMILY_ALPHA / (2 * n_tests))
    if lobe_stats.size and np.max(np.abs(lobe_stats)) > bound:
        j = int(np.argmax(np.abs(lobe_stats)))
        side = "above" if lobe_stats[j] > 0 else "below"
        problems.append(f"structured residuals around the mirror direction: near {lobe_at[j]:.3g} degrees from it the "
                        f"data lie {side} the model by {abs(lobe_stats[j]):.3g} standard errors (bound {bound:.2f}); "
                        f"{TRY_SECOND_LOBE} (a clear coat over a base), or another distribution")
    if retro_stats.size and np.max(retro_stats) > bound:
        j = int(np.argmax(retro_stats))
        problems.append(f"a lobe back towards the source (retro-reflection): near {retro_at[j]:.3g} degrees from the light's "
                        f"direction the data lie above the model by {retro_stats[j]:.3g} standard errors (bound "
                        f"{bound:.2f}); the data's lobe is not where the model puts it (around the mirror direction), "
                        "and no diffuse + specular model has one there")
    if graze_stats.size and np.max(np.abs(graze_stats)) > bound:
        j = int(np.argmax(np.abs(graze_stats)))
        side = "above" if graze_stats[j] > 0 else "below"
        problems.append(f"structured residuals at grazing: where the steeper of theta_i and theta_o is near {graze_at[j]:.3g} "
                        f"degrees the data lie {side} "
                        f"the model by {abs(graze_stats[j]):.3g} standard errors (bound {bound:.2f}); try another "
                        "shadowing or Fresnel term, or fit a narrower theta range (--max-theta in select)")
    if r.channels:
        for p in (KD, KS):
            values = [e.value for k, e in r.estimates.items() if base_name(k) == p.name and k != p.name and not e.fixed]
            at_bound = [_at_bound(v, p) for v in values]
            if len(values) > 1 and all(at_bound):
                problems.append(f"{p.name} sits at a bound in every channel: the spectrum is not plausible")
    if not problems:
        return r.replace(adequate=True)
    text = f"{DESCRIBED_NOT}: " + "; ".join(problems)
    return r.replace(adequate=False, warnings=(text,) + r.warnings)
