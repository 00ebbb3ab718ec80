"""Posterior fits with emcee, tested statistically with fixed seeds."""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit import Prior

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"


def test_linear_gaussian_posterior_matches_the_analytic_one():
    # kd and ks are linear with c3 and n fixed; flat priors far from the data: the posterior is
    # Gaussian with mean (A^T W A)^-1 A^T W y and covariance (A^T W A)^-1.
    m = brdffit.synthesize("mgo", model="lambert+trowbridge-reitz", pattern="hemisphere", samples=300, noise=0.05,
                           seed=21)
    r = brdffit.fit(m, "lambert+trowbridge-reitz", method="mcmc", fixed={"c3": 0.35}, seed=1,
                    priors={"ks": Prior("uniform", 0.0, 10.0)})
    geom = m.geometry()
    basis = brdffit.model("lambert+trowbridge-reitz").linear_basis({"c3": 0.35}, geom, "brdf")
    a = np.stack([np.asarray(basis["kd"]), np.asarray(basis["ks"])], axis=1) / m.sigma[:, None]
    cov = np.linalg.inv(a.T @ a)
    mean = cov @ a.T @ (m.brdf / m.sigma)
    post = r.posterior.summary
    samples = r.posterior.samples
    assert r.converged
    for i, k in enumerate(("kd", "ks")):
        sd = math.sqrt(cov[i, i])
        assert abs(post[k]["mean"] - mean[i]) < 0.1 * sd, k
        assert abs(post[k]["std"] / sd - 1) < 0.08, k
    rho = cov[0, 1] / math.sqrt(cov[0, 0] * cov[1, 1])
    assert abs(np.corrcoef(samples.T)[0, 1] - rho) < 0.05
    assert 0.2 < r.posterior.diagnostics.acceptance < 0.8
    assert r.posterior.diagnostics.n_steps > 50 * r.posterior.diagnostics.tau_max


def test_mgo_posterior_contains_the_truth():
    m = brdffit.load(DATA / "mgo_blinn_in-plane.csv")
    r = brdffit.fit(m, "blinn", method="mcmc", seed=2)
    assert r.converged and r.method == "mcmc"
    for k, truth in dict(c3=0.35, n=1.8).items():
        lo, hi = r.ci95[k]
        assert lo < truth < hi, (k, lo, hi)
    lsq = r.posterior.start.to_json()["params"]
    # for a well-determined, nearly Gaussian posterior, LSQ stderr and posterior std agree
    for k in ("kd", "ks", "c3", "n"):
        assert r.stderr[k] == pytest.approx(lsq[k]["stderr"], rel=0.15)
    assert r.to_json()["diagnostics"]["ess_min"] > 100
    assert "_samples" not in r.to_json()


def test_aluminium_posterior_on_n_is_one_sided():
    # at 10 % noise the in-plane data cannot see F's dip near grazing: only a lower bound on n remains
    # (at 2-5 % noise the same pattern bounds n on both sides; see the notes in the README)
    m = brdffit.synthesize("aluminium", pattern="in-plane", noise=0.10, seed=1)
    r = brdffit.fit(m, "blinn", method="mcmc", seed=3)
    n = r.posterior.summary["n"]
    assert n["one_sided"] is not None and n["one_sided"]["side"] == "lower"
    assert n["one_sided"]["value"] < 200 and "n >" in r.estimates["n"].note
    assert r.ci95["n"][1] == pytest.approx(1e4)  # up to the prior's upper bound
    assert r.posterior.summary["c3"]["one_sided"] is None


def test_noise_scale_is_inferred_without_sigma():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=300, noise=0.03, floor=0.0, seed=5)
    exact = brdffit.synthesize("mgo", pattern="hemisphere", samples=300, noise=0.0, floor=0.0, seed=5)
    realized = np.std((m.value - exact.value) / m.value)  # the relative noise this draw actually has
    r = brdffit.fit(m.replace(sigma=None), "blinn", method="mcmc", residual="relative", seed=4)
    post = r.posterior.summary["noise"]
    assert r.posterior.diagnostics.noise_inferred
    assert post["median"] == pytest.approx(realized, rel=0.03)
    assert abs(post["median"] - 0.03) < 3 * post["std"]


def test_chain_limit_gives_converged_false_and_resume_continues(tmp_path):
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=200, seed=6)
    path = tmp_path / "chain.h5"
    with pytest.warns(RuntimeWarning, match="NOT converged"):
        short = brdffit.fit(m, "blinn", method="mcmc", seed=5, max_steps=250, checkpoint=str(path))
    assert not short.converged and "max_steps = 250" in short.message
    assert short.to_json()["converged"] is False
    import emcee

    first = emcee.backends.HDFBackend(str(path), read_only=True).get_chain()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        more = brdffit.fit(m, "blinn", method="mcmc", seed=5, max_steps=500, checkpoint=str(path), resume=True)
    assert more.posterior.diagnostics.n_steps == 500
    again = emcee.backends.HDFBackend(str(path), read_only=True).get_chain()
    np.testing.assert_array_equal(again[:250], first)
    with pytest.raises(ValueError, match="no checkpoint"):
        brdffit.fit(m, "blinn", method="mcmc", checkpoint=str(tmp_path / "none.h5"), resume=True)


def test_prior_overrides_are_checked():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=100, seed=7)
    with pytest.raises(ValueError, match="not fitted"):
        brdffit.fit(m, "blinn", method="mcmc", priors={"c2": ("uniform", 0.1, 10)})
    with pytest.raises(ValueError, match="lower must be below upper"):
        Prior("uniform", 1.0, 0.5)
    p = Prior("reflectance", 1.0, 1e4)
    assert float(p.to_natural(p.to_space(200.0))) == pytest.approx(200.0, rel=1e-12)


def test_integrating_kd_ks_out_gives_the_posterior_of_sampling_them():
    """Several channels: the analytic marginal over kd, ks (and their conditional draws) against sampling every
    parameter, with the same flat priors: posterior means within 0.3 sd, standard deviations within 15 %."""
    m = brdffit.load(DATA / "mgo_blinn_hemisphere_rgb.csv")
    m = m.select(np.arange(len(m)) % 4 == 0)
    flat = {"ks": ("uniform", 0.0, 100.0)}
    full = brdffit.fit_mcmc(m, "blinn", seed=3, integrate_linear=False, priors=flat)
    fast = brdffit.fit_mcmc(m, "blinn", seed=4, integrate_linear=True)
    assert full.converged and fast.converged
    assert fast.posterior.diagnostics.n_sampled == 2 and full.posterior.diagnostics.n_sampled == 8
    for k in ("c3", "n", "kd[R]", "ks[B]"):
        a, b = full.posterior.summary[k], fast.posterior.summary[k]
        assert abs(a["mean"] - b["mean"]) < 0.3 * a["std"], k
        assert b["std"] == pytest.approx(a["std"], rel=0.15), k
    with pytest.raises(ValueError, match="several channels"):
        brdffit.fit_mcmc(m.of_channel("R"), "blinn", integrate_linear=True, max_steps=10)


def test_the_channel_grid_gives_the_marginal_likelihood_of_segment_sums():
    """A spectral file laid out as (channels x directions), its basis once per direction: the same projected
    residual, amplitudes and log-determinant as the per-sample segment sums, with cells missing and a fixed kd;
    and no grid where it does not apply (c3 per channel, a direction twice in a channel)."""
    import jax
    import jax.numpy as jnp

    from brdffit._fit._objective import _make_spec, channel_grid, channels_of, linear_gram_logdet, project_natural
    from brdffit._fit._problem import pack

    m = brdffit.load(DATA / "mgo_blinn_hemisphere_rgb.csv")
    m = m.select(np.random.default_rng(0).random(len(m)) > 0.1)  # about a tenth of the cells missing
    for fixed in ({}, {"kd": 0.3}):
        spec = _make_spec(brdffit.model("blinn"), "absolute", m.quantity, fixed, {}, 0, 0.0, channels=channels_of([m]))
        data = jax.tree_util.tree_map(lambda x: x[0], pack([m], "absolute", spec.quantity, channels=spec.channels))
        laid, grid = channel_grid(spec, data)
        assert laid.y.shape[0] == 3 * grid.geometry.n_dot_l.shape[0] < 1.2 * len(m)
        params = {**{k: jnp.asarray(v) for k, v in fixed.items()}, "c3": jnp.asarray(0.23), "n": jnp.asarray(1.9)}
        a, ra = project_natural(spec, data, data.geometry, fixed, dict(params))
        b, rb = project_natural(spec, laid, laid.geometry, fixed, dict(params), grid)
        assert float(jnp.sum(rb * rb)) == pytest.approx(float(jnp.sum(ra * ra)), rel=1e-12)
        for k in a:
            assert float(b[k]) == pytest.approx(float(a[k]), rel=1e-10), k
        la = linear_gram_logdet(spec, data, data.geometry, params)
        lb = linear_gram_logdet(spec, laid, laid.geometry, params, grid)
        assert float(lb) == pytest.approx(float(la), rel=1e-12)
    per_c3 = _make_spec(brdffit.model("blinn"), "absolute", m.quantity, {}, {}, 0, 0.0,
                        channels=channels_of([m], ("kd", "ks", "c3")))
    assert channel_grid(per_c3, jax.tree_util.tree_map(lambda x: x[0], pack([m], "absolute", "brdf",
                                                                               channels=per_c3.channels))) is None
    twice = m.select(np.concatenate([np.arange(len(m)), [0]]))
    assert channel_grid(spec, jax.tree_util.tree_map(lambda x: x[0], pack([twice], "absolute", "brdf",
                                                                             channels=spec.channels))) is None


def test_ctrl_c_during_mcmc_exits_130_with_one_line_and_resume_finishes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    data = tmp_path / "m.csv"
    brdffit.save(brdffit.synthesize("mgo", pattern="hemisphere", samples=20000, seed=5), data)
    report = tmp_path / "post"
    command = [sys.executable, "-m", "brdffit._cli", "fit", str(data), "--model", "blinn", "--method", "mcmc",
               "--report", str(report), "--quiet"]
    p = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    chain = report / "chain_0.h5"
    deadline = time.monotonic() + 240
    while not chain.exists() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)
    time.sleep(0.3)  # a few steps into the chain
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("brdffit: interrupted at step ") and f"saved in {report}" in last and "--resume" in last
    done = subprocess.run(command + ["--resume", "--json", str(tmp_path / "post.json")], capture_output=True, text=True)
    assert done.returncode in (0, 1), done.stderr
    post = json.loads((tmp_path / "post.json").read_text())
    assert post["diagnostics"]["n_steps"] > int(last.split("step ")[1].split(";")[0])
