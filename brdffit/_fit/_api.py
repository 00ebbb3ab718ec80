"""``fit``: one entry for both methods, above least squares and MCMC (neither imports the other)."""

from __future__ import annotations

from .._data._measurements import Measurements
from .._models._model import Model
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
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose 'lsq' or 'mcmc'")
    return METHODS[method](measurements, model, **options)
