"""``fit``: one entry for both methods, above least squares and MCMC (neither imports the other)."""

from __future__ import annotations

import math

from .._data._measurements import Measurements
from .._models._energy import energy
from .._models._model import Model
from .._models._model import model as make_model
from ._lsq import fit_many
from ._mcmc import fit_mcmc
from ._results import FitResult

METHODS = {"lsq": lambda m, model, **o: fit_many([m], model, **o)[0], "mcmc": fit_mcmc}


def fit(
    measurements: Measurements,
    model: str | Model,
    method: str = "lsq",
    **options,
) -> FitResult:
    """Fit one measurement set. ``method``: 'lsq' (:func:`brdffit.fit_many`) or 'mcmc' (:func:`brdffit.fit_mcmc`).

    Options for 'lsq': residual (brdffit._fit._residuals.KINDS; default 'absolute' when the data have
    sigma, else the 'floor-proportional' noise model), fixed {name: value}, bounds {name: (lo, hi)},
    cosine_weight, max_steps, rtol, refine, dtype, per_channel, throw.

    ``check_energy`` (default True): the fitted model's directional albedo over theta_i
    (``result.energy``); a fit that reflects more than it receives anywhere says so in its warnings.
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose 'lsq' or 'mcmc'")
    check = options.pop("check_energy", True)
    r = METHODS[method](measurements, model, **options)
    return with_energy(r) if check else r


def with_energy(r: FitResult) -> FitResult:
    """``r`` with its albedo over theta_i, and a warning when it exceeds 1 (not for a fit that has no finite answer)."""
    if not all(math.isfinite(v) for v in r.params.values()):
        return r
    per = {c: r.channel_params(c) for c in r.channels} if r.channels else {"": r.params}
    e = energy(make_model(r.components or r.model), per)
    return r.replace(energy=e, warnings=r.warnings + (() if e.plausible else (e.verdict(),)))
