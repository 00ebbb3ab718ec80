"""The diffuse body under a dielectric coat (docs/conventions.md section 3a): ``coated-diffuse`` (Mitsuba 3's
``plastic``) and the ``roughplastic`` preset, against Mitsuba 3 at every angle, recovered from Mitsuba-made data,
and exported back to Mitsuba."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from mitsuba_reference import evaluate, hemisphere, measurements, mitsuba
from test_terms import COS_EXTREMES, DTYPES, _check_against

import brdffit
from brdffit._models._model import ModelError
from brdffit._terms._coated import smooth_coat_factor
from brdffit._terms._fresnel import fresnel
from brdffit._terms._rough_coat import internal_reflectance, rough_coat_factor, transmittance_table

# every incidence and view up to 89.9 degrees, the view's azimuth all round: grazing included
GRAZING = hemisphere(theta_i=(0.0, 15.0, 45.0, 70.0, 85.0, 89.0, 89.9), phi_i=(0.0,), theta_o_step=6.0,
                     phi_o_step=37.0, max_theta=89.9)
ROUGH = dict(kd=0.45, ks=0.8, c3=0.18, n=1.55)


def roughplastic(kd, ks, c3, n) -> dict:
    return {"type": "roughplastic", "distribution": "ggx", "alpha": c3, "int_ior": n, "ext_ior": 1.0,
            "diffuse_reflectance": {"type": "rgb", "value": kd}, "specular_reflectance": {"type": "rgb", "value": ks}}


def plastic(kd, n) -> dict:
    return {"type": "plastic", "int_ior": n, "ext_ior": 1.0, "diffuse_reflectance": {"type": "rgb", "value": kd}}


def _ours(model, params, angles):
    return np.asarray(brdffit.model(model).brdf(params, brdffit.Geometry.from_degrees(*angles)))


@pytest.mark.parametrize("dtype", DTYPES)
def test_the_smooth_coat_against_mpmath_at_extremes(dtype):
    points = [(a, b, n) for a in COS_EXTREMES[::2] for b in (1.0, 0.3, 1e-6, 0.0) for n in (1.0, 1.0001, 1.5, 3.0)]
    _check_against(smooth_coat_factor, ref.smooth_coat_factor, points, dtype)


@pytest.mark.parametrize("case", [dict(kd=0.45, ks=0.8, c3=0.18, n=1.55), dict(kd=0.9, ks=0.3, c3=0.02, n=1.33),
                                  dict(kd=0.2, ks=1.0, c3=0.7, n=2.4)])
def test_roughplastic_equals_mitsuba_at_every_angle(case):
    mi = mitsuba()
    theirs = evaluate(mi.load_dict(roughplastic(**case)), *GRAZING)
    ours = _ours("roughplastic", case, GRAZING)
    shown = theirs > 0
    assert shown.mean() > 0.99  # Mitsuba's 0 only where its float32 D underflows
    np.testing.assert_allclose(ours[shown], theirs[shown], rtol=1e-4)
    assert np.all(ours[~shown] < 1e-12 * ours.max())


@pytest.mark.parametrize("kd,n", [(0.6, 1.7), (0.1, 1.05), (1.0, 3.0)])
def test_plastic_equals_mitsuba_at_every_angle(kd, n):
    mi = mitsuba()
    theirs = evaluate(mi.load_dict(plastic(kd, n)), *GRAZING)
    np.testing.assert_allclose(_ours("plastic", {"kd": kd, "n": n}, GRAZING), theirs, rtol=1e-4)
    assert brdffit.model("plastic").param_names == ("kd", "n")


def test_a_smooth_rough_coat_transmits_one_minus_fresnel():
    """As alpha -> 0 every visible normal is the surface's: T(mu) = 1 - F(mu, n) at the table's cosines (all but
    mu = 1e-6, where alpha tan(theta) is not small until alpha is below 1e-6)."""
    mu = np.maximum(1e-6, np.linspace(0, 1, 64))
    np.testing.assert_allclose(transmittance_table(1e-6, 1.5)[1:], 1 - np.asarray(fresnel(mu[1:], 1.5)), rtol=1e-4)
    # R from inside, smooth: total internal reflection above the critical angle
    assert float(internal_reflectance(1e-5, 1.5)) == pytest.approx(
        2 * np.mean(np.asarray(fresnel(mu, 1 / 1.5)) * mu), rel=1e-4)


def test_the_coat_is_reciprocal_and_its_gradients_are_finite_at_the_extremes():
    rng = np.random.default_rng(3)
    ti, to, dphi = rng.uniform(0, 90, 200), rng.uniform(0, 90, 200), rng.uniform(0, 360, 200)
    forward = brdffit.direction(ti, 0.0), brdffit.direction(to, dphi)
    geom, back = brdffit.Geometry.from_vectors(*forward), brdffit.Geometry.from_vectors(*forward[::-1])
    m = brdffit.model("roughplastic")
    np.testing.assert_allclose(m.brdf(ROUGH, geom), m.brdf(ROUGH, back), rtol=1e-12)

    def value(c3, n, cos_i):
        return rough_coat_factor(cos_i, 0.4, c3, n)

    gradient = jax.jit(jax.grad(value, argnums=(0, 1, 2)))
    for c3, n, cos_i in [(1e-4, 1.0, 1.0), (1e-4, 1.0 + 1e-9, 0.0), (0.5, 1.5, 1e-9), (1.0, 50.0, 0.5)]:
        assert np.isfinite(float(value(c3, n, cos_i)))
        assert all(np.isfinite(float(g)) for g in gradient(c3, n, cos_i)), (c3, n, cos_i)
    per_channel = rough_coat_factor(0.5, 0.5, jnp.array([[0.1], [0.3]]), jnp.array([[1.5], [1.5]]))
    assert per_channel.shape == (2, 1) and float(per_channel[0, 0]) != pytest.approx(float(per_channel[1, 0]))


@pytest.mark.slow
@pytest.mark.parametrize("alpha, n", [(0.05, 1.2), (0.4, 1.5), (0.9, 3.0)])
def test_the_integrals_linearise_to_their_forward_derivative(alpha, n):
    """R_int's and T's derivatives, computed in forward mode with the value (what a solver's linearisation and a
    gradient see), are the integrals' own."""
    from brdffit._terms._rough_coat import _internal_reflectance, _transmittance_table

    alpha, n = jnp.asarray(alpha), jnp.asarray(n)
    for wrapped, raw in ((internal_reflectance, _internal_reflectance), (transmittance_table, _transmittance_table)):
        value, linear = jax.linearize(wrapped, alpha, n)
        want = jax.jacfwd(raw, argnums=(0, 1))(alpha, n)
        np.testing.assert_allclose(np.asarray(value), np.asarray(raw(alpha, n)), rtol=1e-15)
        for k, (t_alpha, t_n) in enumerate(((1.0, 0.0), (0.0, 1.0))):
            np.testing.assert_allclose(np.asarray(linear(t_alpha, t_n)), np.asarray(want[k]), rtol=1e-13, atol=1e-15)
    grad = jax.grad(lambda a, b: internal_reflectance(a, b), argnums=(0, 1))(alpha, n)
    np.testing.assert_allclose([float(g) for g in grad], [float(w) for w in jax.jacfwd(
        _internal_reflectance, argnums=(0, 1))(alpha, n)], rtol=1e-13)


def test_coated_diffuse_shares_the_lobes_index():
    m = brdffit.model("coated-diffuse+trowbridge-reitz+smith+fresnel")
    assert m.param_names == ("kd", "n", "ks", "c3")
    with pytest.raises(ModelError, match="fresnel-conductor"):
        brdffit.model("coated-diffuse+trowbridge-reitz+smith+fresnel-conductor")


@pytest.fixture(scope="module")
def rough_fit():
    mitsuba()
    data = measurements(roughplastic(**ROUGH), hemisphere(theta_i=(0.0, 20.0, 40.0, 60.0, 75.0, 85.0)))
    return data, brdffit.fit(data, "roughplastic")


@pytest.mark.slow
def test_roughplastic_parameters_come_back_from_mitsuba_data(rough_fit):
    _, r = rough_fit
    assert r.converged, r.message
    assert r.params["c3"] == pytest.approx(ROUGH["c3"], rel=0.02)
    assert r.params["n"] == pytest.approx(ROUGH["n"], rel=0.02)
    assert r.params["kd"] == pytest.approx(ROUGH["kd"], rel=0.02)
    assert r.params["ks"] == pytest.approx(ROUGH["ks"], rel=0.02)
    for name, truth in ROUGH.items():  # the stated errors cover the truth
        assert abs(r.params[name] - truth) < 4 * r.stderr[name], name


@pytest.mark.slow
def test_roughplastic_export_round_trips_through_mitsuba(rough_fit):
    mi = mitsuba()
    _, r = rough_fit
    xml = brdffit.to_mitsuba_xml(r)
    assert 'type="roughplastic"' in xml and brdffit.to_plain_json(r)["mitsuba"]["exact"] is True
    theirs = evaluate(mi.load_string(xml), *GRAZING)
    shown = theirs > 0
    np.testing.assert_allclose(_ours("roughplastic", r.params, GRAZING)[shown], theirs[shown], rtol=1e-4)


@pytest.mark.slow
def test_plastic_fit_and_export_round_trip():
    mi = mitsuba()
    data = measurements(plastic(0.6, 1.7), hemisphere(theta_i=(0.0, 20.0, 40.0, 60.0, 75.0, 85.0)))
    r = brdffit.fit(data, "plastic")
    assert r.converged, r.message
    assert r.params["kd"] == pytest.approx(0.6, rel=0.01) and r.params["n"] == pytest.approx(1.7, rel=0.03)
    xml = brdffit.to_mitsuba_xml(r)
    assert 'type="plastic"' in xml
    np.testing.assert_allclose(evaluate(mi.load_string(xml), *GRAZING), _ours("plastic", r.params, GRAZING), rtol=1e-4)
    with pytest.raises(ValueError, match="roughplastic"):
        brdffit.to_mitsuba_dict(brdffit.fit(data, "coated-diffuse+trowbridge-reitz+smith+fresnel"))


@pytest.mark.parametrize("dtype", DTYPES)
def test_fresnel_transmittance_against_mpmath_at_extremes(dtype):
    from brdffit._terms._fresnel import fresnel_transmittance

    points = [(c, n) for c in (0.0, 1e-9, 1e-6, 0.01, 0.3, 0.9, 1.0) for n in (0.5, 1 / 1.5, 1.0, 1 + 1e-9, 1.5, 200.0)]
    _check_against(fresnel_transmittance, lambda c, n: 1 - ref.fresnel(c, n), points, dtype)
