"""The speed-for-accuracy benchmarks behind ``brdffit bench``: brdffit against its peers in one run.

Every timing is after compilation (compile time reported apart), with
``block_until_ready`` inside brdffit's calls, the median of repeats. The ratios
that the targets are stated in (sections ``peers``, ``cli``, ``realdata``) are
medians of interleaved repeats with their range (bench/interleaved.py). Peers
(scipy, lmfit) are optional: a section whose peer is missing says so.
"""

from __future__ import annotations

import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import numpy_reference as ref  # bench/ is on sys.path (brdffit._cli._load_bench, tests/conftest.py)
from family_bench import bench_family
from interleaved import bench_cli, bench_peers, bench_realdata

from brdffit import fit, fit_many, synthesize

TRUTH = {"kd": 0.6, "ks": 1.0, "c3": 0.35, "n": 1.8}
GENERIC_START = [0.5, 1.0, 0.5, 1.5]  # kd, ks, c3, n: what a peer without a grid would start from


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def machine() -> str:
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        model_name = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        model_name = cpu
    return (f"{model_name}, {os.cpu_count()} cores, Python {platform.python_version()}, jax {jax.__version__} "
            f"on {jax.devices()[0].platform} x{len(jax.devices())}")


def _param_error(params: dict, truth=TRUTH) -> float:
    return max(abs(params[k] - v) / abs(v) for k, v in truth.items() if k in params)


def _scipy_fit(m, method: str, start=GENERIC_START):
    from scipy.optimize import least_squares

    cos = ref.cosines(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
    bounds = ([0, 0, 1e-6, 1], [1, np.inf, 1, np.inf]) if method == "trf" else (-np.inf, np.inf)
    return least_squares(lambda p: (m.brdf - ref.blinn_brdf(p, cos)) / m.sigma, start, method=method, bounds=bounds,
                         xtol=1e-12, ftol=1e-12, gtol=1e-12)


# three starts spread over n like brdffit's three ranges of n: the like-for-like multi-start peer
MULTI_STARTS = [[0.5, 1.0, 0.5, 1.3], [0.5, 1.0, 0.5, 2.5], [0.5, 1.0, 0.5, 10.0]]


def _scipy_multistart(m):
    return min((_scipy_fit(m, "trf", start) for start in MULTI_STARTS), key=lambda sol: sol.cost)


def _with_ratios(rows: list[dict]) -> list[dict]:
    """Each brdffit row gains its speed-up over scipy's single-start and three-start trf in the same run."""
    peers = {"x_scipy_trf": "scipy least_squares trf", "x_scipy_trf_3_starts": "scipy least_squares trf, 3 starts"}
    times = {key: next((r["seconds"] for r in rows if r["case"] == case), None) for key, case in peers.items()}
    for r in rows:
        if r["case"].startswith("brdffit"):
            r.update({key: t / r["seconds"] for key, t in times.items() if t is not None})
    return rows


def _lmfit_fit(m):
    import lmfit

    cos = ref.cosines(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
    p = lmfit.Parameters()
    for (k, v), (lo, hi) in zip(zip(("kd", "ks", "c3", "n"), GENERIC_START), ((0, 1), (0, None), (1e-6, 1), (1, None))):
        p.add(k, value=v, min=lo, max=hi if hi is not None else np.inf)
    resid = lambda q: (m.brdf - ref.blinn_brdf([q["kd"], q["ks"], q["c3"], q["n"]], cos)) / m.sigma  # noqa: E731
    return lmfit.minimize(resid, p, method="leastsq", xtol=1e-12, ftol=1e-12)


def bench_single_fit(samples: int, repeats: int) -> list[dict]:
    """One blinn fit of `samples` samples: brdffit (grid + LM) vs scipy trf/lm and lmfit from a generic start."""
    m = synthesize("mgo", pattern="hemisphere", samples=samples, seed=100)
    t0 = time.perf_counter()
    first = fit(m, "blinn")
    first_call = time.perf_counter() - t0
    warm = _median_time(lambda: fit(m, "blinn"), repeats)
    rows = [{"case": f"brdffit lsq float64 ({samples} samples)", "seconds": warm, "compile_s": first_call - warm,
             "param_error": _param_error(first.params), "converged": first.converged}]
    # the default path a user without sigma gets: the noise model's passes (and the same fit's search modes)
    bare = m.replace(sigma=None)
    for search in ("grid", "quick", "thorough"):
        t0 = time.perf_counter()
        r = fit(bare, "blinn", search=search)
        compile_s = time.perf_counter() - t0
        t = _median_time(lambda: fit(bare, "blinn", search=search), repeats)
        label = "default" if search == "grid" else f"search={search}"
        rows.append({"case": f"brdffit lsq, no sigma: {label} (noise model)", "seconds": t, "compile_s": compile_s - t,
                     "param_error": _param_error(r.params), "converged": r.converged, "x_given_sigma": t / warm,
                     "basins": len(r.basins or ())})
    # the same default fit without the visual verdict (which ~40 % of the fit's time goes to): what the solve and
    # the robust errors cost against scipy's bare optimum
    r0 = fit(bare, "blinn", visual=False)
    t = _median_time(lambda: fit(bare, "blinn", visual=False), repeats)
    rows.append({"case": "brdffit lsq, no sigma: default, visual=False", "seconds": t, "x_given_sigma": t / warm,
                 "param_error": _param_error(r0.params), "converged": r0.converged})
    r1 = fit(m, "blinn", refine=1)
    rows.append({"case": "brdffit lsq float64, refine=1", "seconds": _median_time(lambda: fit(m, "blinn", refine=1), repeats),
                 "param_error": _param_error(r1.params), "converged": r1.converged})
    r32 = fit(m, "blinn", dtype="float32")
    rows.append({"case": "brdffit lsq float32", "seconds": _median_time(lambda: fit(m, "blinn", dtype="float32"), repeats),
                 "param_error": _param_error(r32.params), "converged": r32.converged,
                 "agreement_with_float64": _param_error(r32.params, first.params)})
    rs = fit(m, "lambert+trowbridge-reitz+v-groove+schlick")
    rows.append({"case": "brdffit lsq, Schlick instead of exact Fresnel",
                 "seconds": _median_time(lambda: fit(m, "lambert+trowbridge-reitz+v-groove+schlick"), repeats),
                 "param_error": _param_error(rs.params), "converged": rs.converged})
    try:
        for method in ("trf", "lm"):
            sol = _scipy_fit(m, method)
            params = dict(zip(("kd", "ks", "c3", "n"), sol.x))
            rows.append({"case": f"scipy least_squares {method}", "seconds": _median_time(lambda: _scipy_fit(m, method), repeats),
                         "param_error": _param_error(params), "converged": bool(sol.success),
                         "agreement_with_brdffit": _param_error(params, first.params)})
        multi = _scipy_multistart(m)
        params = dict(zip(("kd", "ks", "c3", "n"), multi.x))
        rows.append({"case": "scipy least_squares trf, 3 starts", "seconds": _median_time(lambda: _scipy_multistart(m), repeats),
                     "param_error": _param_error(params), "converged": bool(multi.success),
                     "agreement_with_brdffit": _param_error(params, first.params)})
        lm = _lmfit_fit(m)
        params = {k: lm.params[k].value for k in ("kd", "ks", "c3", "n")}
        rows.append({"case": "lmfit leastsq", "seconds": _median_time(lambda: _lmfit_fit(m), repeats),
                     "param_error": _param_error(params), "converged": bool(lm.success),
                     "agreement_with_brdffit": _param_error(params, first.params)})
    except ImportError as err:
        rows.append({"case": f"peers skipped ({err.name} not installed: pip install 'brdffit[peers]')"})
    return _with_ratios(rows)


def bench_sizes(sizes, repeats: int) -> list[dict]:
    rows = []
    for n in sizes:
        m = synthesize("mgo", pattern="hemisphere", samples=n, seed=n)
        r = fit(m, "blinn")
        rows.append({"case": f"brdffit lsq, {n} samples", "seconds": _median_time(lambda: fit(m, "blinn"), repeats),
                     "param_error": _param_error(r.params), "converged": r.converged})
        try:
            rows.append({"case": f"scipy trf, {n} samples", "seconds": _median_time(lambda: _scipy_fit(m, "trf"), repeats)})
        except ImportError:
            pass
    return rows


def _problems(count: int, samples: int = 200):
    rng = np.random.default_rng(7)
    return [synthesize("mgo", pattern="hemisphere", samples=samples, seed=i,
                       params={"c3": float(rng.uniform(0.1, 0.8)), "n": float(rng.uniform(1.3, 2.5))})
            for i in range(count)]


GRID_POINTS, NONLINEAR = 56, 2  # blinn's start grid (c3 x n) and its nonlinear parameters


def _batched_evaluation_ms(ms) -> float:
    """ms per problem of one jitted, vmapped blinn evaluation over a chunk of 200-sample problems."""
    import jax

    from brdffit import Geometry, model

    m = model("blinn")
    angles = [np.stack([getattr(x, k) for x in ms]) for k in ("theta_i", "phi_i", "theta_o", "phi_o")]
    params = {k: np.full((len(ms), 1), v) for k, v in m.defaults.items()}
    geom = Geometry.from_degrees(*angles)  # the fit computes each problem's geometry once, outside its loops
    f = jax.jit(m.brdf)
    f(params, geom).block_until_ready()
    return _median_time(lambda: f(params, geom).block_until_ready(), 50) / len(ms) * 1e3


def bench_batched(counts, scipy_count: int, refine: int = 3) -> list[dict]:
    """Many problems of 200 samples in one vmapped solve, against a scipy loop over some of them."""
    all_ms = _problems(max(counts))
    chunk = None  # the default (64 problems on a CPU): a vmapped batch advances in lockstep
    rows = []
    # compile every shape first: the chunk, and the second pass's chunk (some of these problems need it)
    fit_many(all_ms[:min(counts)], "blinn", chunk_size=chunk, refine=refine)
    eval_ms = _batched_evaluation_ms(all_ms[:256])
    # every count on the default single thread, the first also on two worker threads (opt-in)
    for count, workers in [(c, 1) for c in counts] + [(counts[0], 2)]:
        ms = all_ms[:count]
        t0 = time.perf_counter()
        rs = fit_many(ms, "blinn", chunk_size=chunk, refine=refine, workers=workers)
        dt = time.perf_counter() - t0
        # the compute floor: the model evaluations this algorithm needs per problem (the grid, and per step one
        # residual and one tangent per nonlinear parameter, at each problem's own step count: no lockstep),
        # at the measured rate of a batched evaluation
        floor = float(np.mean([(GRID_POINTS + r.steps * (1 + NONLINEAR)) * eval_ms for r in rs]))
        c3_error = float(np.median([abs(r.params["c3"] / float(m.metadata["true_c3"]) - 1) for r, m in zip(rs, ms)]))
        threads = "" if workers == 1 else f", workers={workers}"
        rows.append({"case": f"brdffit fit_many, {count} problems x 200 samples (refine={refine}{threads})", "seconds": dt,
                     "per_problem_ms": dt / count * 1e3, "converged": sum(r.converged for r in rs) / count,
                     "median_c3_error": c3_error, "floor_ms": floor, "floor_fraction": floor / (dt / count * 1e3)})
    # the default path without sigma (the noise model), and the quick search, on the same problems: their accuracy
    # against the default search's (a higher unexplained fraction than it: a worse basin)
    count = max(counts) if len(counts) == 1 else counts[0]
    bare = [m.replace(sigma=None) for m in all_ms[:count]]
    by_search = {}
    # the default single thread, and two worker threads (opt-in: one group's host work beside another's solve)
    for search, workers in (("grid", 1), ("grid", 2), ("quick", 1)):
        fit_many(bare[:min(counts)], "blinn", chunk_size=chunk, search=search, workers=workers)  # compiled first
        t0 = time.perf_counter()
        rs = fit_many(bare, "blinn", chunk_size=chunk, search=search, workers=workers)
        dt = time.perf_counter() - t0
        by_search.setdefault(search, rs)
        c3_error = float(np.median([abs(r.params["c3"] / float(m.metadata["true_c3"]) - 1) for r, m in zip(rs, bare)]))
        threads = "" if workers == 1 else f", workers={workers}"
        row = {"case": f"brdffit fit_many, no sigma (noise model), search={search}{threads}, {count} problems x 200 "
                       "samples", "seconds": dt, "per_problem_ms": dt / count * 1e3,
               "converged": sum(r.converged for r in rs) / count, "median_c3_error": c3_error}
        if search != "grid":
            worse = [r.unexplained > g.unexplained * (1 + 1e-6) + 1e-12 for r, g in zip(rs, by_search["grid"])]
            row["worse_than_grid"] = float(np.mean(worse))
        rows.append(row)
    try:
        sub = all_ms[:scipy_count]
        # the median of three passes: one pass of a few seconds varied 2x between runs on a shared machine
        dt = _median_time(lambda: [_scipy_fit(m, "trf") for m in sub], 3)
        rows.append({"case": f"scipy trf loop, {scipy_count} problems (median of 3 passes)", "seconds": dt,
                     "per_problem_ms": dt / scipy_count * 1e3})
        dt3 = _median_time(lambda: [_scipy_multistart(m) for m in sub], 3)
        rows.append({"case": f"scipy trf loop, 3 starts, {scipy_count} problems (median of 3 passes)", "seconds": dt3,
                     "per_problem_ms": dt3 / scipy_count * 1e3})
        for r in rows:
            if r["case"].startswith("brdffit"):
                r["x_scipy_trf"] = dt / scipy_count * 1e3 / r["per_problem_ms"]
                r["x_scipy_trf_3_starts"] = dt3 / scipy_count * 1e3 / r["per_problem_ms"]
    except ImportError:
        pass
    return rows


def bench_model_choice(repeats: int) -> list[dict]:
    """blinn vs blinn-phong on data that need the full model (mgo) and data that do not (blinn-phong-made)."""
    rows = []
    for label, m in (("mgo (needs the facet model)", synthesize("mgo", pattern="in-plane", seed=11)),
                     ("blinn-phong-made data", synthesize("mgo", model="blinn-phong", pattern="in-plane", seed=12))):
        for name in ("blinn", "blinn-phong"):
            r = fit(m, name)
            rows.append({"case": f"{name} on {label}", "seconds": _median_time(lambda: fit(m, name), repeats),
                         "rmse_rel": r.rmse_rel, "aic": r.aic, "converged": r.converged})
    return rows


def bench_throughput(n: int, repeats: int) -> list[dict]:
    """Forward BRDF evaluations per second, float32/float64, against NumPy and a memory-bandwidth bound."""
    import jax
    import jax.numpy as jnp

    from brdffit import Geometry, model

    rng = np.random.default_rng(0)
    ang = [rng.uniform(0, 85, n), rng.uniform(-180, 180, n), rng.uniform(0, 85, n), rng.uniform(-180, 180, n)]
    g64 = Geometry.from_degrees(*ang)
    m = model("blinn")
    rows = []
    for dtype in (jnp.float64, jnp.float32):
        geom = g64.astype(dtype)
        p = {k: jnp.asarray(v, dtype) for k, v in TRUTH.items()}
        f = jax.jit(m.brdf)
        f(p, geom).block_until_ready()
        dt = _median_time(lambda: f(p, geom).block_until_ready(), repeats)
        rows.append({"case": f"brdffit blinn brdf {np.dtype(dtype).name}", "samples_per_s": n / dt})
    cos = tuple(np.asarray(x) for x in (g64.n_dot_l, g64.n_dot_e, g64.n_dot_h, g64.e_dot_h))
    dt = _median_time(lambda: ref.blinn_brdf(list(TRUTH.values()), cos), repeats)
    rows.append({"case": "NumPy blinn brdf float64", "samples_per_s": n / dt})
    big = np.ones(max(n, 1 << 22))
    dt = _median_time(lambda: big.copy(), repeats)
    bandwidth = 2 * big.nbytes / dt  # read + write
    rows.append({"case": "memory-bound limit float64 (4 cosines in, 1 value out = 40 B/sample, at the "
                         f"measured copy bandwidth {bandwidth / 1e9:.1f} GB/s)", "samples_per_s": bandwidth / 40})
    return rows


def _ess_per_second(chain: np.ndarray, seconds: float) -> float:
    import emcee

    tau = emcee.autocorr.integrated_time(chain, tol=0)
    n_eff = chain.shape[0] * chain.shape[1] / np.max(tau)
    return n_eff / seconds


def bench_mcmc(steps: int, walker_counts=(32, 128, 256, 512)) -> list[dict]:
    """Effective samples per second (smallest over the parameters), brdffit vs emcee + NumPy vs lmfit's emcee.

    brdffit runs emcee's stretch move and its default differential-evolution moves (de_moves) at several
    walker counts; the peers run 32 walkers with a per-walker NumPy log-probability, emcee with
    both moves, lmfit with its default (stretch). Ratios are against lmfit and against emcee + NumPy with
    the same moves and 32 walkers.
    """
    import emcee

    from brdffit import de_moves, fit_mcmc

    m = synthesize("mgo", pattern="in-plane", seed=13)
    lsq = fit(m, "blinn")
    rows = []
    configs = [(w, moves) for moves in ("stretch", "de") for w in walker_counts]
    for walkers, moves in configs:
        mv = de_moves() if moves == "de" else emcee.moves.StretchMove()
        fit_mcmc(m, "blinn", lsq=lsq, max_steps=250, tau_factor=1e9, n_walkers=walkers, moves=mv)  # compile
        t0 = time.perf_counter()
        r = fit_mcmc(m, "blinn", lsq=lsq, max_steps=steps, tau_factor=1e9, seed=1, n_walkers=walkers, moves=mv)
        dt = time.perf_counter() - t0
        rows.append({"case": f"brdffit mcmc (jitted, vectorised), {moves} moves, {steps} steps x {walkers} walkers",
                     "moves": moves, "seconds": dt, "ess_per_s": _ess_per_second(r.posterior.chain, dt),
                     "tau_max": r.posterior.diagnostics.tau_max})
    cos = ref.cosines(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
    lo, hi = np.array([0, 1e-4, 1e-4, 1.001]), np.array([1, 1e3, 1, 1e4])

    def log_prob(p):
        if np.any(p < lo) or np.any(p > hi):
            return -np.inf
        return -0.5 * np.sum(((m.brdf - ref.blinn_brdf(p, cos)) / m.sigma) ** 2)

    start = np.array([lsq.params[k] for k in ("kd", "ks", "c3", "n")])
    rng = np.random.default_rng(1)
    p0 = start * (1 + 1e-4 * rng.standard_normal((32, 4)))
    for moves in ("de", "stretch"):
        sampler = emcee.EnsembleSampler(32, 4, log_prob, moves=de_moves() if moves == "de" else None)
        t0 = time.perf_counter()
        sampler.run_mcmc(p0, steps)
        dt = time.perf_counter() - t0
        chain = sampler.get_chain(discard=steps // 5)
        rows.append({"case": f"emcee with a per-walker NumPy log-probability, {moves} moves, {steps} steps x 32 walkers",
                     "moves": moves, "seconds": dt, "ess_per_s": _ess_per_second(chain, dt),
                     "tau_max": float(np.max(emcee.autocorr.integrated_time(chain, tol=0)))})
    try:
        import lmfit

        p = lmfit.Parameters()
        for k, v, a, b in zip(("kd", "ks", "c3", "n"), start, lo, hi):
            p.add(k, value=v, min=a, max=b)
        resid = lambda q: (m.brdf - ref.blinn_brdf([q["kd"], q["ks"], q["c3"], q["n"]], cos)) / m.sigma  # noqa: E731
        t0 = time.perf_counter()
        res = lmfit.Minimizer(resid, p).emcee(steps=steps, nwalkers=32, is_weighted=True, progress=False, seed=1,
                                              pos=p0)
        dt = time.perf_counter() - t0
        rows.append({"case": f"lmfit Minimizer.emcee (stretch moves), {steps} steps x 32 walkers", "seconds": dt,
                     "ess_per_s": _ess_per_second(res.chain[steps // 5:], dt)})
        lmfit_rate = rows[-1]["ess_per_s"]
    except ImportError:
        rows.append({"case": "lmfit skipped (not installed)"})
        lmfit_rate = None
    numpy_rate = {r["moves"]: r["ess_per_s"] for r in rows if r["case"].startswith("emcee")}
    for r in rows:
        if r["case"].startswith("brdffit"):
            r["x_lmfit"] = r["ess_per_s"] / lmfit_rate if lmfit_rate else None
            r["x_emcee_numpy_same_moves"] = r["ess_per_s"] / numpy_rate[r["moves"]]
    return rows


def bench_chain_length(lengths, reference_steps: int) -> list[dict]:
    """Error of the posterior mean and std (in posterior std units) against a long reference chain."""
    from brdffit import fit_mcmc

    m = synthesize("mgo", pattern="in-plane", seed=14)
    lsq = fit(m, "blinn")
    ref_r = fit_mcmc(m, "blinn", lsq=lsq, max_steps=reference_steps, tau_factor=1e9, seed=99)
    ref_post = ref_r.posterior.summary
    rows = []
    for steps in lengths:
        t0 = time.perf_counter()
        r = fit_mcmc(m, "blinn", lsq=lsq, max_steps=steps, tau_factor=1e9, seed=steps)
        dt = time.perf_counter() - t0
        post = r.posterior.summary
        mean_err = max(abs(post[k]["mean"] - ref_post[k]["mean"]) / ref_post[k]["std"] for k in ref_post)
        std_err = max(abs(post[k]["std"] / ref_post[k]["std"] - 1) for k in ref_post)
        rows.append({"case": f"mcmc {steps} steps", "seconds": dt, "mean_error_in_sd": mean_err,
                     "std_rel_error": std_err, "tau_max": r.posterior.diagnostics.tau_max})
    rows.append({"case": "least-squares covariance (for comparison)", "seconds": None,
                 "mean_error_in_sd": max(abs(lsq.params[k] - ref_post[k]["mean"]) / ref_post[k]["std"] for k in ref_post),
                 "std_rel_error": max(abs(lsq.stderr[k] / ref_post[k]["std"] - 1) for k in ref_post)})
    return rows


def _wall(cmd, env=None, repeats=1) -> float:
    """Median wall time of a fresh process running ``cmd`` (a list), in seconds."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, capture_output=True)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_cli_cache(repeats: int = 3) -> list[dict]:
    """Time to an answer, each in a fresh process, in the same run: JAX's own start-up (the floor of any JAX
    program), ``import brdffit``, ``brdffit --help``, ``brdffit fit`` cold (empty compilation cache) and warm,
    a plain scipy script on the same file, ``brdffit select`` warm, and the default fit of a real 31-channel file."""
    root = Path(__file__).resolve().parents[1]
    data = root / "data_synthetic" / "mgo_blinn_hemisphere.csv"
    if not data.exists():
        return [{"case": "cli skipped (no data_synthetic/ beside the package)"}]
    py = sys.executable
    jax_floor = _wall([py, "-c", "import jax, jax.numpy as jnp; jnp.ones(3).sum().block_until_ready()"], repeats=repeats)
    scipy_s = _wall([py, str(root / "bench" / "scipy_fit_script.py"), str(data)], repeats=repeats)
    rows = [{"case": "JAX start-up (import jax + one tiny computation)", "seconds": jax_floor},
            {"case": "scipy script (NumPy model, least_squares trf, one start)", "seconds": scipy_s},
            {"case": "import brdffit", "seconds": _wall([py, "-c", "import brdffit"], repeats=repeats)},
            {"case": "brdffit --help", "seconds": _wall([py, "-m", "brdffit._cli", "--help"], repeats=repeats)}]
    fit = [py, "-m", "brdffit._cli", "fit", str(data), "--model", "blinn", "--quiet"]
    select = [py, "-m", "brdffit._cli", "select", str(data)]
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, BRDFFIT_CACHE_DIR=cache)
        cold = _wall(fit, env=env)
        warm = _wall(fit, env=env, repeats=repeats)
        programs = Path(cache) / "brdffit-programs"  # brdffit._programs.FOLDER

        def without_programs():  # XLA's executables kept, brdffit's exported programs not: the warm run traces
            shutil.rmtree(programs, ignore_errors=True)
            return _wall(fit, env=env)

        traced = float(np.median([without_programs() for _ in range(repeats)]))
        rows += [{"case": f"brdffit fit {data.name} --model blinn, {label}", "seconds": t,
                  "over_jax_startup_s": t - jax_floor, "x_scipy_script": t / scipy_s}
                 for label, t in (("cold (empty caches)", cold), ("warm (stored programs + XLA's cache)", warm),
                                  ("warm, XLA's cache only (traces and lowers again)", traced))]
        with tempfile.TemporaryDirectory() as empty:  # its own empty cache: the fit's programs are not select's
            rows.append({"case": f"brdffit select {data.name}, cold (empty caches)",
                         "seconds": _wall(select, env=dict(os.environ, BRDFFIT_CACHE_DIR=empty))})
        _wall(select, env=env)  # the warm rows' cache gets select's programs
        rows.append({"case": f"brdffit select {data.name}, warm", "seconds": _wall(select, env=env, repeats=repeats)})
        real = root.parent / "shared" / "realdata" / "cornell_garnet_red.astm"
        if real.exists():
            _wall([py, "-m", "brdffit._cli", "fit", str(real), "--model", "blinn", "--quiet"], env=env)
            rows.append({"case": "brdffit fit cornell_garnet_red.astm (31 channels) --model blinn, warm", "seconds":
                         _wall([py, "-m", "brdffit._cli", "fit", str(real), "--model", "blinn", "--quiet"], env=env)})
    return rows


SECTIONS = ("peers", "single_fit", "sizes", "batched", "model_choice", "family", "throughput", "mcmc", "chain_length", "cli",
            "cli_cache", "realdata")


def run(quick: bool = False, only: tuple[str, ...] = SECTIONS) -> dict:
    """The sections in ``only`` (all by default). ``quick`` shrinks every size so the run is a smoke test (no
    timing claims)."""
    unknown = set(only) - set(SECTIONS)
    if unknown:
        raise ValueError(f"unknown bench section(s) {', '.join(sorted(unknown))}; choose from {', '.join(SECTIONS)}")
    sections = {
        "single_fit": lambda: bench_single_fit(500 if quick else 2000, 2 if quick else 7),
        "sizes": lambda: bench_sizes((100,) if quick else (100, 1000, 10000), 2 if quick else 5),
        "batched": lambda: bench_batched((32,) if quick else (2000, 10000), 4 if quick else 200),
        "model_choice": lambda: bench_model_choice(1 if quick else 5),
        "family": lambda: bench_family(1, ("lambert",), ("phong",)) if quick else bench_family(5),
        "throughput": lambda: bench_throughput(20000 if quick else 1_000_000, 3 if quick else 15),
        "mcmc": lambda: bench_mcmc(300, walker_counts=(32,)) if quick else bench_mcmc(3000),
        "chain_length": lambda: bench_chain_length((250,) if quick else (500, 1000, 2000, 5000), 500 if quick else 40000),
        "cli": bench_cli,
        "cli_cache": bench_cli_cache,
        "peers": lambda: bench_peers(quick),
        "realdata": bench_realdata,
    }
    out = {"machine": machine(), "quick": quick}
    for name in SECTIONS:
        if name in only and not (quick and name in ("cli", "cli_cache", "realdata")):  # fresh processes: too slow
            out[name] = sections[name]()
    return out


def to_markdown(results: dict) -> str:
    lines = [f"Machine: {results['machine']}" + (" (quick mode: sizes too small for claims)" if results["quick"] else ""), ""]
    for section, rows in results.items():
        if not isinstance(rows, list):
            continue
        keys = [k for k in dict.fromkeys(k for r in rows for k in r) if k != "case"]
        lines += [f"### {section}", "", "| case | " + " | ".join(keys) + " |", "|---" * (len(keys) + 1) + "|"]
        for r in rows:
            cells = [_cell(r.get(k)) for k in keys]
            lines.append(f"| {r['case']} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.3g}" if math.isfinite(v) else str(v)
    return str(v)


def pareto_plot(results: dict, path) -> list:
    """Time against parameter error for every single-fit configuration (and MCMC), log-log."""
    from brdffit._report._plots import STYLE, plt, save

    pts = [(r["case"], r["seconds"], r["param_error"]) for r in results["single_fit"]
           if r.get("seconds") and r.get("param_error") is not None]
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(6, 4))
        for label, t, e in pts:
            ax.loglog(t, max(e, 1e-12), "o")
            ax.annotate(label, (t, max(e, 1e-12)), fontsize=7, xytext=(4, 2), textcoords="offset points")
        ax.set_xlabel("seconds per fit (after compilation)")
        ax.set_ylabel("largest relative parameter error vs truth")
        ax.set_title("speed vs accuracy (2000-sample blinn fit; 'no sigma' rows: the default path and its searches)")
        return save(fig, path)
