"""The noise model's passes: weighted least squares alternating with the estimate of the noise (brdffit._noise).

Pass 0 weights by the floor alone (least squares in the detector's units) with the full search; each later pass
weights by the noise model estimated from the previous pass's residuals and predictions and continues from the
previous pass's optimum (no search), unless that moved a nonlinear parameter by more than three of its errors (out
of its basin, by the rule of brdffit._judge._basins): then the new weights may favour another basin, and that problem
is searched again (docs/conventions.md §5d).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import numpy as np

from .._data._measurements import Measurements
from .._fit._assemble import _layout, _result, _results, unexplained_fraction
from .._fit._batch import _run_batch, optimum_as_starts
from .._fit._family import Route
from .._fit._noise import MAX_PASSES, NoiseModel, estimate_batch, floor_scale, log_likelihood_terms
from .._fit._objective import Spec
from .._fit._residuals import NOISE_MODEL
from .._fit._results import FitResult
from .._fit._solve import Search, Solution
from .._fit._stacked import stacked_standard_errors
from ._adequacy import judge
from ._basins import SAME_BASIN

CLEARLY_BETTER = 1.25  # the floor-weighted fit replaces an inadequate weighted one if it leaves 1/1.25 of its misfit
SIGNAL_LOST = 2.0  # ... and an adequate one if it leaves half of its misfit (the weights took the signal for noise)
# A continuation that stayed within SAME_BASIN of its standard errors stayed in its basin: searching again from the
# grid is for those that left it. Measured (1024 varied mgo problems under blinn, no sigma): at one error 353 were
# searched again and none found an optimum lower by more than 6e-15 of its cost; at three, about 7 %. Every real
# file that searched again at one error moved by more than four.
SEARCH_AGAIN = SAME_BASIN
FOUND_LOWER = 1e-9  # the search's optimum replaces the continuation's if its cost is lower by this fraction (else
# the two are one optimum, to rounding)


def noise_model_fits(spec: Spec, ms: Sequence[Measurements], fixed, cosine_weight, chunk_size, dtype, grid, groups,
                      progress, via: Route | None = None, uncertainty: str = "sandwich",
                      starts: Sequence[Search] | None = None, length: int | None = None,
                      directions: int = 0, ahead: list | None = None,
                      before_judging: Callable[[], None] | None = None) -> list[FitResult]:
    """Weighted least squares alternating with the noise model's estimate (brdffit._noise) until it settles.

    Pass 0 weights by the floor alone (least squares in the detector's units) and searches (or, given ``starts``,
    continues from them: a refit of a subset from its whole's optimum); each later pass weights by the noise model
    estimated from the previous pass's residuals and predictions and continues from its optimum, searching again
    where the weights moved it far (module docstring). ``length``, ``directions``: every problem padded to them
    (brdffit._fit._batch). ``ahead``: pass 0's chunks, already dispatched (of :func:`weighted_by_floor` ``ms``);
    ``before_judging``: called when the passes are done, before the results are judged (brdffit._fit._batch.
    in_groups dispatches the next group's pass 0 there)."""
    labels = spec.channels.labels if spec.channels.joint else ("all",)
    floors, plain = weighted_by_floor(spec, ms)
    index = [spec.channels.index_of(x) for x in ms]
    raws = _run_batch(spec, plain, fixed, cosine_weight, chunk_size, dtype, grid, groups, progress, via, starts=starts,
                      length=length, directions=directions, ahead=ahead)
    floor_weighted = list(raws)
    # a family member's passes search again each time (below), unless its first pass continued from given starts
    # (select's rescue of a candidate from the best one's optimum): then they continue, as every other fit's do
    every_pass_searches = via is not None and starts is None
    weighted, used, first = list(plain), [None] * len(ms), [None] * len(ms)
    researched = [None] * len(ms)  # the last pass that searched again (the weights moved the optimum far), and
    # whether that search found a lower optimum than the continuation
    todo = list(range(len(ms)))
    for n_pass in range(1, MAX_PASSES + 1):
        models = estimate_batch([ms[i].values_of(spec.quantity) for i in todo],
                                [raws[i].fitted[:len(ms[i])] for i in todo], [floors[i] for i in todo],
                                [index[i] for i in todo], labels, n_pass)
        fresh = dict(zip(todo, models))
        for i in todo:
            first[i] = first[i] or fresh[i]
        todo = [i for i in todo if not fresh[i].close_to(used[i], raws[i].fitted[:len(ms[i])], floors[i], index[i])]
        if not todo or n_pass == MAX_PASSES:
            break
        for i in todo:
            used[i] = fresh[i]
            f = raws[i].fitted[:len(ms[i])]
            sigma = ms[i].sigma_from(used[i].sigma(f, floors[i], index[i]), spec.quantity)
            weighted[i] = plain[i].replace(sigma=sigma)
        if every_pass_searches:  # a misfit candidate's weights move it far, and a continuation followed by a search
            # cost select's family fits 40 % more than the search alone (measured)
            again = _run_batch(spec, [weighted[i] for i in todo], fixed, cosine_weight, chunk_size, dtype, grid,
                               groups, route=via)
        else:  # continue from the previous pass's optimum; search again only where the weights moved it far
            again = _run_batch(spec, [weighted[i] for i in todo], fixed, cosine_weight, chunk_size, dtype, grid,
                               groups, route=via, starts=optimum_as_starts(spec, [raws[i] for i in todo]),
                               length=length, directions=directions)
            moved = list(np.flatnonzero(_moved(spec, [raws[i] for i in todo], again, [len(ms[i]) for i in todo])))
            if moved:
                searched = _run_batch(spec, [weighted[todo[k]] for k in moved], fixed, cosine_weight, chunk_size,
                                      dtype, grid, groups, route=via, length=length, directions=directions)
                for k, raw in zip(moved, searched):
                    n = len(ms[todo[k]])
                    # the search can end in a worse basin than the continuation (a local search from the grid's
                    # ranking: 6 of 228 aluminium problems under blinn, by up to 52 % in cost): the lower one stands
                    found = _cost_of(raw, n) < _cost_of(again[k], n) * (1 - FOUND_LOWER)
                    researched[todo[k]] = (n_pass, found)
                    if found:
                        again[k] = raw
        for i, raw in zip(todo, again):
            raws[i] = raw
    if before_judging is not None:
        before_judging()
    results = []
    layout = _layout(spec)
    fits = _results(spec, weighted, raws, fixed, len(grid), layout, uncertainty)
    for i, x in enumerate(weighted):
        noise = dataclasses.replace(used[i], settled=i not in todo)
        f = raws[i].fitted[:len(x)]
        r = judge(ms[i], _with_noise(spec, x, fits[i], noise, f, "every" if every_pass_searches else researched[i]), f)
        # Keep the weighted fit only if it also reproduces the signal. When the model does not describe the data,
        # no weighting is 'right', and the weighted fit trades the highlight's energy for the many dim samples
        # (measured on the Cornell paints: 38-50 % unexplained noise-weighted, 6-11 % with the floor alone). When
        # the verdict says it does, the noise model may still have taken a misfit for noise: under a near-mirror
        # lobe that carries most of the signal, a proportional noise b > 1 weights the peak out, and the fit
        # leaves twice the floor-weighted fit's share of the signal or more.
        limit = CLEARLY_BETTER if r.adequate is False else SIGNAL_LOST
        f_floor = floor_weighted[i].fitted[:len(x)]
        if unexplained_fraction(x, spec.quantity, f_floor) < r.unexplained / limit:
            # built without sigma, so that its covariance scales by its residuals' own variance
            plain_fit = _result(spec, plain[i].replace(sigma=None), floor_weighted[i], fixed, len(grid), layout,
                                uncertainty)
            sigma = ms[i].sigma_from(first[i].sigma(f_floor, floors[i], index[i]), spec.quantity)
            kept = _with_noise(spec, plain[i].replace(sigma=sigma), plain_fit,
                               dataclasses.replace(first[i], applied=False), f_floor)
            why = ("" if r.adequate is False else
                   ", less than half: its weights left the highlight, which carries most of the signal, too little "
                   "weight")
            note = (f"the noise-model-weighted fit leaves {100 * r.unexplained:.3g} % of the signal unexplained "
                    f"(c.f. {100 * plain_fit.unexplained:.3g} % weighted by the floor alone{why}): the floor-weighted "
                    "fit, which reproduces the measured signal, is reported")
            r = judge(ms[i], kept.replace(warnings=kept.warnings + (note,)), f_floor)
        results.append(r)
    return results


def weighted_by_floor(spec: Spec, ms: Sequence[Measurements]) -> tuple[list[float], list[Measurements]]:
    """Each problem's noise floor, and the problem weighted by it alone (a constant detector noise): pass 0, least
    squares in the detector's units."""
    floors = [floor_scale(x, spec.quantity) for x in ms]
    return floors, [x.replace(sigma=x.sigma_from(s, spec.quantity)) for x, s in zip(ms, floors)]


def _moved(spec: Spec, before: Sequence[Solution], after: Sequence[Solution], ns: Sequence[int]) -> np.ndarray:
    """Whether each continuation moved a nonlinear parameter by more than SEARCH_AGAIN of its (textbook) standard
    errors: then the new weights may favour another basin, and the problem is searched again (every problem's errors
    stacked)."""
    names = list(spec.free_names)
    picked = [names.index(name) for name, _ in spec.nonlinear]
    if not after or not picked:
        return np.zeros(len(after), dtype=bool)
    estimate = np.stack([np.asarray(a.estimate) for a in after])
    se = stacked_standard_errors([a.jacobian for a in after], [a.residual for a in after], ns)[:, picked]
    step = np.abs(estimate[:, picked] - np.stack([np.asarray(b.estimate) for b in before])[:, picked])
    return ~np.all(np.isfinite(estimate), axis=1) | np.any(~np.isfinite(se) | (step > SEARCH_AGAIN * se), axis=1)


def _cost_of(raw: Solution, n: int) -> float:
    """The weighted sum of squares at a solution (its ``n`` real samples); +inf when not finite."""
    cost = float(np.sum(np.asarray(raw.residual)[:n] ** 2))
    return cost if math.isfinite(cost) else math.inf


def _with_noise(spec: Spec, x: Measurements, r: FitResult, noise: NoiseModel, f: np.ndarray,
                researched: tuple[int, bool] | str | None = None) -> FitResult:
    """``r`` (fitted values ``f``) as a fit under the noise model: its name, the likelihood with the estimated
    sigma in AIC/BIC. ``researched``: the pass that searched again and whether it found a lower optimum; "every"
    where every pass searched (a family member)."""
    rss = float(np.sum(((x.values_of(spec.quantity) - f) / x.sigma_of(spec.quantity)) ** 2))
    k = r.n_params + noise.n_params
    m2ll = rss + log_likelihood_terms(x.sigma_of(spec.quantity))  # -2 log L with the estimated sigma
    notes = r.warnings + (() if noise.settled else (
        f"the noise model had not settled after {MAX_PASSES} passes (the weights still changing by more than 2 % somewhere): "
        "the weights, and so the uncertainties, are approximate",))
    passes = f"{noise.passes} pass" + ("es" if noise.passes > 1 else "")
    if noise.passes > 1:
        if researched is None:
            passes += " (the later ones continuing from the previous optimum)"
        elif researched == "every":
            passes += " (each searching again, in its family's program)"
        else:
            n_pass, found = researched
            passes += (f" (the later ones continuing from the previous optimum; pass {n_pass} searched again, its "
                       "weights having moved the optimum by more than three of its errors: "
                       + ("the search found a lower optimum)" if found else "the continuation's optimum stood)"))
    return r.replace(residual=NOISE_MODEL, noise=noise, aic=m2ll + 2 * k, bic=m2ll + k * math.log(len(x)),
                     warnings=notes, message=f"{r.message}; noise model estimated in {passes}")
