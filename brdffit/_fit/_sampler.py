"""The sampler of posterior fits: emcee's ensemble sampler, differential-evolution moves by default, the
jitted log-probability, the chain's length from its autocorrelation time, the summary and the linear draws
(brdffit._judge._mcmc starts it from a judged least-squares fit).

References:
    Foreman-Mackey, D., Hogg, D. W., Lang, D. & Goodman, J. (2013). emcee: the
    MCMC hammer. PASP 125, 306-312.
    Goodman, J. & Weare, J. (2010). Ensemble samplers with affine invariance.
    Comm. App. Math. Comp. Sci. 5(1), 65-80.
    ter Braak, C. J. F. (2006). A Markov chain Monte Carlo version of the genetic algorithm
    differential evolution. Statistics and Computing 16, 239-249.

The log-probability is jitted and vmapped over walkers (emcee's
``vectorize=True``), converted to NumPy once per call. Walkers start in a
small ball around the least-squares optimum. The chain runs until it is
longer than ``tau_factor`` integrated autocorrelation times and tau has
settled (changed by < 1 %), up to ``max_steps``; burn-in is 2 tau_max and
thinning tau_min / 2 (emcee's documented recipe).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ._objective import (
    _full_residual,
    linear_gram_logdet,
    linear_normal_matrices,
    project_natural,
)
from ._priors import Prior
from ._results import FitResult

CHECK_EVERY = 250
LINEAR_DRAW_BLOCK = 128  # posterior draws whose kd, ks are drawn in one vmapped call


def de_moves():
    """Differential-evolution proposals (ter Braak 2006), brdffit's default moves.

    Measured on the MgO blinn posterior: tau 13 steps against 43 for emcee's stretch move, 3-5x the
    effective samples per second at equal walkers (bench/results.json); in the calibration
    (bench/calibration.py, 100 data sets) the same coverage and interval widths as the stretch move
    (within 0.02), at 3.0 s a fit. Without emcee's snooker move, which in emcee 3.1.6 is biased: on an
    exact 4-D Gaussian (32 walkers, 20 000 steps) it alone gives standard deviations 9-11 % too small
    and the usual 0.8/0.2 DE/snooker mixture 1.2 % too small, while DE alone and stretch are right
    within 0.5 % (its snooker direction ``delta / sqrt(|delta|)`` is not a unit vector).
    """
    import emcee  # here, not at import: it imports scipy.stats (0.7 s), which a least-squares fit never needs

    return emcee.moves.DEMove()


def _log_prob_batch(spec, names: tuple, priors: tuple, infer_noise: bool, marginal: bool, walkers, centre, stretch,
                    data, geom, fixed, grid=None):
    """Log posterior (up to a constant) for a batch of walkers.

    ``marginal``: kd and ks are integrated out analytically (flat priors within their bounds): for fixed
    nonlinear parameters the likelihood is Gaussian in them, so the marginal is the projected chi^2 (at the
    bounded optimum) and the volume factor -1/2 log det of their normal matrix (Laplace, exact when no
    bound is active).

    ``centre``, ``stretch`` (sampling space, one per parameter): the likelihood is evaluated at
    centre + (u - centre) / stretch, which widens the posterior by ``stretch`` about the least-squares optimum
    (the curvature adjustment, brdffit._judge._uncertainty.posterior_stretch; 1: the plain posterior).
    ``grid``: a spectral file's :class:`brdffit._fit._objective.ChannelGrid` (``data`` laid out on it), or None."""
    prior = dict(zip(names, priors))
    lows = jnp.array([p.space_bounds[0] for p in priors])
    highs = jnp.array([p.space_bounds[1] for p in priors])
    n = jnp.sum(data.weight > 0)

    def one(u):
        inside = jnp.all((u >= lows) & (u <= highs))
        safe = jnp.where(inside, u, 0.5 * (lows + highs))
        safe = jnp.where(stretch == 1.0, safe, centre + (safe - centre) / stretch)
        params = {**fixed, **{k: prior[k].to_natural(safe[i]) for i, k in enumerate(names) if k != "noise"}}
        if marginal:
            r = project_natural(spec, data, geom, fixed, params, grid)[1]
            chi2 = jnp.sum(r * r) + linear_gram_logdet(spec, data, geom, params, grid)
        else:
            r = _full_residual(spec, data, geom, params)
            chi2 = jnp.sum(r * r)
        if infer_noise:
            s = prior["noise"].to_natural(safe[names.index("noise")])
            ll = -0.5 * chi2 / (s * s) - n * jnp.log(s)
        else:
            ll = -0.5 * chi2
        return jnp.where(inside & jnp.isfinite(ll), ll, -jnp.inf)

    return jax.vmap(one)(walkers)


@dataclasses.dataclass(frozen=True)
class _Statics:
    """The log-probability's compile-time arguments, hashed once: jit hashes its static arguments at every call,
    and a model's hash walks the whole model (0.2 ms a call, 1.1 s of a 31-channel file's 5500 calls)."""

    values: tuple
    digest: int = dataclasses.field(init=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "digest", hash(self.values))

    def __hash__(self) -> int:
        return self.digest


@functools.partial(jax.jit, static_argnums=(0,))
def _log_prob_flat(statics: _Statics, walkers, centre, stretch, *leaves):
    """Jitted once per model, priors and shapes; the data come as flat arrays, which makes each of
    emcee's many calls cheaper to dispatch than passing the pytrees."""
    spec, names, priors, infer_noise, marginal, treedef = statics.values
    data, geom, fixed, grid = jax.tree_util.tree_unflatten(treedef, leaves)
    return _log_prob_batch(spec, names, priors, infer_noise, marginal, walkers, centre, stretch, data, geom, fixed,
                           grid)


def _log_prob_factory(spec, data, fixed, names, priors: dict[str, Prior], infer_noise: bool, marginal: bool,
                      centre=None, stretch=None, grid=None):
    """emcee's vectorised log-probability: NumPy walkers in, NumPy values out, one conversion per call."""
    leaves, treedef = jax.tree_util.tree_flatten((data, data.geometry, fixed, grid))
    leaves = [jnp.asarray(x) for x in leaves]  # on the device once, not at every call
    static = _Statics((spec, tuple(names), tuple(priors[k] for k in names), infer_noise, marginal, treedef))
    ones = np.ones(len(names))
    centre = jnp.asarray(ones if centre is None else centre, dtype=leaves[0].dtype)
    stretch = jnp.asarray(ones if stretch is None else stretch, dtype=leaves[0].dtype)
    return lambda walkers: np.asarray(_log_prob_flat(static, walkers, centre, stretch, *leaves))




def _describe_moves(moves) -> str:
    pairs = moves if isinstance(moves, (list, tuple)) else [(moves, 1.0)]
    pairs = [p if isinstance(p, tuple) else (p, 1.0) for p in pairs]
    return ", ".join(f"{type(mv).__name__} {w:g}" for mv, w in pairs)


def _backend(path: str | None, resume: bool, n_walkers: int, ndim: int):
    if path is None:
        if resume:
            raise ValueError("--resume needs a checkpoint: give --report DIR (or checkpoint=PATH)")
        return None, 0
    p = Path(path)
    if resume and not p.exists():
        raise ValueError(f"{p}: no checkpoint to resume from")
    p.parent.mkdir(parents=True, exist_ok=True)
    import emcee

    backend = emcee.backends.HDFBackend(str(p))
    if resume:
        done = backend.iteration
        if backend.shape != (n_walkers, ndim):
            raise ValueError(f"{p}: the checkpoint has {backend.shape} walkers x dims, this fit needs {(n_walkers, ndim)}")
        return backend, done
    backend.reset(n_walkers, ndim)
    return backend, 0


def _ball_centre(lsq: FitResult, names, priors) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares optimum in sampling space (kept off the bounds) and a tenth of its standard errors."""
    centre, spread = [], []
    for k in names:
        lo, hi = priors[k].space_bounds
        if k == "noise":
            value = math.sqrt(2 * lsq.cost / max(lsq.n_samples - lsq.n_params, 1))
            c, s = priors[k].to_space(max(value, 1e-300)), 0.01
        else:
            e = lsq.estimates[k]
            c = priors[k].to_space(e.value)
            se = e.stderr if e.stderr is not None and math.isfinite(e.stderr) else 1e-3 * max(abs(e.value), 1e-3)
            s = 0.1 * abs(priors[k].to_space(e.value + se) - c)  # a tenth of the lsq standard error, mapped
        width = hi - lo
        centre.append(min(max(c, lo + 1e-3 * width), hi - 1e-3 * width))
        spread.append(min(max(s, 1e-8 * width), 1e-2 * width))
    return np.array(centre), np.array(spread)


def _initial_ball(lsq: FitResult, names, priors, n_walkers, rng):
    centre, spread = _ball_centre(lsq, names, priors)
    ball = centre + spread * rng.standard_normal((n_walkers, len(names)))
    lo = np.array([priors[k].space_bounds[0] for k in names])
    hi = np.array([priors[k].space_bounds[1] for k in names])
    return np.clip(ball, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during sampling: ``step`` is how many steps the chain (and its checkpoint, if any) holds."""

    def __init__(self, step: int):
        super().__init__(f"interrupted at step {step}")
        self.step = step


def _run(sampler, state, done, max_steps, tau_factor, progress):
    """Sample in blocks until N > tau_factor * tau and tau has settled, or max_steps. Ctrl-C (SIGINT, in the main
    thread) ends the run between two steps, so that the checkpoint holds whole steps: :class:`Interrupted`."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return _sample(sampler, state, done, max_steps, tau_factor, progress, lambda: False)
    asked = []
    previous = signal.signal(signal.SIGINT, lambda *_: asked.append(True))
    try:
        return _sample(sampler, state, done, max_steps, tau_factor, progress, lambda: bool(asked))
    finally:
        signal.signal(signal.SIGINT, previous)


def _sample(sampler, state, done, max_steps, tau_factor, progress, stop):
    from tqdm import tqdm

    old_tau = np.inf
    converged, tau = False, None
    with tqdm(total=max_steps, initial=done, desc="mcmc", unit="step", disable=not progress, leave=False) as bar:
        while sampler.iteration < max_steps:
            block = min(CHECK_EVERY, max_steps - sampler.iteration)
            steps = sampler.sample(state, iterations=block, progress=False)
            for state in steps:  # noqa: B007 - the last state continues the next block
                if stop():
                    raise Interrupted(int(sampler.iteration))
            bar.update(block)
            tau = sampler.get_autocorr_time(tol=0)
            if np.all(np.isfinite(tau)) and np.all(sampler.iteration > tau_factor * tau) and np.all(
                    np.abs(old_tau - tau) < 0.01 * tau):
                converged = True
                break
            old_tau = tau
    return converged, np.asarray(tau)


def _piles_against(u: np.ndarray, bound: float, upper: bool, bins: int = 10) -> bool:
    """Whether the posterior's density (in sampling space) at a prior bound is at least half its peak.

    A histogram from the far 0.5 % quantile to the bound: the bin touching the
    bound holding >= half the fullest bin's count means the mode is at the
    bound, so a symmetric interval would mislead and a one-sided bound is right.
    Ten bins, not more: with 20 the edge bin of the aluminium n posterior (density
    falling gently to the bound, edge/peak near 0.5) flipped the verdict between
    chains of different seeds (0.47 and 0.55); with 10 both give 0.58-0.61.
    """
    far = np.quantile(u, 0.005 if upper else 0.995)
    if far == bound:
        return True
    counts, _ = np.histogram(u, bins=np.linspace(min(far, bound), max(far, bound), bins + 1))
    edge = counts[-1] if upper else counts[0]
    return bool(edge >= 0.5 * counts.max())


def _summary(chain_space: np.ndarray, natural: np.ndarray, names, priors, tau, acceptance):
    """Per-parameter posterior summary in natural units, with one-sided bounds where the posterior piles up."""
    import arviz as az  # imported here: ArviZ is slow to import and chatty

    out = {}
    for i, k in enumerate(names):
        x = natural[..., i].reshape(-1)
        q = np.quantile(x, [0.025, 0.05, 0.16, 0.5, 0.84, 0.95, 0.975])
        u = chain_space[..., i].reshape(-1)
        lo, hi = priors[k].space_bounds
        bound = None
        at_upper, at_lower = _piles_against(u, hi, upper=True), _piles_against(u, lo, upper=False)
        if at_upper and not at_lower:
            bound = {"side": "lower", "value": float(q[1]),
                     "text": f"{k} > {q[1]:.4g} at 95 % (the posterior runs to the prior's upper bound {priors[k].upper:g})"}
        elif at_lower and not at_upper:
            bound = {"side": "upper", "value": float(q[5]),
                     "text": f"{k} < {q[5]:.4g} at 95 % (the posterior runs to the prior's lower bound {priors[k].lower:g})"}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ess = float(az.ess(np.ascontiguousarray(natural[..., i].T)))  # (walkers, draws)
        out[k] = {"mean": float(x.mean()), "median": float(q[3]), "std": float(x.std(ddof=1)),
                  "q2.5": float(q[0]), "q16": float(q[2]), "q84": float(q[4]), "q97.5": float(q[6]),
                  "ess": ess, "tau": float(tau[i]), "acceptance": float(acceptance), "prior": priors[k].describe(),
                  "one_sided": bound}
    return out


def _linear_draws(spec, data, fixed, names, natural, infer_noise, rng, widen=None,
                  grid=None) -> tuple[list[str], np.ndarray]:
    """kd, ks for each posterior draw of the nonlinear parameters: from their conditional Gaussian
    N(beta_hat, G^-1) per channel (G the weighted normal matrix), kept inside their bounds by rejection
    (a draw still outside after 32 tries takes the bounded optimum). ``widen``: name -> factor on a
    parameter's spread about its conditional optimum (the curvature adjustment; 1 when absent)."""
    linear = [n for n, _, _ in spec.linear]
    lower = np.array([lo for _, lo, _ in spec.linear])
    upper = np.array([hi for _, _, hi in spec.linear])
    flat = natural.reshape(-1, natural.shape[-1])
    keys = [k for k in names if k != "noise"]
    cols = np.asarray(flat[:, [names.index(k) for k in keys]])  # sliced on the host: one block a call, no eager ops
    scale = flat[:, names.index("noise")] if infer_noise else np.ones(len(flat))
    # in blocks of draws: each draw's projection holds the whole data set (a 44 609-sample file, 6000 draws at once:
    # 45 GB); every block but the last has one shape, so one compilation
    n_draws = cols.shape[0]
    padded = np.concatenate([cols, np.repeat(cols[-1:], -n_draws % LINEAR_DRAW_BLOCK, axis=0)])
    geom = data.geometry  # once: built eagerly, op by op, it cost 18 ms a block (229 blocks on a 31-channel file)
    parts = [_conditional_linear(spec, tuple(keys), data, geom, fixed, padded[i:i + LINEAR_DRAW_BLOCK], grid)
             for i in range(0, padded.shape[0], LINEAR_DRAW_BLOCK)]
    betas = np.concatenate([np.asarray(b) for b, _ in parts])[:n_draws]  # (draws, C, k)
    grams = np.concatenate([np.asarray(g) for _, g in parts])[:n_draws]  # (draws, C, k, k)
    cov = np.linalg.inv(grams + 1e-13 * np.trace(grams, axis1=-2, axis2=-1)[..., None, None] * np.eye(len(linear)))
    cov *= (scale**2)[:, None, None, None]
    chol = np.linalg.cholesky(0.5 * (cov + np.swapaxes(cov, -1, -2)))
    out = betas.copy()
    pending = np.ones(betas.shape[:2], bool)
    labels = spec.channels.labels
    factor = np.array([[(widen or {}).get(f"{n}[{c}]", 1.0) for n in linear] for c in labels])  # (C, k)
    for _ in range(32):
        trial = betas + factor * np.einsum("dcij,dcj->dci", chol, rng.standard_normal(betas.shape))
        ok = pending & np.all((trial >= lower) & (trial <= upper), axis=-1)
        out[ok] = trial[ok]
        pending &= ~ok
        if not pending.any():
            break
    extra_names = [f"{n}[{c}]" for n in linear for c in labels]
    draws = np.stack([out[:, j, i] for i in range(len(linear)) for j in range(len(labels))], axis=-1)
    return extra_names, draws.reshape(natural.shape[:-1] + (len(extra_names),))


@functools.partial(jax.jit, static_argnums=(0, 1))
def _conditional_linear(spec, keys, data, geom, fixed, cols, grid=None):
    def one(row):
        params = {**fixed, **{k: row[i] for i, k in enumerate(keys)}}
        solved = project_natural(spec, data, geom, fixed, params, grid)[0]
        beta = jnp.stack([jnp.stack([solved[f"{n}[{c}]"] for n, _, _ in spec.linear]) for c in spec.channels.labels])
        return beta, linear_normal_matrices(spec, data, geom, params, grid)

    return jax.vmap(one)(cols)


def _linear_summary(names, draws, acceptance) -> dict:
    out = {}
    flat = draws.reshape(-1, draws.shape[-1])
    for i, k in enumerate(names):
        x = flat[:, i]
        q = np.quantile(x, [0.025, 0.16, 0.5, 0.84, 0.975])
        out[k] = {"mean": float(x.mean()), "median": float(q[2]), "std": float(x.std(ddof=1)), "q2.5": float(q[0]),
                  "q16": float(q[1]), "q84": float(q[3]), "q97.5": float(q[4]), "ess": math.nan, "tau": math.nan,
                  "acceptance": float(acceptance), "prior": "flat within its bounds (integrated analytically)",
                  "one_sided": None}
    return out
