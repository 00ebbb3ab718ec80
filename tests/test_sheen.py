"""The sheen of fabrics (docs/conventions.md section 3a): Estevez & Kulla's Charlie distribution with the smooth
visibility term, as MaterialX's sheen_bsdf evaluates it, against 50-digit values, and recovered from data."""

import jax
import numpy as np
import pytest
import reference as ref
from test_terms import COS_EXTREMES, DTYPES, _check_against

import brdffit
from brdffit._terms._sheen import d_charlie, sheen_visibility

FABRIC = "lambert+sheen"


@pytest.mark.parametrize("dtype", DTYPES)
def test_charlie_against_mpmath_at_extremes(dtype):
    points = [(c, r) for c in COS_EXTREMES for r in (0.005, 0.07, 0.3, 1.0)]
    _check_against(d_charlie, ref.d_charlie, points, dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_the_smooth_visibility_against_mpmath(dtype):
    points = [(a, b) for a in (1.0, 0.5, 1e-3, 1e-6) for b in (1.0, 0.3, 1e-6, 0.0)]
    _check_against(sheen_visibility, ref.sheen_visibility, points, dtype)


def test_charlie_is_normalized_over_the_hemisphere_of_half_vectors():
    """D integrates to 1 against cos(theta_h) over the hemisphere, as a microfacet distribution does."""
    t = np.linspace(0.0, np.pi / 2, 20001)
    for r in (0.1, 0.4, 1.0):
        d = np.asarray(d_charlie(np.cos(t), r))
        assert 2 * np.pi * np.trapezoid(d * np.cos(t) * np.sin(t), t) == pytest.approx(1.0, rel=1e-4)


def test_sheen_is_reciprocal_brightest_at_the_rim_and_its_gradients_finite():
    rng = np.random.default_rng(5)
    ti, to, dphi = rng.uniform(0, 89.9, 300), rng.uniform(0, 89.9, 300), rng.uniform(0, 360, 300)
    forward = brdffit.direction(ti, 0.0), brdffit.direction(to, dphi)
    geom, back = brdffit.Geometry.from_vectors(*forward), brdffit.Geometry.from_vectors(*forward[::-1])
    m, p = brdffit.model("sheen"), {"ks_s": 1.0, "r_s": 0.3}
    np.testing.assert_allclose(m.brdf(p, geom), m.brdf(p, back), rtol=1e-12)
    rim = brdffit.Geometry.from_degrees(80.0, 0.0, 80.0, 0.0)  # back-scattering at grazing: theta_h near 90
    top = brdffit.Geometry.from_degrees(10.0, 0.0, 10.0, 180.0)  # the mirror direction near the normal
    assert float(m.brdf(p, rim)) > 10 * float(m.brdf(p, top))

    def value(r, cos_h):
        return d_charlie(cos_h, r) * sheen_visibility(0.2, 0.0)

    for r, cos_h in [(1e-3, 1.0), (1.0, 0.0), (0.3, 1.0 - 1e-12)]:
        assert all(np.isfinite(float(g)) for g in jax.grad(value, argnums=(0, 1))(r, cos_h))


TRUTH = {"kd": 0.3, "ks_s": 0.6, "r_s": 0.25}


def _fabric(n: int) -> brdffit.Measurements:
    """A fabric over scattered directions, 2 % proportional noise."""
    rng = np.random.default_rng(11)
    ti, to, po = rng.uniform(0, 85, n), rng.uniform(0, 85, n), rng.uniform(0, 360, n)
    f = np.asarray(brdffit.model(FABRIC).brdf(TRUTH, brdffit.Geometry.from_degrees(ti, 0 * ti, to, po)))
    return brdffit.Measurements(ti, 0 * ti, to, po, f * (1 + 0.02 * rng.standard_normal(n)))


@pytest.mark.slow
def test_a_fabric_s_sheen_is_recovered():
    m = _fabric(2500)
    r = brdffit.fit(m, FABRIC, visual=False)
    assert r.converged, r.message
    for name, value in TRUTH.items():
        assert r.params[name] == pytest.approx(value, rel=0.03), name
        assert abs(r.params[name] - value) < 4 * r.stderr[name], name
    lambert = brdffit.fit(m, "lambert", visual=False)
    assert lambert.unexplained > 5 * r.unexplained  # the rim's brightening is what Lambert cannot do


@pytest.mark.slow
def test_the_posterior_of_a_sheen_covers_the_truth():
    m = _fabric(800)
    r = brdffit.fit(m, FABRIC, method="mcmc", max_steps=3000, seed=2)
    assert r.converged, r.message
    for name, value in TRUTH.items():
        assert abs(r.params[name] - value) < 3 * r.stderr[name], name
