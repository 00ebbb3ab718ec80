"""Resampled error bars: the delete-one-cluster jackknife and the cluster (pairs) bootstrap, every refit of
every problem run as one batch through ``fit_many`` (the refits are independent problems).

The clusters are those of the sandwich (brdffit._fit._sandwich.clusters_of): the incidence directions.
Jackknife: V = (G - 1)/G sum_g (theta_(g) - mean)^2 over the G fits that each leave one cluster out
(Efron & Stein 1981; for few clusters it is the exact form that CR3 linearises). Bootstrap: the standard
deviation over fits to G clusters drawn with replacement (Cameron, Gelbach & Miller 2008). Both are stated
with t at G - 1 degrees of freedom and never below the textbook error.

References:
    Efron, B. & Stein, C. (1981). The jackknife estimate of variance. Ann. Statist. 9, 586-596.
    Cameron, A. C., Gelbach, J. B. & Miller, D. L. (2008). Bootstrap-based improvements for inference with
    clustered errors. Rev. Econ. Stat. 90, 414-427.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from .._data._measurements import Measurements
from .._fit._results import FitResult
from .._fit._sandwich import LEVERAGE_REFIT, Uncertainty, clusters_of, jackknife_covariance
from ._uncertainty import apply

REFIT_BATCH_ELEMENTS = 20_000_000  # samples x parameters of one chunk of refits (the Jacobians' memory, ~160 MB)


def _subsets(m: Measurements, method: str, n_boot: int, rng: np.random.Generator) -> tuple[list[Measurements], object]:
    cl = clusters_of(m)
    members = np.split(cl.order, cl.starts[1:])
    g = cl.count
    if method == "jackknife":
        picks = [[j for j in range(g) if j != d] for d in range(g)]
    else:
        picks = rng.integers(0, g, size=(n_boot, g)).tolist()
    return [m.select(np.concatenate([members[j] for j in row])) for row in picks], cl


def resample(ms: Sequence[Measurements], results: Sequence[FitResult], refit: Callable[..., list[FitResult]],
             method: str, n_boot: int, seed: int, layout) -> list[FitResult]:
    """``results`` with the stated errors from the refits of ``method`` ('jackknife' or 'bootstrap')."""
    rng = np.random.default_rng(seed)
    jobs: list[Measurements] = []
    spans: list[tuple[int, int, object] | None] = []
    for m, r in zip(ms, results):
        if not r.converged or clusters_of(m).count < 2:
            spans.append(None)
            continue
        subsets, cl = _subsets(m, method, n_boot, rng)
        spans.append((len(jobs), len(subsets), cl))
        jobs += subsets
    t0 = time.perf_counter()
    if jobs:
        k = max(r.n_params for r in results)
        chunk = max(1, min(256, REFIT_BATCH_ELEMENTS // max(1, max(len(x) for x in jobs) * k)))
        fits = refit(jobs, chunk_size=chunk)
    else:
        fits = []
    seconds = time.perf_counter() - t0
    bounds = {k: (tr.lower, tr.upper) for k, tr in layout.transforms.items()}
    out = []
    for r, span in zip(results, spans):
        base = r.uncertainty
        if span is None:
            why = "the fit did not converge" if not r.converged else "fewer than 2 clusters"
            u = dataclasses.replace(base, method=method, applied=False,
                                    reason=f"no {method}: {why}; the textbook errors are stated")
            out.append(r.replace(uncertainty=u, estimates=apply(r.estimates, u, bounds)))
            continue
        lo, count, cl = span
        ok = [f for f in fits[lo:lo + count] if f.converged and all(math.isfinite(v) for v in f.params.values())]
        names = [k for k, e in r.estimates.items() if not e.fixed]
        g = cl.count
        robust: dict[str, float | None] = {}
        if len(ok) >= 2:
            vals = np.array([[f.params[k] for k in names] for f in ok])
            if method == "jackknife":
                spread = np.sqrt((len(ok) - 1) / len(ok) * np.sum((vals - vals.mean(axis=0)) ** 2, axis=0))
            else:
                spread = np.std(vals, axis=0, ddof=1)
            robust = {k: float(s) for k, s in zip(names, spread)}
        else:
            robust = dict.fromkeys(names)
        failed = count - len(ok)
        how = "one cluster left out each" if method == "jackknife" else "clusters drawn with replacement"
        reason = f"{len(ok)} refits ({how}) give the stated errors, never below the textbook ones"
        u = Uncertainty(method, g, cl.by, base.textbook if base else {}, robust, applied=True, reason=reason,
                        dof=g - 1, seconds=seconds, failed=failed, textbook_t=base.textbook_t if base else 1.96)
        out.append(r.replace(uncertainty=u, estimates=apply(r.estimates, u, bounds)))
    return out



def refit_influential(ms: Sequence[Measurements], results: Sequence[FitResult], refit: Callable[..., list[FitResult]],
                      layout) -> list[FitResult]:
    """The sandwich with exact delete-one refits for its influential clusters (one batch for every problem):
    ``refit(subsets, their wholes, the wholes' fits, chunk size)``, each by the whole's own path, started at the
    whole's optimum.

    CR3's step for cluster g is one Gauss-Newton step from the optimum; when g holds most of the information in
    some direction (leverage near 1: one grazing incidence that alone shows the Fresnel rise, say) the model's
    curvature makes that step overshoot: on an RGL satin film CR3 gave c3 +- 0.025 where the exact jackknife
    gives +- 0.010. Those clusters' steps are replaced by the refits' own change; the others stay linearised."""
    jobs, wholes, parents, where = [], [], [], []
    for i, (m, r) in enumerate(zip(ms, results)):
        u = r.uncertainty
        if u is None or u.method != "sandwich" or u.steps is None or not (r.converged and u.applied):
            continue
        heavy = np.flatnonzero(u.leverage > LEVERAGE_REFIT)
        if heavy.size:
            cl = clusters_of(m)
            members = np.split(cl.order, cl.starts[1:])
            for g in heavy:
                jobs.append(m.select(np.sort(np.concatenate(members[:g] + members[g + 1:]))))
                wholes.append(m)
                parents.append(r)
                where.append((i, int(g)))
    if not jobs:
        return list(results)
    t0 = time.perf_counter()
    k = max(r.n_params for r in results)
    fits = refit(jobs, wholes, parents, max(1, min(256, REFIT_BATCH_ELEMENTS // max(1, max(len(x) for x in jobs) * k))))
    seconds = time.perf_counter() - t0
    bounds = {k: (tr.lower, tr.upper) for k, tr in layout.transforms.items()}
    out = list(results)
    for i in sorted({i for i, _ in where}):
        r, u = out[i], out[i].uncertainty
        steps, done, failed = u.steps.copy(), 0, 0
        for (j, g), f in zip(where, fits):
            if j != i:
                continue
            if f.converged and all(math.isfinite(f.params[nm]) for nm in u.step_names):
                steps[g] = [f.params[nm] - r.params[nm] for nm in u.step_names]
                done += 1
            else:
                failed += 1
        names = [k for k, e in r.estimates.items() if not e.fixed]
        idx = np.array([names.index(nm) for nm in u.step_names], dtype=np.int64)
        blind = () if failed == 0 else u.blind  # the clusters that alone determined a parameter were refitted
        cov = jackknife_covariance(steps, idx, np.array([nm in blind for nm in u.step_names]), len(names))
        robust = {nm: (math.sqrt(cov[j, j]) if math.isfinite(cov[j, j]) else None) for j, nm in enumerate(names)}
        new = dataclasses.replace(u, robust=robust, steps=steps, blind=blind, refitted=done, failed=failed,
                                  seconds=seconds)
        base = {k: e if e.fixed else dataclasses.replace(
            e, stderr=u.textbook.get(k, e.stderr),
            note=None if (e.note or "").startswith(f"{k} is undetermined once the misfit") else e.note)
            for k, e in r.estimates.items()}
        out[i] = r.replace(uncertainty=new, estimates=apply(base, new, bounds))
    return out
