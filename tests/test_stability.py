"""Fits of extreme materials: they converge to the truth within the reported uncertainty, or they
say in words what is wrong. Never a NaN presented as an answer."""

import json
import math
import zlib

import numpy as np
import pytest

import brdffit

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"


def _assert_honest(r, truth, names):
    text = json.dumps(r.to_json())
    assert "NaN" not in text and "Infinity" not in text
    assert all(math.isfinite(v) for v in r.params.values())
    if not r.converged:
        assert r.message and "nan" not in r.message.lower()
        return "failed in words"
    verdicts = []
    for k in names:
        e = r.estimates[k]
        flagged = e.note is not None or any(w.startswith(f"{k} ") for w in r.warnings) or any(
            "chi^2/dof" in w for w in r.warnings)
        within = e.stderr is not None and abs(e.value - truth[k]) <= 4 * e.stderr
        assert within or flagged, (k, e, truth[k], r.warnings)
        verdicts.append("within" if within else "flagged")
    return verdicts


CASES = {
    "near mirror c3 = 0.02": dict(material="glass", params={"c3": 0.02}, pattern="in-plane", noise=0.02),
    "near diffuse c3 = 0.98": dict(material="mgo", params={"c3": 0.98}, pattern="hemisphere", samples=800, noise=0.02),
    "n = 1.0001": dict(material="mgo", params={"n": 1.0001}, pattern="hemisphere", samples=800, noise=0.02),
    "n = 1000": dict(material="aluminium", params={"n": 1000.0}, pattern="in-plane", noise=0.02),
    "20 samples": dict(material="mgo", pattern="hemisphere", samples=20, noise=0.02),
    "30 % noise": dict(material="mgo", pattern="hemisphere", samples=800, noise=0.30),
}


@pytest.mark.parametrize("case", list(CASES))
def test_extreme_materials_are_fitted_or_fail_in_words(case):
    kw = dict(CASES[case])
    m = brdffit.synthesize(kw.pop("material"), seed=zlib.crc32(case.encode()) % 1000, **kw)
    truth = {k: float(m.metadata[f"true_{k}"]) for k in ("kd", "ks", "c3", "n")}
    r = brdffit.fit(m, "blinn")
    _assert_honest(r, truth, ("c3", "n"))


def _eight_decades():
    return brdffit.synthesize("glass", pattern="in-plane", params={"c3": 0.01, "kd": 1e-7, "ks": 10.0}, floor=1e-12,
                              seed=3)


def test_eight_decades_of_dynamic_range():
    m = _eight_decades()
    assert m.value.max() / m.value.min() > 1e8
    truth = {k: float(m.metadata[f"true_{k}"]) for k in ("kd", "ks", "c3", "n")}
    for residual in ("absolute", "log"):
        r = brdffit.fit(m, "blinn", residual=residual)
        assert r.converged, r.message
        assert _assert_honest(r, truth, ("kd", "c3", "n"))
        if residual == "absolute":
            # undamped Gauss-Newton cycles here; Levenberg-Marquardt takes over and says why
            assert r.continuation == "LevenbergMarquardt (after GaussNewton: nonlinear_max_steps_reached)"
        else:
            assert r.continuation == "GaussNewton"


def test_data_only_near_grazing():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=4000, seed=4)
    grazing = m.select((m.theta_i >= 75) & (m.theta_o >= 75))
    assert 20 < len(grazing) < 200
    truth = {"c3": 0.35, "n": 1.8}
    _assert_honest(brdffit.fit(grazing, "blinn"), truth, ("c3", "n"))


def test_gross_outliers_are_reported():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=600, seed=5)
    value = m.value.copy()
    value[::100] *= 20.0  # six gross outliers
    bad = m.replace(value=value)
    r = brdffit.fit(bad, "blinn")
    assert any("chi^2/dof" in w and "outliers" in w for w in r.warnings)
    _assert_honest(r, {"c3": 0.35, "n": 1.8}, ("c3", "n"))


def test_float32_says_when_it_is_not_enough():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=20000, noise=1e-5, floor=1e-9, seed=6)
    r = brdffit.fit(m, "blinn", dtype="float32")
    assert any("float32" in w and "float64" in w for w in r.warnings)
    r64 = brdffit.fit(m, "blinn")
    assert not any("float32" in w for w in r64.warnings)
    assert r64.params["c3"] == pytest.approx(0.35, rel=1e-4)


def test_nan_input_never_becomes_an_answer():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=50, seed=7)
    with pytest.raises(brdffit.MeasurementError, match="not finite"):
        m.replace(value=np.where(np.arange(50) == 3, np.nan, m.value))


def test_batch_fallback_matches_single_fits():
    """In a batch, only the problem whose Gauss-Newton continuation fails is solved again, and it gets the
    same answer as alone."""
    hard = _eight_decades()
    easy = brdffit.synthesize("glass", pattern="in-plane", params={"c3": 0.2}, seed=8)
    batch = brdffit.fit_many([hard, easy], "blinn", residual="absolute")
    assert batch[0].continuation.startswith("LevenbergMarquardt") and batch[1].continuation == "GaussNewton"
    for r, m in zip(batch, (hard, easy)):
        alone = brdffit.fit(m, "blinn", residual="absolute")
        assert r.converged and alone.converged
        for k, v in alone.params.items():
            assert r.params[k] == pytest.approx(v, rel=1e-7), k


def _grid(m):
    """The float32 grid's costs of every start for ``m`` (brdffit._fit._solve._grid_costs), and the float64 costs."""
    import jax
    import jax.numpy as jnp

    from brdffit._fit import _solve
    from brdffit._fit._objective import _cost, _make_spec
    from brdffit._fit._problem import pack, padded_length

    spec = _make_spec(brdffit.model("blinn"), "absolute", m.quantity, {}, {}, 200, 1e-10)
    data = jax.tree_util.tree_map(lambda x: x[0], pack([m], "absolute", m.quantity, length=padded_length(len(m)),
                                                       dtype=jnp.float64))
    starts = jnp.asarray(_solve._start_grid(spec)[0])
    lo = _solve._grid_costs(spec, data, data.geometry, {}, starts)
    hi = jax.vmap(lambda u: _cost(spec, data, data.geometry, {}, u))(starts)
    return np.asarray(lo, float), np.asarray(hi)


@pytest.mark.parametrize("factor", [1.0, 1e-25, 1e25])
def test_the_float32_grid_ranks_the_starts_as_float64_at_any_sigma(factor):
    """The grid of starts is evaluated in float32, rescaled so that predicting zero costs 1: with sigma scaled by
    1e-25 (costs 1e50, beyond float32) or 1e25 (1e-50, below it) its costs stay finite and nonzero, in the same order
    as float64's, proportional to them to float32's accuracy (without the rescaling: inf, and 0)."""
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=400, noise=0.02, seed=11)
    lo, hi = _grid(m.replace(sigma=np.full(len(m), 0.02 * factor)))
    assert np.all(np.isfinite(lo)) and np.all(lo > 0)
    assert np.argmin(lo) == np.argmin(hi)
    np.testing.assert_allclose(lo / lo.min(), hi / hi.min(), rtol=1e-3)


def test_a_fit_does_not_depend_on_the_scale_of_sigma():
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=400, noise=0.02, seed=11)
    m = m.replace(sigma=np.full(len(m), 0.02))
    base = brdffit.fit(m, "blinn", residual="absolute", visual=False)
    for factor in (1e-25, 1e25):
        scaled = brdffit.fit(m.replace(sigma=m.sigma * factor), "blinn", residual="absolute", visual=False)
        assert scaled.converged, scaled.message
        for k in ("kd", "ks", "c3", "n"):
            assert scaled.params[k] == pytest.approx(base.params[k], rel=1e-6), (factor, k)


def test_a_fit_does_not_depend_on_the_units_of_the_values():
    """The same surface's values x 1e-20 or 1e-8, without sigma: the default path (the noise model) gives the same
    roughness and index, and amplitudes in proportion. (Not x 1e20: kd <= 1 in a calibrated BRDF, a bound.)"""
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=400, noise=0.02, seed=12)
    base = brdffit.fit(m, "blinn", visual=False)
    for factor in (1e-20, 1e-8):
        scaled = brdffit.fit(m.replace(value=m.value * factor), "blinn", visual=False)
        assert scaled.converged, scaled.message
        for k in ("c3", "n"):
            assert scaled.params[k] == pytest.approx(base.params[k], rel=1e-6), (factor, k)
        assert scaled.params["kd"] == pytest.approx(base.params["kd"] * factor, rel=1e-6)
