"""EON (energy-preserving Oren-Nayar) and Burley's diffuse as components (docs/conventions.md section 3a): their
closed forms at 50 digits, EON's white furnace, r_d = 0 as Lambert, Burley against Mitsuba 3, the linearised
solve of EON's kd against the exact nonlinear least squares; and every diffuse term (Minnaert's too) recovered in
fit, fit_many, compare, MCMC and select."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from scipy.optimize import least_squares
from test_terms import DTYPES, REPRESENTABLE, TOL

import brdffit
from brdffit._terms._burley import burley_factor
from brdffit._terms._eon import eon_factor, fon_albedo, fon_average_albedo

EON_BLINN = "eon+trowbridge-reitz+v-groove+fresnel"
BURLEY_BLINN = "burley+trowbridge-reitz+v-groove+fresnel"
MUS = [1.0, 1 - 1e-12, 1 - 1e-6, 0.9, 0.5, 0.1, 1e-5, 0.0]


def _l_dot_e(mu_i, mu_o, cos_phi):
    return mu_i * mu_o + np.sqrt(max(0.0, 1 - mu_i**2)) * np.sqrt(max(0.0, 1 - mu_o**2)) * cos_phi


@pytest.mark.parametrize("dtype", DTYPES)
def test_eon_against_the_paper_at_50_digits(dtype):
    """Every sign of s (forward, side, back scattering), both horizons, normal incidence, r_d 0 to 1."""
    for mu_i, mu_o, cos_phi, kd, r in itertools.product(MUS[::2], MUS[1::2], (1.0, 0.0, -1.0), (0.3, 1.0),
                                                         (0.0, 1e-6, 0.5, 1.0)):
        args = [np.asarray(a, dtype) for a in (mu_i, mu_o, _l_dot_e(mu_i, mu_o, cos_phi), kd, r)]
        want = ref.eon_factor(*args)
        got = eon_factor(*(jnp.asarray(a) for a in args))
        assert got.dtype == dtype
        assert abs(float(got) - float(want)) <= TOL[dtype] * max(abs(float(want)), REPRESENTABLE[dtype]), (args, got)


def test_eon_gradients_are_finite_at_the_extremes():
    grad = jax.jit(jax.grad(lambda kd, r, mi, mo, le: eon_factor(mi, mo, le, kd, r), argnums=(0, 1)))
    for mu_i, mu_o, cos_phi, r in itertools.product((1.0, 1e-5, 0.0), (1.0, 0.5, 0.0), (1.0, -1.0), (0.0, 0.6, 1.0)):
        g = grad(0.5, r, mu_i, mu_o, _l_dot_e(mu_i, mu_o, cos_phi))
        assert all(np.isfinite(float(x)) for x in g), (mu_i, mu_o, cos_phi, r, g)


def test_eon_at_zero_roughness_is_lambert_and_is_reciprocal():
    rng = np.random.default_rng(3)
    ti, to, dphi = rng.uniform(0, 89.9, 400), rng.uniform(0, 89.9, 400), rng.uniform(0, 360, 400)
    forward = brdffit.direction(ti, 0.0), brdffit.direction(to, dphi)
    geom, back = brdffit.Geometry.from_vectors(*forward), brdffit.Geometry.from_vectors(*forward[::-1])
    p = {"kd": 0.4, "ks": 0.7, "c3": 0.2, "n": 1.5}
    lambert = brdffit.model("blinn").brdf(p, geom)
    np.testing.assert_allclose(brdffit.model(EON_BLINN).brdf({**p, "r_d": 0.0}, geom), lambert, rtol=1e-15)
    rough = brdffit.model("eon").brdf({"kd": 0.8, "r_d": 0.9}, geom)
    np.testing.assert_allclose(rough, brdffit.model("eon").brdf({"kd": 0.8, "r_d": 0.9}, back), rtol=1e-12)
    assert not np.allclose(rough, 0.8 / np.pi, rtol=0.05)  # and at r_d > 0 it is not Lambert


@pytest.mark.parametrize("r", [0.3, 1.0])
def test_eon_white_furnace_and_its_average_albedo(r):
    """kd = 1 reflects every incidence's light (the point of EON; Fujii's Oren-Nayar alone loses up to 17 %),
    kd < 1 less; and E_avg = 2 int E(mu) mu dmu. Gauss-Legendre over the hemisphere (64 x 128 nodes)."""
    x, w = np.polynomial.legendre.leggauss(64)
    mu, w_mu = 0.5 * (x + 1), 0.5 * w
    phi_x, phi_w = np.polynomial.legendre.leggauss(128)
    phi, w_phi = np.pi * (phi_x + 1), np.pi * phi_w
    m_i, p_i = (a.ravel() for a in np.meshgrid(mu, phi, indexing="ij"))
    weights = np.outer(w_mu, w_phi).ravel()
    for mu_o in (1.0, 0.7, 0.2, 0.01):
        l_dot_e = m_i * mu_o + np.sqrt(1 - m_i**2) * np.sqrt(1 - mu_o**2) * np.cos(p_i)
        albedo = [float(np.sum(weights * np.asarray(eon_factor(m_i, mu_o, l_dot_e, kd, r)) * kd / np.pi * m_i))
                  for kd in (1.0, 0.5)]
        assert albedo[0] == pytest.approx(1.0, abs=2e-4), mu_o
        assert albedo[1] < 0.5
        if mu_o > 0.05:  # what the single scattering alone keeps: less, which the compensation makes up
            assert float(fon_albedo(mu_o, r)) < 1 - 0.03 * r
    assert float(fon_average_albedo(r)) == pytest.approx(2 * np.sum(w_mu * np.asarray(fon_albedo(mu, r)) * mu),
                                                         rel=1e-9)


@pytest.mark.parametrize("dtype", DTYPES)
def test_burley_against_mpmath(dtype):
    for cl, ce, cd, r in itertools.product(MUS[::2], MUS[1::2], (1.0, 0.7, 0.0), (0.0, 0.5, 1.0)):
        args = [np.asarray(a, dtype) for a in (cl, ce, cd, r)]
        got = burley_factor(*(jnp.asarray(a) for a in args))
        assert float(got) == pytest.approx(float(ref.burley_factor(*args)), rel=TOL[dtype], abs=REPRESENTABLE[dtype])


def test_burley_equals_mitsuba_principled_without_its_specular():
    """Mitsuba 3's principled with specular 0 (eta 1: no Fresnel reflection) is its diffuse alone."""
    mi = pytest.importorskip("mitsuba")
    from mitsuba_reference import evaluate

    mi.set_variant("scalar_rgb")
    t = np.array([0.0, 20.0, 45.0, 70.0, 85.0, 89.5])
    ti, to, po = (a.ravel() for a in np.meshgrid(t, t, np.array([0.0, 90.0, 180.0]), indexing="ij"))
    for r_d in (0.0, 0.4, 1.0):
        bsdf = mi.load_dict({"type": "principled", "base_color": {"type": "rgb", "value": [0.6] * 3},
                             "roughness": r_d, "specular": 0.0})
        theirs = evaluate(bsdf, ti, np.zeros_like(ti), to, po)
        ours = np.asarray(brdffit.model("burley").brdf({"kd": 0.6, "r_d": r_d},
                                                        brdffit.Geometry.from_degrees(ti, 0.0, to, po)))
        assert np.max(np.abs(ours / theirs - 1)) < 1e-4, r_d


def test_eon_kd_solved_by_linearised_steps_equals_the_exact_nonlinear_least_squares():
    """For fixed roughness and index the fits solve kd and ks by Gauss-Newton steps on EON linearised in kd; the
    answer must be the nonlinear least-squares optimum (scipy, to its own tolerance), at the roughest r_d and a
    white body, where the kd^2 term is largest."""
    import jax.tree_util

    from brdffit._fit._objective import _make_spec, project_natural
    from brdffit._fit._problem import pack

    truth = {"kd": 0.9, "r_d": 1.0, "ks": 0.6, "c3": 0.2, "n": 1.5}
    m = brdffit.synthesize("mgo", model=EON_BLINN, pattern="in-plane", noise=0.02, seed=4, params=truth)
    model = brdffit.model(EON_BLINN)
    held = {"r_d": 0.95, "c3": 0.21, "n": 1.45}
    geom = brdffit.Geometry.from_degrees(m.theta_i, m.phi_i, m.theta_o, m.phi_o)
    spec = _make_spec(model, "absolute", m.quantity, {}, {}, 0, 0.0)
    data = jax.tree_util.tree_map(lambda x: x[0], pack([m], "absolute", spec.quantity))
    y, w = m.values_of(m.quantity), np.asarray(data.weight / data.linear_divisor)[:len(m)]  # 1/sigma
    exact = least_squares(
        lambda b: w * (np.asarray(model.evaluate({**held, "kd": b[0], "ks": b[1]}, geom, m.quantity)) - y),
        [0.5, 0.5], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    params, _ = project_natural(spec, data, data.geometry, {}, {k: jnp.asarray(v) for k, v in held.items()})
    np.testing.assert_allclose([float(params["kd"]), float(params["ks"])], exact, rtol=1e-9)
    assert abs(exact[0] - truth["kd"]) < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("form, truth", [
    (EON_BLINN, {"kd": 0.7, "r_d": 0.8, "ks": 0.6, "c3": 0.2, "n": 1.5}),
    (BURLEY_BLINN, {"kd": 0.5, "r_d": 0.7, "ks": 0.6, "c3": 0.2, "n": 1.5}),
])
def test_a_rough_diffuse_body_is_recovered_and_lambert_cannot_hide_it(form, truth):
    m = brdffit.synthesize("mgo", model=form, pattern="in-plane", noise=0.01, seed=4, params=truth)
    r = brdffit.fit(m, form)
    assert r.converged, r.message
    for name, value in truth.items():
        e = r.estimates[name]
        assert abs(e.value - value) < 4 * e.stderr and abs(e.value / value - 1) < 0.03, (name, e)
    assert r.visual.adequate
    lambert = brdffit.fit(m, "blinn")
    assert not lambert.visual.adequate and not lambert.adequate


@pytest.mark.slow
@pytest.mark.parametrize("form, name, values", [
    (EON_BLINN, "r_d", (0.4, 0.9)),
    (BURLEY_BLINN, "r_d", (0.3, 0.9)),
    ("minnaert+trowbridge-reitz+v-groove+fresnel", "k_m", (1.4, 2.2)),
])
def test_a_diffuse_term_in_fit_many_compare_and_mcmc(form, name, values):
    """Two problems in one batch recover their diffuse parameter; compare ranks the term over Lambert on its own
    data; the posterior covers the truth (every parameter within 3 sigma)."""
    truths = [{"kd": 0.6, name: v, "ks": 0.5, "c3": 0.25, "n": 1.5} for v in values]
    ms = [brdffit.synthesize("mgo", model=form, pattern="in-plane", noise=0.01, seed=s, params=t)
          for s, t in enumerate(truths)]
    rs = brdffit.fit_many(ms, form)
    for r, t in zip(rs, truths):
        assert r.converged and abs(r.params[name] - t[name]) < max(4 * r.stderr[name], 0.02), (r.params, t)
    ranking = brdffit.compare(ms[1], ["blinn", form])
    assert min(ranking.results, key=lambda r: r.aic).model == form
    posterior = brdffit.fit(ms[1], form, method="mcmc", max_steps=6000, seed=1)
    assert posterior.converged, posterior.message
    for key, value in truths[1].items():
        assert abs(posterior.params[key] - value) < 3 * posterior.stderr[key], key


@pytest.mark.slow
def test_select_climbs_to_the_rough_diffuse_it_is_asked_to_try():
    truth = {"kd": 0.7, "r_d": 0.9, "ks": 0.6, "c3": 0.2, "n": 1.5}
    m = brdffit.synthesize("mgo", model=EON_BLINN, pattern="in-plane", noise=0.01, seed=4, params=truth)
    chosen = brdffit.select(m, presets=("blinn",), diffuse=("eon",))
    assert chosen.selected.startswith("eon+"), chosen.summary()
    assert chosen.fits[chosen.selected].visual.adequate
    with pytest.raises(ValueError, match="sheen is not a diffuse term"):
        brdffit.select(m, diffuse=("sheen",))
