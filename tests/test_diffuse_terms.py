"""Diffuse terms other than Lambert (docs/conventions.md section 3b): Minnaert's limb darkening."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from test_terms import COS_EXTREMES, DTYPES, _check_against

import brdffit
from brdffit._terms._minnaert import minnaert_factor

MINNAERT_BLINN = "minnaert+trowbridge-reitz+v-groove+fresnel"


@pytest.mark.parametrize("dtype", DTYPES)
def test_minnaert_against_mpmath_at_extremes(dtype):
    points = [(a, b, k) for a in COS_EXTREMES[::2] for b in (1.0, 0.3, 1e-6, 0.0) for k in (1.0, 1.05, 1.8, 4.0)]
    _check_against(minnaert_factor, ref.minnaert_factor, points, dtype)


def test_minnaert_at_one_is_lambert_and_is_reciprocal():
    rng = np.random.default_rng(1)
    ti, to, dphi = rng.uniform(0, 89.9, 300), rng.uniform(0, 89.9, 300), rng.uniform(0, 360, 300)
    lambert, minnaert = brdffit.model("blinn"), brdffit.model(MINNAERT_BLINN)
    p = {"kd": 0.4, "ks": 0.7, "c3": 0.2, "n": 1.5}
    forward = brdffit.direction(ti, 0.0), brdffit.direction(to, dphi)
    geom, back = brdffit.Geometry.from_vectors(*forward), brdffit.Geometry.from_vectors(*forward[::-1])
    np.testing.assert_allclose(minnaert.brdf({**p, "k_m": 1.0}, geom), lambert.brdf(p, geom), rtol=1e-15)
    darker = minnaert.brdf({**p, "k_m": 2.2}, geom)
    np.testing.assert_allclose(darker, minnaert.brdf({**p, "k_m": 2.2}, back), rtol=1e-12)
    assert np.all(darker <= lambert.brdf(p, geom) * (1 + 1e-12))  # (cos cos)^(k - 1) <= 1: darker everywhere


def test_minnaert_gradients_are_finite_on_the_horizon():
    def f(k_m, kd):
        geom = brdffit.Geometry.from_vectors(brdffit.direction(90.0, 0.0), brdffit.direction(30.0, 180.0))
        return brdffit.model("minnaert").brdf({"kd": kd, "k_m": k_m}, geom)

    for k in (1.0, 1.5):
        value, grads = jax.value_and_grad(f, argnums=(0, 1))(jnp.float64(k), jnp.float64(0.5))
        assert np.isfinite(float(value)) and all(np.isfinite(float(g)) for g in grads)


@pytest.mark.slow
def test_a_limb_darkened_body_is_recovered_and_lambert_cannot_hide_it():
    truth = {"kd": 0.5, "k_m": 1.8, "ks": 0.6, "c3": 0.2, "n": 1.5}
    m = brdffit.synthesize("mgo", model=MINNAERT_BLINN, pattern="in-plane", noise=0.01, seed=4, params=truth)
    r = brdffit.fit(m, MINNAERT_BLINN)
    for name in ("k_m", "c3", "kd"):
        e = r.estimates[name]
        assert abs(e.value - truth[name]) < 4 * e.stderr and abs(e.value / truth[name] - 1) < 0.03, (name, e)
    assert r.visual.adequate
    lambert = brdffit.fit(m, "blinn")
    assert not lambert.visual.adequate and not lambert.adequate


def test_minnaert_has_no_family_switch_and_no_mitsuba_export_and_a_renderer_target_names_the_loss():
    from brdffit._report._export import _check_exportable

    members = [brdffit.model(f) for f in ("blinn", "torrance-sparrow", MINNAERT_BLINN, "lambert", "minnaert")]
    shared = brdffit.families(members)
    assert MINNAERT_BLINN not in shared and "minnaert" not in shared and "lambert" in shared
    with pytest.raises(ValueError, match="minnaert diffuse term: Mitsuba 3's diffuse is Lambert"):
        _check_exportable(brdffit.model(MINNAERT_BLINN))
    with pytest.raises(brdffit.ModelError, match=r"two diffuse components \(lambert, minnaert\)"):
        brdffit.model("lambert+minnaert")
