"""Posterior fits (MCMC): started from a judged least-squares fit, whose stated errors set the posterior's curvature
adjustment (brdffit._judge._uncertainty.posterior_stretch), then sampled (brdffit._fit._sampler, which says how).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from .._data._channels import DEFAULT_PER_CHANNEL
from .._data._measurements import Measurements
from .._fit._noise import noise_sigma
from .._fit._objective import _make_spec, channel_grid, channels_of
from .._fit._priors import Prior, priors_for
from .._fit._problem import pack
from .._fit._residuals import NOISE_MODEL, check_kind, default_kind
from .._fit._results import Diagnostics, FitError, FitResult, ParameterEstimate, Posterior
from .._fit._sampler import (
    _backend,
    _ball_centre,
    _describe_moves,
    _initial_ball,
    _linear_draws,
    _linear_summary,
    _log_prob_factory,
    _run,
    _summary,
    de_moves,
)
from .._models._names import model as make_model
from ._lsq import fit_many
from ._uncertainty import posterior_stretch


def fit_mcmc(
    measurements: Measurements,
    model,
    *,
    residual: str | None = None,
    fixed: Mapping[str, float] | None = None,
    priors: Mapping[str, Prior | tuple] | None = None,
    cosine_weight: bool = False,
    seed: int = 0,
    n_walkers: int | None = None,
    max_steps: int = 20000,
    tau_factor: float = 50.0,
    checkpoint: str | None = None,
    resume: bool = False,
    progress: bool = False,
    throw: bool = False,
    lsq: FitResult | None = None,
    per_channel=DEFAULT_PER_CHANNEL,
    moves=None,
    integrate_linear: bool | None = None,
) -> FitResult:
    """Sample the posterior of ``model``'s parameters given ``measurements``.

    Likelihood: Gaussian on the chosen residuals (brdffit._residuals); with
    sigma in the file and the absolute residual, sigma is the noise; otherwise
    a noise scale 'noise' is inferred jointly. Priors: brdffit._priors, per
    parameter, overridable with ``priors``. The returned FitResult has
    method 'mcmc', medians as values, posterior std as stderr, 95 % intervals
    (one-sided where the posterior piles against a prior bound), and in
    ``posterior`` (:class:`brdffit.Posterior`) the summary, the diagnostics and the least-squares
    result it started from. ``result.posterior.samples`` holds the thinned
    samples (natural units) for plots; it is not written to JSON. Several
    channels are sampled jointly, as in least squares (``per_channel``); a
    prior given for 'kd' applies to every 'kd[...]'. ``moves``: emcee's moves,
    default :func:`de_moves` (differential evolution); ``emcee.moves.StretchMove()``
    is emcee's own default. ``integrate_linear``: integrate kd and ks out analytically and draw them
    afterwards (default: when several channels are fitted jointly).
    """
    m = make_model(model)
    fixed = dict(fixed or {})
    kind = check_kind(residual) if residual is not None else default_kind(measurements.sigma is not None)
    lsq = lsq or fit_many([measurements], m, residual=kind, fixed=fixed, cosine_weight=cosine_weight,
                          per_channel=per_channel)[0]
    anchor = lsq  # the likelihood's own optimum, about which a misfit widens the posterior
    if kind == NOISE_MODEL:
        # the likelihood's sigma is the noise model the least-squares fit estimated (plugged in, not sampled)
        measurements = measurements.replace(sigma=noise_sigma(measurements, lsq))
        kind = "absolute"
        if lsq.uncertainty is not None and lsq.uncertainty.applied:
            # under misfit the weighted optimum differs from the reported fit (the floor-weighted fallback) by many
            # textbook errors, and the adjustment would multiply that offset: widen about the likelihood's optimum
            anchor = fit_many([measurements], m, residual="absolute", fixed=fixed, cosine_weight=cosine_weight,
                              per_channel=per_channel)[0]
    spec = _make_spec(m, kind, measurements.quantity, fixed, {}, 0, 0.0, channels=channels_of([measurements], per_channel))
    infer_noise = not (kind == "absolute" and measurements.sigma is not None)
    # several channels: kd and ks (one pair per channel) are integrated out, so a 31-channel file samples
    # the few nonlinear parameters only, at about the cost of one channel (their draws follow the chain)
    linear_kind = kind in ("absolute", "relative", "e1", "ngan")  # residuals linear in kd, ks
    if integrate_linear and not (linear_kind and spec.linear and spec.channels.joint):
        raise ValueError("integrate_linear applies to a joint fit of several channels with kd or ks free and a "
                         f"residual linear in them (not {kind!r})")
    marginal = (spec.channels.joint if integrate_linear is None else integrate_linear) and bool(spec.linear) \
        and linear_kind
    linear_names = {e for n, _, _ in spec.linear for e in spec.channels.names_of(n)}
    sampled = [k for k in spec.free_names if not (marginal and k in linear_names)]
    names = sampled + (["noise"] if infer_noise else [])
    parameters = {q.name: q for q in spec.model.parameters}
    prior = priors_for(names, priors, parameters)
    data = jax.tree_util.tree_map(lambda x: x[0], pack([measurements], kind, spec.quantity, cosine_weight,
                                                             channels=spec.channels))
    fixed_j = {k: jnp.asarray(v) for k, v in fixed.items()}
    widen, adjustment = posterior_stretch(lsq, spec.free_names, anchor)
    stretch = np.array([widen.get(k, 1.0) for k in names])
    centre = _ball_centre(anchor, names, prior)[0]
    grid = None  # a spectral file on its (channels x directions) grid: the basis once per direction
    if marginal and (laid := channel_grid(spec, data)) is not None:
        data, grid = laid
    log_prob = _log_prob_factory(spec, data, fixed_j, names, prior, infer_noise, marginal, centre, stretch, grid)
    ndim = len(names)
    n_walkers = n_walkers or max(32, 2 * (4 * ndim // 2))
    n_sampled = ndim
    rng = np.random.default_rng(seed)
    backend, done = _backend(checkpoint, resume, n_walkers, ndim)
    moves = de_moves() if moves is None else moves
    import emcee

    sampler = emcee.EnsembleSampler(n_walkers, ndim, log_prob, vectorize=True, backend=backend,
                                    parameter_names=None, moves=moves)
    sampler.random_state = np.random.RandomState(seed).get_state()  # emcee's public seed for its moves
    state = None if done else _initial_ball(anchor, names, prior, n_walkers, rng)
    converged, tau = _run(sampler, state if state is not None else sampler.get_last_sample(), done, max_steps,
                          tau_factor, progress)
    n_steps = sampler.iteration
    tau_max = float(np.max(tau)) if np.all(np.isfinite(tau)) else float(n_steps)
    burn = int(min(2 * tau_max, n_steps // 2))
    thin = max(1, int(0.5 * np.min(tau))) if np.all(np.isfinite(tau)) else 1
    chain = sampler.get_chain(discard=burn, thin=thin)  # (draws, walkers, ndim) in sampling space
    natural = np.stack([np.asarray(prior[k].to_natural(chain[..., i])) for i, k in enumerate(names)], axis=-1)
    acceptance = float(np.mean(sampler.acceptance_fraction))
    summary = _summary(chain, natural, names, prior, tau, acceptance)
    if marginal:
        # kd, ks conditional on where the likelihood was evaluated, their spread widened as theirs
        at = np.where(stretch == 1.0, chain, centre + (chain - centre) / stretch)
        where = np.stack([np.asarray(prior[k].to_natural(at[..., i])) for i, k in enumerate(names)], axis=-1)
        extra_names, extra_draws = _linear_draws(spec, data, fixed_j, names, where, infer_noise, rng, widen, grid)
        summary.update(_linear_summary(extra_names, extra_draws, acceptance))
        natural = np.concatenate([natural, extra_draws], axis=-1)
        names = names + extra_names
        prior.update({k: priors_for([k], parameters=parameters)[k] for k in extra_names})  # their bounds, for the intervals below
    estimates, notes = {}, []
    for k in spec.all_names:
        if k in fixed:
            estimates[k] = ParameterEstimate(float(fixed[k]), None, None, fixed=True)
            continue
        s = summary[k]
        if s["one_sided"]:
            b = s["one_sided"]
            ci = (b["value"], prior[k].upper) if b["side"] == "lower" else (prior[k].lower, b["value"])
            notes.append(b["text"])
            estimates[k] = ParameterEstimate(s["median"], s["std"], ci, note=b["text"])
        else:
            estimates[k] = ParameterEstimate(s["median"], s["std"], (s["q2.5"], s["q97.5"]))
    if converged:
        message = (f"converged: {n_steps} steps x {n_walkers} walkers, longer than {tau_factor:g} autocorrelation "
                   f"times (tau_max {tau_max:.1f}); acceptance {acceptance:.2f}")
    else:
        message = (f"NOT converged: the chain reached max_steps = {max_steps} before it was {tau_factor:g} "
                   f"autocorrelation times long (tau_max {tau_max:.1f}); raise max_steps or continue with --resume")
        warnings.warn(message, RuntimeWarning, stacklevel=2)
    if not 0.15 <= acceptance <= 0.7:
        notes.append(f"acceptance fraction {acceptance:.2f} is outside 0.15-0.7: the sampler is mixing poorly")
    flat = natural.reshape(-1, natural.shape[-1])
    corr = np.corrcoef(flat.T) if flat.shape[1] > 1 else np.ones((1, 1))
    ess_min = float(min(s["ess"] for s in summary.values() if math.isfinite(s["ess"])))
    diagnostics = Diagnostics(n_steps, n_walkers, burn, thin, tau_max, tau_factor, acceptance, converged, ess_min, seed,
                              infer_noise, n_sampled, marginal, _describe_moves(moves))
    result = FitResult(
        model=m.name, method="mcmc", converged=converged and lsq.converged, message=message, estimates=estimates,
        n_samples=lsq.n_samples, residual=lsq.residual, rmse=lsq.rmse, rmse_rel=lsq.rmse_rel,
        relative_meaningful=lsq.relative_meaningful, cost=lsq.cost, aic=lsq.aic,
        unexplained=lsq.unexplained, noise=lsq.noise, adequate=lsq.adequate,
        bic=lsq.bic, chi2_dof=lsq.chi2_dof, correlation=corr, correlation_names=tuple(names),
        warnings=tuple(notes), quantity=lsq.quantity, source=measurements.source, channels=lsq.channels,
        components=m.components_form, fixed=lsq.fixed, metadata=lsq.metadata,
        posterior=Posterior(summary, diagnostics, {k: summary[k]["prior"] for k in names}, flat, tuple(names), chain, lsq,
                            adjustment),
    )
    if throw and not result.converged:
        raise FitError(message)
    return result
