"""Error bars that hold when the model is wrong (brdffit._fit._sandwich, brdffit._judge: _uncertainty, _resample;
docs/conventions.md §5b).

The sandwich's algebra against its definitions (the exact delete-one-cluster jackknife of a linear fit, HC3,
CR2's matrix square root), the clusters, the rule that states them, the correct-model agreement with scipy's
textbook error, coverage of the one-lobe optimum on two-lobe data, resampling, and the MCMC tempering."""

import json
import math
import warnings

import numpy as np
import pytest

import brdffit
from brdffit._cli import UNCERTAINTY_METHODS, main
from brdffit._fit._sandwich import (
    METHODS,
    Clusters,
    Uncertainty,
    chance_inflation,
    clusters_of,
    cr2_covariance,
    cr3_covariance,
    t_quantile_975,
)
from brdffit._judge._uncertainty import decide


def _clusters(labels: np.ndarray) -> Clusters:
    order = np.argsort(labels, kind="stable")
    starts = np.flatnonzero(np.diff(labels[order], prepend=-1))
    return Clusters(order, starts, "test")


def _linear_problem(seed=0, g=6, k=3):
    rng = np.random.default_rng(seed)
    sizes = rng.integers(5, 40, size=g)
    labels = np.repeat(np.arange(g), sizes)
    x = rng.normal(size=(labels.size, k))
    # a misfit shared within each cluster: the case the sandwich is for
    y = x @ np.arange(1.0, k + 1) + rng.normal(size=g)[labels] + 0.3 * rng.normal(size=labels.size)
    beta = np.linalg.lstsq(x, y, rcond=None)[0]
    return x, y, labels, beta


def test_cr3_is_the_exact_delete_one_cluster_jackknife_of_a_linear_fit():
    x, y, labels, beta = _linear_problem()
    g = labels.max() + 1
    r = x @ beta - y  # residual = model - data; J = d r / d beta = x
    cov = cr3_covariance(x, r, _clusters(labels), np.ones(x.shape[1], bool))
    steps = []
    for d in range(g):
        keep = labels != d
        steps.append(np.linalg.lstsq(x[keep], y[keep], rcond=None)[0] - beta)
    steps = np.array(steps)
    np.testing.assert_allclose(cov, (g - 1) / g * steps.T @ steps, rtol=1e-10)


def test_cr3_with_one_sample_a_cluster_is_hc3():
    x, y, _, beta = _linear_problem(seed=1)
    r = y - x @ beta
    n = len(y)
    a = np.linalg.inv(x.T @ x)
    h = np.einsum("ij,jk,ik->i", x, a, x)
    meat = (x * (r / (1 - h))[:, None]).T @ (x * (r / (1 - h))[:, None])
    cov = cr3_covariance(x, r, _clusters(np.arange(n)), np.ones(x.shape[1], bool))
    np.testing.assert_allclose(cov, (n - 1) / n * a @ meat @ a, rtol=1e-9)


def test_cr2_matches_its_definition_with_the_matrix_square_root():
    x, y, labels, beta = _linear_problem(seed=2, g=5)
    r = y - x @ beta
    a = np.linalg.inv(x.T @ x)
    meat = np.zeros_like(a)
    for c in range(labels.max() + 1):
        sel = labels == c
        h = x[sel] @ a @ x[sel].T
        w, v = np.linalg.eigh(np.eye(sel.sum()) - h)
        score = x[sel].T @ (v @ np.diag(w ** -0.5) @ v.T) @ r[sel]
        meat += np.outer(score, score)
    np.testing.assert_allclose(cr2_covariance(x, r, _clusters(labels), np.ones(3, bool)), a @ meat @ a, rtol=1e-9)


def test_cr2_is_unbiased_and_cr3_is_not_when_the_model_is_right():
    # independent unit noise, 4 clusters: E[CR2] = (X^T X)^-1 exactly; CR3 overshoots (why the test uses CR2)
    rng = np.random.default_rng(5)
    labels = np.repeat(np.arange(4), [10, 20, 30, 40])
    x = np.column_stack([np.ones(100), rng.normal(size=100), (labels == 3) + 0.1 * rng.normal(size=100)])
    a = np.linalg.inv(x.T @ x)
    cl = _clusters(labels)
    cr2, cr3 = np.zeros(3), np.zeros(3)
    for _ in range(2000):
        r = rng.normal(size=100)
        r = r - x @ (a @ x.T @ r)  # the fit's residuals
        cr2 += np.diag(cr2_covariance(x, r, cl, np.ones(3, bool))) / 2000
        cr3 += np.diag(cr3_covariance(x, r, cl, np.ones(3, bool))) / 2000
    np.testing.assert_allclose(cr2 / np.diag(a), 1.0, atol=0.08)
    assert np.max(cr3 / np.diag(a)) > 1.3


def test_a_cluster_that_alone_determines_a_parameter_makes_it_undetermined():
    x = np.zeros((30, 2))
    x[:, 0] = 1.0
    x[:10, 1] = 1.0  # only cluster 0 sees the second parameter
    r = np.random.default_rng(0).normal(size=30)
    cov = cr3_covariance(x, r, _clusters(np.repeat([0, 1, 2], 10)), np.ones(2, bool))
    assert np.isinf(cov[1, 1]) and np.isfinite(cov[0, 0])


def test_t_quantiles_and_the_chance_bound():
    # reference values: Student t 97.5 % (tables), chi^2 95 % / dof
    for dof, t in [(1, 12.7062), (2, 4.3027), (3, 3.1824), (7, 2.3646), (30, 2.0423)]:
        assert t_quantile_975(dof) == pytest.approx(t, abs=2e-3)
    assert t_quantile_975(10**9) == pytest.approx(1.959964, abs=1e-6)
    for dof, q in [(3, 7.8147 / 3), (7, 14.0671 / 7), (99, 123.2252 / 99)]:
        assert chance_inflation(dof) == pytest.approx(q, rel=0.01)


def test_clusters_are_incidence_directions_with_sectors_and_ranges_when_too_few():
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=0)  # 4 incidences, in-plane
    cl = clusters_of(m)
    assert cl.count == 4 and cl.by == "incidence direction"
    labels = cl.labels(len(m))
    for theta in np.unique(m.theta_i):
        assert np.unique(labels[m.theta_i == theta]).size == 1
    one = m.at_incidence(30.0)  # one incidence, in-plane: two azimuth sectors, then ranges of theta_o
    cl1 = clusters_of(one)
    assert cl1.count == 8 and "ranges of theta_o" in cl1.by
    pg = brdffit.synthesize("mgo", pattern="hemisphere", samples=600, seed=0)
    single = pg.replace(theta_i=np.full(len(pg), 30.0), phi_i=np.zeros(len(pg)))  # one incidence, a hemisphere
    cls = clusters_of(single)
    assert cls.count == 12 and "30-degree sector" in cls.by
    rgb = brdffit.synthesize("mgo", pattern="in-plane", channels="rgb", seed=0)
    assert clusters_of(rgb).count == 4  # the channels of one incidence share it


def test_the_rule_states_textbook_errors_only_when_the_model_describes_the_data_within_chance():
    u = Uncertainty("sandwich", 8, "incidence direction", {"c3": 1.0}, {"c3": 3.0}, dof=7, unbiased={"c3": 1.2})
    assert not decide(u, True).applied  # CR2 ratio 1.44 < chi2 bound 2.01
    assert decide(u, False).applied
    assert decide(dataclass_replace(u, unbiased={"c3": 2.0}), True).applied  # ratio 4 > 2.01
    assert METHODS == UNCERTAINTY_METHODS


def dataclass_replace(u, **kw):
    import dataclasses

    return dataclasses.replace(u, **kw)


def test_correct_model_stated_error_agrees_with_scipys_textbook_error():
    from numpy_reference import blinn_brdf, cosines
    from scipy.optimize import least_squares

    for pattern in ("in-plane", "hemisphere"):
        m = brdffit.synthesize("mgo", pattern=pattern, samples=800, noise=0.03, seed=11)
        r = brdffit.fit(m, "blinn")
        cos = cosines(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
        ref = least_squares(lambda p: (m.brdf - blinn_brdf(p, cos)) / m.sigma, [0.5, 1.0, 0.3, 1.5], method="trf",
                            bounds=([0, 0, 1e-6, 1], [1, np.inf, 1, np.inf]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        textbook = np.sqrt(np.diag(np.linalg.inv(ref.jac.T @ ref.jac)))[2]
        assert r.adequate, r.warnings
        assert 0.7 <= r.stderr["c3"] / textbook <= 1.5, (pattern, r.stderr["c3"], textbook)
        assert r.uncertainty.clusters >= 4 and r.uncertainty.textbook["c3"] == pytest.approx(textbook, rel=1e-3)


TWO_LOBES = "lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel"
TRUE_TWO = {"kd": 0.3, "ks": 0.15, "c3": 0.08, "n": 1.5, "ks_2": 0.6, "c3_2": 0.4, "n_2": 1.5}


def _two_lobe_data(samples, seed, noise):
    from brdffit._data._synth import hemisphere_angles

    rng = np.random.default_rng(seed)
    ti, pi, to, po = hemisphere_angles(samples, rng)
    truth = brdffit.Measurements(ti, pi, to, po, np.ones(samples))
    f = np.asarray(brdffit.model(TWO_LOBES).evaluate(TRUE_TWO, truth.geometry(), "brdf"))
    sigma = noise * f + 1e-3
    return truth.replace(value=f + sigma * rng.standard_normal(samples), sigma=sigma), f, sigma


@pytest.mark.slow
def test_robust_interval_covers_the_one_lobe_optimum_of_two_lobe_data():
    # the target: the one-lobe ggx fit to a large noiseless sample of the same random design and weights
    big, f, sigma = _two_lobe_data(100_000, 123, 0.02)
    target = brdffit.fit(big.replace(value=f), "ggx", check_energy=False).params["c3"]
    sets = [_two_lobe_data(1000, s, 0.02)[0] for s in range(100)]
    fits = brdffit.fit_many(sets, "ggx")
    assert all(r.converged for r in fits)
    lo, hi = np.array([r.ci95["c3"] for r in fits]).T
    covered = np.mean((lo <= target) & (target <= hi))
    se_text = np.array([r.uncertainty.textbook["c3"] for r in fits])
    values = np.array([r.params["c3"] for r in fits])
    covered_text = np.mean(np.abs(values - target) <= 1.96 * se_text)
    # 95 % within binomial error (3 SE of 100 draws: 0.065), where the textbook intervals fall short
    assert covered >= 0.95 - 0.065, covered
    assert covered_text < covered and covered_text < 0.85, covered_text


@pytest.mark.slow
def test_jackknife_and_bootstrap_refit_the_clusters_as_one_batch(tmp_path):
    m = _two_lobe_data(400, 3, 0.02)[0]
    # a measured-like layout: 6 incidences, so that clusters hold many samples
    m = m.replace(theta_i=np.round(m.theta_i / 15) * 15 % 90)
    sandwich = brdffit.fit(m, "ggx")
    jack = brdffit.fit(m, "ggx", uncertainty="jackknife")
    boot = brdffit.fit(m, "ggx", uncertainty="bootstrap", n_boot=40, seed=1)
    again = brdffit.fit(m, "ggx", uncertainty="bootstrap", n_boot=40, seed=1)
    g = sandwich.uncertainty.clusters
    assert jack.uncertainty.method == "jackknife" and jack.uncertainty.clusters == g and jack.uncertainty.seconds > 0
    # the exact jackknife by hand: leave each incidence out
    cl = clusters_of(m)
    members = np.split(cl.order, cl.starts[1:])
    by_hand = [brdffit.fit(m.select(np.sort(np.concatenate(members[:d] + members[d + 1:]))), "ggx",
                           uncertainty="model").params["c3"] for d in range(g)]
    spread = math.sqrt((g - 1) / g * np.sum((np.array(by_hand) - np.mean(by_hand)) ** 2))
    assert jack.uncertainty.robust["c3"] == pytest.approx(spread, rel=1e-6)
    assert jack.stderr["c3"] >= jack.uncertainty.textbook["c3"]
    assert boot.stderr == again.stderr  # seeded
    assert boot.uncertainty.method == "bootstrap"
    # all three agree on the order of magnitude (they estimate the same spread)
    for r in (jack, boot):
        assert 0.3 < r.uncertainty.robust["c3"] / sandwich.uncertainty.robust["c3"] < 3
    assert main(["fit", str(_save(m, tmp_path)), "--model", "ggx", "--uncertainty", "bootstrap", "--n-boot", "1"]) == 2


def _save(m, tmp_path):
    return brdffit.save(m, tmp_path / "m.csv")


def test_cli_uncertainty_model_json(tmp_path):
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=0)
    path = _save(m, tmp_path)
    out = tmp_path / "fit.json"
    assert main(["fit", str(path), "--model", "blinn", "--uncertainty", "model", "--json", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    assert doc["uncertainty"]["method"] == "model" and doc["uncertainty"]["applied"] is False
    out2 = tmp_path / "fit2.json"
    assert main(["fit", str(path), "--model", "blinn", "--json", str(out2), "--quiet"]) == 0
    doc2 = json.loads(out2.read_text())
    assert doc2["uncertainty"]["method"] == "sandwich" and doc2["uncertainty"]["clusters"] == 4
    assert set(doc2["uncertainty"]["inflation"]) == {"kd", "ks", "c3", "n"}


@pytest.mark.slow
def test_mcmc_is_untempered_when_the_model_describes_the_data():
    m = brdffit.synthesize("mgo", pattern="in-plane", noise=0.02, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a short chain: only the likelihood's temperature is checked
        r = brdffit.fit(m, "blinn", method="mcmc", max_steps=3000, tau_factor=20)
    assert r.posterior.adjustment.get("stretch") is None
    assert r.posterior.to_json()["likelihood_adjustment"]["kind"] == "none"


def test_one_sample_clusters_take_the_sherman_morrison_path_with_the_same_steps():
    """Every sample its own cluster: the delete-one steps from the leverages alone equal the general path's (an
    eigendecomposition of each cluster's information removed), and a sample that alone determines a parameter
    still makes that parameter blind (the general path, which names it)."""
    from brdffit._fit import _sandwich as unc

    rng = np.random.default_rng(3)
    x = rng.normal(size=(60, 3)) * np.array([1e-3, 1.0, 1e3])
    r = rng.normal(size=60)
    cl = _clusters(np.arange(60))
    fast = unc.cr3_steps(x, r, cl, np.ones(3, bool))
    a = np.linalg.inv(x.T @ x)
    h = np.einsum("ik,kl,il->i", x, a, x)
    exact = (x @ a) * (r / (1 - h))[:, None]  # HC3's delete-one step, by its definition
    np.testing.assert_allclose(fast[0], exact, rtol=1e-10, atol=1e-14 * np.abs(exact).max())
    np.testing.assert_allclose(fast[1], h, rtol=1e-12)
    lone = x.copy()
    lone[:, 2] = 0.0
    lone[7, 2] = 1.0  # only sample 7 sees the third parameter
    assert unc._singleton_steps(lone, r) is None
    assert list(unc.cr3_steps(lone, r, cl, np.ones(3, bool))[3]) == [False, False, True]


def test_stacked_sandwiches_equal_each_problem_s_own():
    """A batch's stacked covariances (brdffit._fit._stacked) against the per-problem path, problem by problem: one
    with several samples a cluster and one whose single sample determines a parameter get None (the general path)."""
    from brdffit._fit._assemble import _covariance
    from brdffit._fit._sandwich import cr3_steps, jackknife_covariance
    from brdffit._fit._stacked import stacked_sandwiches

    rng = np.random.default_rng(5)
    jacs, rs, counts, scales, cls = [], [], [], [], []
    for p in range(6):
        n = int(rng.integers(20, 80))
        jac = np.zeros((96, 4))  # padding rows after the real ones, as a batch's solutions carry
        jac[:n] = rng.normal(size=(n, 4)) * 10 ** rng.uniform(-2, 2, 4)
        r = np.zeros(96)
        r[:n] = rng.normal(size=n)
        if p == 4:
            jac[:n, 3] = 0.0
            jac[0, 3] = 1.0
        labels = np.arange(n) if p != 5 else np.repeat(np.arange(n // 2 + 1), 2)[:n]
        jacs.append(jac), rs.append(r), counts.append(n), scales.append(0.5 + p), cls.append(_clusters(labels))
    out = stacked_sandwiches(jacs, rs, counts, scales, cls)
    assert out[4] is None and out[5] is None
    for p in range(4):
        n, det = counts[p], np.ones(4, bool)
        jac, r = jacs[p][:n], rs[p][:n]
        cov, s = _covariance(jac, scales[p])
        steps, leverage, idx, blind = cr3_steps(jac, r, cls[p], det)
        np.testing.assert_allclose(out[p].cov, cov, rtol=1e-9)
        np.testing.assert_allclose(out[p].singular_values, s, rtol=1e-9)
        np.testing.assert_allclose(out[p].steps, steps, rtol=1e-8, atol=1e-12 * np.abs(steps).max())
        np.testing.assert_allclose(out[p].leverage, leverage, rtol=1e-9, atol=1e-15)
        # in units of each pair's standard errors, to what the conditioning allows: the columns' scales span 1e4, so
        # J^T J's condition reaches ~1e8 and the two algebras' roundings differ by up to 1e-8 (measured on one CPU)
        for mine, theirs in ((out[p].robust, jackknife_covariance(steps, idx, blind, 4)),
                             (out[p].cr2, cr2_covariance(jac, r, cls[p], det))):
            unit = np.sqrt(np.outer(np.diag(theirs), np.diag(theirs)))
            np.testing.assert_allclose(mine / unit, theirs / unit, rtol=0, atol=1e-7)


def test_stacked_standard_errors_from_the_gram_equal_the_svd_s_and_defer_to_it_when_ill_conditioned():
    """The textbook errors of a batch (the noise passes' moved test) from J^T J where its equilibrated condition
    allows, against the SVD of J: equal to 1e-10 on columns whose scales span 1e6; a problem with two collinear
    columns is left to the SVD, which calls both undetermined; a nearly collinear one (condition ~1e14) too."""
    from brdffit._fit._stacked import _inverse_information, _padded, _well_conditioned_inverse_diagonal, stacked_standard_errors

    rng = np.random.default_rng(11)
    n, k = 5000, 12
    good = rng.normal(size=(n, k)) * np.logspace(-3, 3, k)
    collinear = good.copy()
    collinear[:, 4] = 3.0 * collinear[:, 7]
    near = good.copy()
    near[:, 4] = 3.0 * near[:, 7] * (1.0 + 1e-7 * rng.normal(size=n))
    jacs, rs = [good, collinear, near], [rng.normal(size=n) for _ in range(3)]
    jac, r, _ = _padded(jacs, rs, [n] * 3)
    diagonal, _ = _well_conditioned_inverse_diagonal(jac)
    assert np.all(np.isfinite(diagonal[0])) and np.all(np.isnan(diagonal[1:]))  # the SVD decides the other two
    out = stacked_standard_errors(jacs, rs, [n] * 3)
    a_inv, _, undetermined = _inverse_information(jac)
    svd = np.sqrt(np.diagonal(a_inv, axis1=1, axis2=2) * (np.sum(r * r, axis=1) / (n - k))[:, None])
    np.testing.assert_allclose(out[0], svd[0], rtol=1e-10)
    assert np.isinf(out[1, [4, 7]]).all() and np.isfinite(np.delete(out[1], [4, 7])).all()
    np.testing.assert_array_equal(np.isinf(out[2]), undetermined[2])
    np.testing.assert_allclose(out[2][~undetermined[2]], svd[2][~undetermined[2]], rtol=1e-12)
