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
@pytest.mark.parametrize("channels", ["rgb", None])
def test_the_structured_derivative_is_the_chain_rule_of_the_residuals(channels):
    """The solve's residuals, whose forward derivative is each channel's by its model's parameters carried through
    each direction's colour map, equal the plain residuals, and their Jacobian (and its transpose, which the
    solver's gradient uses) equals forward differentiation of every flat parameter through every channel."""
    import jax
    import jax.numpy as jnp

    from brdffit._fit._visual_objective import structured_residuals, visual_residuals

    m = brdffit.synthesize("mgo", model="blinn", pattern="in-plane", seed=4, noise=0.01, channels=channels)
    r = brdffit.fit(m.replace(sigma=None), "blinn", visual=False, check_energy=False)
    mod, problem = brdffit.model("blinn"), visual_problem(m, r)
    labels = tuple(r.channels)
    free = [k for k, e in r.estimates.items() if not e.fixed]
    held = {k: jnp.asarray(v) for k, v in r.params.items() if k not in free}
    x = jnp.asarray([r.params[k] for k in free]) * 1.03  # off the optimum: every residual non-zero

    def plain(x):
        return visual_residuals(mod, {**held, **dict(zip(free, x))}, mod.param_names, labels, problem)

    structured = structured_residuals(mod, held, free, mod.param_names, labels, problem)
    np.testing.assert_array_equal(np.asarray(structured(x)), np.asarray(plain(x)))
    want = np.asarray(jax.jacfwd(plain)(x))
    assert np.abs(want).max() > 0 and want.shape == (problem.measured.size, len(free))
    got = np.asarray(jax.jacfwd(structured)(x))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    cotangent = jnp.linspace(-1.0, 1.0, want.shape[0])
    transposed = jax.linear_transpose(jax.linearize(structured, x)[1], x)(cotangent)[0]
    np.testing.assert_allclose(np.asarray(transposed), want.T @ np.asarray(cotangent), rtol=1e-11,
                               atol=1e-12 * np.abs(want).max() * want.shape[0])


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
