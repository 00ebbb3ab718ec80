"""Least-squares fits: recovery of known parameters, agreement with scipy, honest uncertainty and failure."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._fit._assemble import TSQR_ROWS, _covariance, _triangular_factor
from brdffit._fit._linear import _bounded_linear_lsq

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data_synthetic"


def _within(result, name, truth, rel, interval=True):
    e = result.estimates[name]
    assert abs(e.value - truth) <= rel * truth, (name, e.value, truth)
    if interval:
        assert e.ci95[0] <= truth <= e.ci95[1], (name, e.ci95, truth)


def test_blinn_recovers_mgo_c3_and_n():
    r = brdffit.fit(brdffit.load(DATA / "mgo_blinn_in-plane.csv"), "blinn")
    assert r.converged and r.residual == "absolute"
    for name, truth in dict(c3=0.35, n=1.8).items():
        _within(r, name, truth, 0.02)
    for name, truth in dict(kd=0.6, ks=1.0).items():
        _within(r, name, truth, 0.02, interval=False)
    assert 0.8 < r.chi2_dof < 1.2  # sigma in the file is the true noise


def test_torrance_sparrow_recovers_mgo_c2():
    r = brdffit.fit(brdffit.load(DATA / "mgo_torrance-sparrow_in-plane.csv"), "torrance-sparrow")
    assert r.converged
    _within(r, "c2", 3.428, 0.02)
    _within(r, "n", 1.8, 0.02)


def test_aluminium_gives_c3_and_flags_n():
    r = brdffit.fit(brdffit.load(DATA / "aluminium_blinn_in-plane.csv"), "blinn")
    assert r.converged
    _within(r, "c3", 0.35, 0.02)
    assert "poorly determined" in r.estimates["n"].note and "lower bound" in r.estimates["n"].note
    assert any("n is poorly determined" in w for w in r.warnings)
    assert r.estimates["c3"].note is None


@pytest.mark.parametrize("c3", [0.05, 0.2, 0.5, 0.95])
def test_converges_from_default_starts_with_ten_percent_noise(c3):
    m = brdffit.synthesize("mgo", pattern="in-plane", noise=0.10, seed=int(c3 * 100), params={"c3": c3})
    r = brdffit.fit(m, "blinn")
    assert r.converged, r.message
    e = r.estimates["c3"]
    assert abs(e.value - c3) <= 3 * e.stderr and abs(e.value - c3) < 0.1 * c3


def test_same_optimum_as_scipy_least_squares():
    from numpy_reference import blinn_brdf, cosines
    from scipy.optimize import least_squares

    m = brdffit.load(DATA / "mgo_blinn_hemisphere.csv")
    cos = cosines(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
    ref = least_squares(lambda p: (m.brdf - blinn_brdf(p, cos)) / m.sigma, [0.5, 1.0, 0.3, 1.5], method="trf",
                        bounds=([0, 0, 1e-6, 1], [1, np.inf, 1, np.inf]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    r = brdffit.fit(m, "blinn")
    np.testing.assert_allclose([r.params[k] for k in ("kd", "ks", "c3", "n")], ref.x, rtol=1e-6)
    # the covariance is (J^T J)^-1 for a chi^2 fit
    cov = np.linalg.inv(ref.jac.T @ ref.jac)
    np.testing.assert_allclose([r.stderr[k] for k in ("kd", "ks", "c3", "n")], np.sqrt(np.diag(cov)), rtol=1e-4)


def test_linear_model_stderr_is_exact():
    m = brdffit.synthesize("mgo", model="lambert", pattern="hemisphere", samples=300, noise=0.05, seed=3)
    r = brdffit.fit(m, "lambert")
    basis = np.full(len(m), 1 / math.pi)
    w = basis / m.sigma
    kd_hat = np.sum(w * m.brdf / m.sigma) / np.sum(w * w)
    assert r.params["kd"] == pytest.approx(kd_hat, rel=1e-12)
    assert r.stderr["kd"] == pytest.approx(1 / math.sqrt(np.sum(w * w)), rel=1e-10)


def test_bounded_linear_solver_matches_scipy_lsq_linear():
    from scipy.optimize import lsq_linear

    rng = np.random.default_rng(0)
    for trial in range(60):
        k = 2 + trial % 3  # kd and one, two or three lobes' ks
        a = rng.normal(size=(30, k))
        b = rng.normal(size=30) * 3
        lo, hi = [0.0] * k, [1.0] + [math.inf] * (k - 1)
        got = np.asarray(_bounded_linear_lsq(a, b, lo, hi))
        want = lsq_linear(a, b, bounds=(lo, hi), tol=1e-14).x
        assert np.sum((a @ got - b) ** 2) <= np.sum((a @ want - b) ** 2) * (1 + 1e-9) + 1e-12, trial
        np.testing.assert_allclose(got, want, atol=1e-7)


def test_fit_many_matches_single_fits_with_different_sizes():
    ms = [brdffit.synthesize("mgo", pattern="hemisphere", samples=n, seed=n) for n in (150, 400, 90)]
    batch = brdffit.fit_many(ms, "blinn")
    for m, b in zip(ms, batch):
        single = brdffit.fit(m, "blinn")
        assert b.n_samples == len(m)
        for k in single.params:
            assert b.params[k] == pytest.approx(single.params[k], rel=1e-7)


HARD, HARD_PARAMS = "glass", {"c3": 0.01, "kd": 1e-7, "ks": 10.0}  # eight decades: Gauss-Newton cycles


def test_sharded_batch_on_two_cpu_devices(tmp_path):
    """Two CPU devices in one process: a full chunk of 256 problems of different sizes (128 a device: a plain jit
    of the sharded batch once deadlocked there) and the Levenberg-Marquardt second pass, sharded too, give
    what one device gives."""
    script = tmp_path / "sharded.py"
    script.write_text(
        "import json, sys, jax, brdffit\n"
        "assert len(jax.devices()) == 2, jax.devices()\n"
        "ms = [brdffit.synthesize('mgo', pattern='hemisphere', samples=n, seed=n) for n in (120, 200, 160)]\n"
        "ms += [brdffit.synthesize('mgo', pattern='hemisphere', samples=200, seed=s) for s in range(253)]\n"
        "big = brdffit.fit_many(ms, 'blinn', chunk_size=256)\n"
        "assert all(r.converged for r in big), [r.message for r in big if not r.converged]\n"
        "rs = big[:3] + big[-1:]\n"
        # a problem whose Gauss-Newton continuation fails: the second pass runs sharded too
        f"hard = brdffit.synthesize({HARD!r}, pattern='in-plane', params={HARD_PARAMS!r}, floor=1e-12, seed=3)\n"
        "rs += brdffit.fit_many([hard, ms[0]], 'blinn', chunk_size=2, residual='absolute')[:1]\n"
        "json.dump([r.params for r in rs] + [rs[-1].continuation], open(sys.argv[1], 'w'))\n"
    )
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    out = tmp_path / "p.json"
    subprocess.run([sys.executable, str(script), str(out)], check=True, env=env, timeout=400)  # a deadlock fails
    *sharded, hard_params, continuation = json.loads(out.read_text())
    ms = [brdffit.synthesize("mgo", pattern="hemisphere", samples=n, seed=n) for n in (120, 200, 160)]
    ms.append(brdffit.synthesize("mgo", pattern="hemisphere", samples=200, seed=252))
    for one, params in zip(brdffit.fit_many(ms, "blinn"), sharded):  # one device, one program for all four
        for k in one.params:
            assert params[k] == pytest.approx(one.params[k], rel=1e-7)
    assert continuation.startswith("LevenbergMarquardt (after GaussNewton")
    hard = brdffit.synthesize(HARD, pattern="in-plane", params=HARD_PARAMS, floor=1e-12, seed=3)
    single = brdffit.fit(hard, "blinn", residual="absolute").params
    for k in single:  # a flat optimum: other padding sums in another order
        assert hard_params[k] == pytest.approx(single[k], rel=1e-6)


def test_step_limit_is_reported_not_hidden():
    m = brdffit.load(DATA / "mgo_blinn_in-plane.csv")
    r = brdffit.fit(m, "blinn", max_steps=2)
    assert not r.converged and "step limit" in r.message
    assert all(math.isfinite(v) for v in r.params.values())
    with pytest.raises(brdffit.FitError, match="step limit"):
        brdffit.fit(m, "blinn", max_steps=2, throw=True)
    assert r.to_json()["converged"] is False


def test_fixed_parameters_and_bounds():
    m = brdffit.load(DATA / "mgo_blinn_in-plane.csv")
    r = brdffit.fit(m, "blinn", fixed={"n": 1.8})
    assert r.params["n"] == 1.8 and r.estimates["n"].fixed and r.n_params == 3
    _within(r, "c3", 0.35, 0.02)
    b = brdffit.fit(m, "blinn", bounds={"c3": (0.4, 0.9)})
    assert b.params["c3"] == pytest.approx(0.4, rel=1e-5)
    assert "c3 sits at its lower bound 0.4" in b.estimates["c3"].note
    with pytest.raises(ValueError, match="no parameter"):
        brdffit.fit(m, "blinn", fixed={"shininess": 3.0})
    with pytest.raises(ValueError, match="outside its domain"):
        brdffit.fit(m, "blinn", fixed={"c3": 1.5})


@pytest.mark.parametrize("kind", ["relative", "log"])
def test_other_residuals_recover_mgo(kind):
    r = brdffit.fit(brdffit.load(DATA / "mgo_blinn_hemisphere.csv"), "blinn", residual=kind)
    assert r.converged and r.residual == kind
    for name, truth in dict(c3=0.35, n=1.8).items():
        _within(r, name, truth, 0.02)


def test_float32_fit_on_request():
    m = brdffit.load(DATA / "mgo_blinn_hemisphere.csv")
    r32 = brdffit.fit(m, "blinn", dtype="float32")
    r64 = brdffit.fit(m, "blinn")
    for k in r64.params:
        assert r32.params[k] == pytest.approx(r64.params[k], rel=2e-3)


def test_cli_fit_json_and_exit_codes(tmp_path):
    from brdffit._cli import main

    out = tmp_path / "fit.json"
    assert main(["fit", str(DATA / "mgo_blinn_in-plane.csv"), "--model", "blinn", "--json", str(out), "--quiet"]) == 0
    j = json.loads(out.read_text())
    assert {"model", "method", "converged", "n_samples", "params", "rmse", "aic", "bic"} <= set(j)
    assert j["model"] == "blinn" and j["method"] == "lsq" and j["n_samples"] == 684
    assert set(j["params"]["c3"]) >= {"value", "stderr", "ci95"}
    two = tmp_path / "two.json"
    files = [str(DATA / "mgo_blinn_in-plane.csv"), str(DATA / "glass_blinn_in-plane.csv")]
    assert main(["fit", *files, "--model", "blinn", "--json", str(two), "--quiet"]) == 0
    assert [f["source"] for f in json.loads(two.read_text())["fits"]] == files
    assert main(["fit", str(DATA / "mgo_blinn_in-plane.csv"), "--model", "blinn", "--fix", "n"]) == 2
    bad = tmp_path / "bad.csv"
    bad.write_text("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,x\n")
    assert main(["fit", str(bad), "--model", "blinn", "--json", str(tmp_path / "no.json")]) == 2
    assert not (tmp_path / "no.json").exists()


def test_bench_ratios_and_sections():
    from brdffit_bench import _with_ratios

    from brdffit._cli import main

    rows = _with_ratios([{"case": "brdffit lsq", "seconds": 0.002}, {"case": "scipy least_squares trf", "seconds": 0.005},
                         {"case": "scipy least_squares trf, 3 starts", "seconds": 0.016}])
    assert rows[0]["x_scipy_trf"] == pytest.approx(2.5) and rows[0]["x_scipy_trf_3_starts"] == pytest.approx(8.0)
    assert "x_scipy_trf" not in rows[1]
    assert main(["bench", "--only", "single_fit,nope"]) == 2


@pytest.mark.parametrize("rows, cols", [(9 * TSQR_ROWS + 17, 5), (3 * TSQR_ROWS, 64), (100, 3)])
def test_the_blocked_qr_gives_the_covariance_of_the_normal_equations(rows, cols):
    """R from the tall-skinny QR has R^T R = J^T J (it is J's R up to row signs), so the covariance is
    (J^T J)^-1, here for well-conditioned J with columns of very different scales."""
    rng = np.random.default_rng(rows)
    jac = rng.normal(size=(rows, cols)) * np.logspace(0, 3, cols)
    r = _triangular_factor(jac)
    assert r.shape == (cols, cols) and np.allclose(np.tril(r, -1), 0)
    np.testing.assert_allclose(r.T @ r, jac.T @ jac, rtol=1e-10, atol=1e-9 * np.abs(jac.T @ jac).max())
    cov, s = _covariance(jac, 2.0)
    np.testing.assert_allclose(cov, 2.0 * np.linalg.inv(jac.T @ jac), rtol=1e-8)
    np.testing.assert_allclose(s, np.linalg.svd(jac, compute_uv=False), rtol=1e-12)
