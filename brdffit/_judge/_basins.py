"""``search="thorough"``: every local optimum within a few percent of the best cost, with its parameters.

The default search (the grid of starts, three short runs, the best continued) picks one basin. Where two basins
have close costs — aluminium under Blinn's real-n Fresnel: n ≈ 4.5 with a larger ks, and n > 100 with a smaller
one — which one it picks can turn on small changes. The thorough search continues every point of the start grid
(at most :data:`MAX_STARTS`, evenly spread) to its own optimum on all the data, under the same weights as the
fit, in one batch; the optima are grouped into basins (nonlinear parameters within :data:`SAME_BASIN` of each
other, in the fit's standard errors: a flat direction, like a metal's n, is one basin however far its optima
spread), and those within :data:`NEAR` of the best cost are listed with the gap to the fit's own.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .._data._measurements import Measurements
from .._fit._batch import _run_batch, batch_width
from .._fit._objective import Spec
from .._fit._results import BASINS_NEAR as NEAR
from .._fit._solve import Search, _start_grid

MAX_STARTS = 64
SAME_BASIN = 3.0  # optima whose nonlinear parameters all lie within 3 of the fit's standard errors: one basin


def weighted_for_fit(m: Measurements, r) -> Measurements:
    """``m`` with the weights ``r`` was fitted under: the file's sigma, or the noise model's estimate."""
    if r.noise is None:
        return m
    from .._fit._noise import noise_sigma

    return m.replace(sigma=noise_sigma(m, r))


def basins(spec: Spec, m: Measurements, r, fixed: Mapping[str, float], cosine_weight: bool, chunk_size: int,
           dtype) -> tuple[dict, ...]:
    """The basins within NEAR of the best cost found from every start, best first; each with its cost relative
    to ``r``'s, its parameters, and whether it is ``r``'s own basin."""
    grid, _ = _start_grid(spec)
    if not spec.nonlinear or len(grid) < 2:
        return ()
    pick = np.unique(np.linspace(0, len(grid) - 1, min(MAX_STARTS, len(grid))).round().astype(int))
    data = weighted_for_fit(m, r)
    zero = np.zeros((), dtype=np.int64)
    names = list(spec.free_names)
    nonlinear = [names.index(n) for n, _ in spec.nonlinear]
    # the fit's own optimum continued too, last: its cost under exactly these weights is the reference
    own_u = np.array([float(tr.to_unconstrained(r.params[n])) for n, tr in spec.nonlinear])
    own_u = np.where(np.isfinite(own_u), own_u, grid[0])
    starts = [Search(np.asarray(u, dtype=float), zero, np.ones((), dtype=np.int64), np.ones((), dtype=np.int64))
              for u in [grid[i] for i in pick] + [own_u]]
    raws = _run_batch(spec, [data] * len(starts), fixed, cosine_weight, batch_width(len(starts), chunk_size), dtype,
                      grid, None, starts=starts)
    n = len(data)
    found = []
    for raw in raws:
        est = np.asarray(raw.estimate, dtype=float)
        res = np.asarray(raw.residual, dtype=float)[:n]
        if not (np.all(np.isfinite(est)) and np.all(np.isfinite(res))):
            continue
        found.append((0.5 * float(res @ res), est))
    if not found:
        return ()
    own_cost, own = (found[-1][0], found[-1][1][nonlinear]) if len(found) == len(raws) else (None, None)
    if own is None:
        own = np.array([r.params[names[j]] for j in nonlinear])
    found.sort(key=lambda x: x[0])
    best = found[0][0]
    textbook = r.uncertainty.textbook if r.uncertainty is not None else {}
    transforms = [tr for _, tr in spec.nonlinear]
    # compared in the solver's unconstrained space (n: logarithmic), where a metal's n > 100 and a dielectric's
    # n ~ 4 lie apart, with the fit's standard error mapped there
    scale = np.array([_mapped_error(tr, r.params[names[j]], textbook.get(names[j]) or r.stderr.get(names[j]))
                      for tr, j in zip(transforms, nonlinear)])

    def unconstrained(x: np.ndarray) -> np.ndarray:
        return np.array([float(tr.to_unconstrained(v)) for tr, v in zip(transforms, x)])

    def same(a: np.ndarray, b: np.ndarray) -> bool:
        ua, ub = unconstrained(a), unconstrained(b)
        ok = np.isfinite(ua) & np.isfinite(ub)
        return bool(np.all(np.where(ok, np.abs(ua - ub) <= SAME_BASIN * scale + 1e-9, np.isclose(a, b))))

    if own_cost is None:
        own_cost = next((cost for cost, est in found if same(est[nonlinear], own)), None)
    groups: list[tuple[float, np.ndarray]] = []
    for cost, est in found:
        if cost > best * (1 + NEAR) + 1e-300:
            break
        if not any(same(est[nonlinear], g[1][nonlinear]) for g in groups):
            groups.append((cost, est))
    reference = own_cost if own_cost is not None else best
    def gap(cost: float) -> float:
        g = (cost - reference) / abs(reference) if reference else 0.0
        return 0.0 if abs(g) < 1e-9 else g  # one basin's optima agree to the solver's tolerance, not to the last ulp

    return tuple({"cost": cost, "cost_vs_fit": gap(cost),
                  "params": {k: float(v) for k, v in zip(names, est)}, "is_fit": same(est[nonlinear], own)}
                 for cost, est in groups)


def _mapped_error(tr, value: float, se) -> float:
    """A standard error in natural units mapped to the unconstrained space (inf when there is none)."""
    if se is None or not np.isfinite(se) or se <= 0:
        return UNDETERMINED
    u = float(tr.to_unconstrained(value))
    steps = [abs(float(tr.to_unconstrained(v)) - u) for v in (value + se, value - se)
             if tr.lower < v < tr.upper]
    steps = [s for s in steps if np.isfinite(s)]
    return min(steps) if steps else UNDETERMINED


UNDETERMINED = 0.5  # the unconstrained distance that separates basins where the fit states no finite error
