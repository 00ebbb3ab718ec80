"""Fitting for what shows (docs/conventions.md section 5e): the visual objective, its solve and its errors."""

import numpy as np
import pytest

import brdffit
from brdffit._judge._visual_fit import visual_problem

TWO_LOBES = "lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel"


def _coat_over_base():
    return brdffit.synthesize("mgo", model=TWO_LOBES, pattern="in-plane", seed=3, noise=0.003, channels="rgb",
                              params={"c3": 0.05, "ks": 1.0, "n": 1.5, "kd": 0.05, "c3_2": 0.4, "ks_2": 1.0,
                                      "n_2": 2.0}).replace(sigma=None)


@pytest.mark.slow
def test_the_objective_s_residuals_are_the_verdict_s_delta_e_in_jax():
    """At any parameters, the JAX residuals of a direction, divided by the square root of its weight, have the norm
    of the verdict's ΔE_ITP there (NumPy, checked against colour-science in tests/test_colour_tables.py)."""
    from brdffit._fit._visual_objective import visual_residuals

    m = _coat_over_base()
    r = brdffit.fit(m, "ggx")
    problem = visual_problem(m, r)
    mod = brdffit.model("ggx")
    res = np.asarray(visual_residuals(mod, r.params, mod.param_names, r.channels, problem)).reshape(-1, 3)
    # (720 dI, 360 dCt, 720 dCp): ΔE_ITP = 720 |dI, dCt / 2, dCp| is their norm
    per_direction = np.sqrt(np.sum(res**2, axis=1)) / problem.sqrt_weight
    v = r.visual
    np.testing.assert_allclose(per_direction, v.per_direction[v.weight > 0], rtol=1e-9, atol=1e-9)


@pytest.mark.slow
def test_the_visual_fit_shows_less_misfit_than_the_likelihood_fit_of_the_same_model():
    m = _coat_over_base()
    likelihood = brdffit.fit(m, "ggx")
    visual = brdffit.fit(m, "ggx", objective="visual")
    assert visual.converged and visual.residual == "visual"
    lv, vv = likelihood.visual, visual.visual
    # what it minimises, from the likelihood fit's optimum: the weighted mean squared ΔE (here also the p95)
    msq = lambda v: float(np.sum(v.weight * v.per_direction**2))  # noqa: E731
    assert msq(vv) < msq(lv) and vv.delta_e["p95"] < lv.delta_e["p95"]
    assert vv.noise_floor == lv.noise_floor  # both meet the same bar
    assert visual.adequate is False  # the statistical verdict is still judged, at the new parameters
    j = visual.to_json()
    assert j["residual"] == "visual" and j["aic"] is None


@pytest.mark.slow
def test_the_visual_fit_of_the_right_model_recovers_it_within_its_sandwich_errors():
    m = brdffit.synthesize("mgo", model="blinn", pattern="in-plane", noise=0.01, channels="rgb", seed=2).replace(sigma=None)
    truth = {"c3": 0.35, "n": 1.8}
    likelihood, visual = brdffit.fit(m, "blinn"), brdffit.fit(m, "blinn", objective="visual")
    assert visual.converged and visual.visual.adequate
    for name, value in truth.items():
        e, ref = visual.estimates[name], likelihood.estimates[name]
        assert e.stderr is not None and abs(e.value - value) < 4 * e.stderr, (name, e)
        assert 0.2 < e.stderr / ref.stderr < 5, (name, e.stderr, ref.stderr)  # the same data's information


def test_the_visual_objective_is_refused_where_it_does_not_apply():
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=1)
    with pytest.raises(ValueError, match="unknown objective 'pretty'"):
        brdffit.fit(m, "blinn", objective="pretty")
    with pytest.raises(ValueError, match="use method 'lsq'"):
        brdffit.fit(m, "blinn", method="mcmc", objective="visual")
