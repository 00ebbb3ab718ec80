"""Renderer models against Mitsuba 3, the independent reference: data made by Mitsuba's BSDFs are
recovered by brdffit's fits, and brdffit's exports evaluate in Mitsuba as brdffit evaluates them."""

import numpy as np
import pytest
from mitsuba_reference import evaluate, hemisphere, measurements, mitsuba, normal_reflectance, roughconductor

import brdffit

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def ggx_data():
    mitsuba()
    return measurements(roughconductor(alpha=0.2, eta=1.5, k=0.0, scale=0.8), hemisphere())


@pytest.mark.parametrize("residual", ["log", "relative", "absolute", "floor-proportional", "e1", "e2", "ngan"])
def test_mitsuba_ggx_data_give_back_alpha(ggx_data, residual):
    r = brdffit.fit(ggx_data, "trowbridge-reitz+smith+fresnel", residual=residual)
    assert r.converged, r.message
    assert r.params["c3"] == pytest.approx(0.2, rel=0.02)
    assert r.params["n"] == pytest.approx(1.5, rel=0.05)


@pytest.fixture(scope="module")
def gold():
    mitsuba()
    source = roughconductor(alpha=0.3, eta=0.27, k=2.78)
    m = measurements(source, hemisphere(theta_i=(0.0, 20.0, 40.0, 60.0, 75.0, 85.0)))
    return source, m, brdffit.fit(m, "ggx-conductor", residual="relative")


def test_ggx_conductor_recovers_gold(gold):
    _, _, r = gold
    assert r.converged, r.message
    p = r.params
    assert p["c3"] == pytest.approx(0.3, rel=0.02)
    assert normal_reflectance(p["n"], p["k"]) == pytest.approx(normal_reflectance(0.27, 2.78), rel=0.02)
    assert r.to_json()["model"] == "ggx-conductor"


def test_gold_export_reproduces_the_source_bsdf_in_mitsuba(gold):
    mi = mitsuba()
    source, _, r = gold
    angles = hemisphere(theta_i=(2.5, 17.0, 33.0, 51.0, 68.0, 85.0), theta_o_step=7.0, phi_o_step=20.0)
    truth = evaluate(mi.load_dict(source), *angles)
    exported = evaluate(mi.load_string(brdffit.to_mitsuba_xml(r)), *angles)  # the XML as written
    assert np.percentile(np.abs(exported / truth - 1), 95) < 0.02
    assert brdffit.to_plain_json(r)["mitsuba"]["exact"] is True


def test_anisotropic_roughness_comes_back():
    mitsuba()
    m = measurements(roughconductor(alpha_u=0.1, alpha_v=0.35, eta=1.5),
                     hemisphere(theta_i=(10.0, 35.0, 60.0), phi_i=(0.0, 45.0, 90.0), theta_o_step=5.0, phi_o_step=10.0))
    r = brdffit.fit(m, "trowbridge-reitz-aniso+smith+fresnel", residual="relative")
    assert r.converged, r.message
    assert r.params["c3_u"] == pytest.approx(0.1, rel=0.05) and r.params["c3_v"] == pytest.approx(0.35, rel=0.05)


def test_a_clear_coat_over_a_rough_base_is_separated_into_two_lobes():
    mi = mitsuba()
    coat, base = roughconductor(alpha=0.05, eta=1.5, scale=2.0), roughconductor(alpha=0.4, eta=3.0, scale=2.0)
    source = {"type": "blendbsdf", "weight": 0.5, "bsdf_0": coat, "bsdf_1": base}
    mi.load_dict(source)
    fine = hemisphere(theta_i=(10.0, 30.0, 50.0, 70.0), theta_o_step=2.0, phi_o_step=10.0)
    m = measurements(source, fine)
    r = brdffit.fit(m, "trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel", residual="relative")
    assert r.converged, r.message
    sharp, broad = sorted([r.params["c3"], r.params["c3_2"]])
    assert sharp == pytest.approx(0.05, rel=0.05) and broad == pytest.approx(0.4, rel=0.05)


@pytest.mark.parametrize("form,truth", [
    ("ggx", dict(kd=0.4, ks=0.6, c3=0.25, n=1.6)),
    ("ggx-conductor", dict(ks=1.0, c3=0.15, n=0.27, k=2.78)),
    ("lambert+trowbridge-reitz-aniso+smith+fresnel-conductor", dict(kd=0.2, ks=0.9, c3_u=0.1, c3_v=0.35, n=0.96, k=6.69)),
    ("lambert+beckmann+smith+fresnel", dict(kd=0.3, ks=0.5, m=0.3, n=1.5)),
    ("lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith", dict(kd=0.3, ks=1.0, c3=0.06, n=1.5, ks_2=0.3, c3_2=0.5)),
])
def test_smith_models_export_exactly(form, truth):
    """brdffit's export, loaded by Mitsuba, evaluates as brdffit's model does at every angle up to 89 degrees."""
    mi = mitsuba()
    m = brdffit.model(form)
    angles = hemisphere(theta_i=(0.0, 30.0, 60.0, 80.0, 89.0), phi_i=(0.0, 70.0), theta_o_step=8.0, phi_o_step=25.0,
                        max_theta=89.0)
    nonlinear = {k: v for k, v in truth.items() if not k.startswith(("kd", "ks"))}  # held: only the amplitudes fitted
    r = brdffit.fit(brdffit.Measurements(*angles, np.asarray(m.brdf(truth, brdffit.Geometry.from_degrees(*angles)))),
                    form, residual="relative", fixed=nonlinear)  # a FitResult to export
    ours = np.asarray(m.brdf(r.params, brdffit.Geometry.from_degrees(*angles)))
    theirs = evaluate(mi.load_string(brdffit.to_mitsuba_xml(r)), *angles)
    keep = ours > 1e-7 * ours.max()
    tolerance = 8e-3 if "beckmann" in form else 2e-4  # Mitsuba: Walter's G1 for Beckmann (0.35 % each); float32
    np.testing.assert_allclose(theirs[keep], ours[keep], rtol=tolerance)
    assert brdffit.to_plain_json(r)["mitsuba"]["exact"] is True


def test_v_groove_export_says_how_far_mitsuba_departs():
    mi = mitsuba()
    angles = hemisphere()
    truth = dict(kd=0.5, ks=0.8, c3=0.35, n=1.8)
    data = brdffit.Measurements(*angles, np.asarray(brdffit.model("blinn").brdf(truth, brdffit.Geometry.from_degrees(*angles))))
    r = brdffit.fit(data, "blinn", residual="relative")
    dep = brdffit.mitsuba_departure(r)
    assert not dep.exact and "v-groove" in dep.text and "lambert+trowbridge-reitz+smith+fresnel" in dep.text
    bsdf = mi.load_string(brdffit.to_mitsuba_xml(r))
    for ti, to, stated in dep.at_mirror:  # the stated departures are what Mitsuba evaluates
        g = brdffit.Geometry.from_degrees(ti, 0.0, to, 180.0)
        measured = evaluate(bsdf, ti, 0.0, to, 180.0)[0] / float(brdffit.model("blinn").brdf(r.params, g)) - 1
        assert measured == pytest.approx(stated, abs=2e-4)
    assert dep.at_mirror[-1][2] < -0.3  # Smith's G falls faster towards grazing than the V-groove's


@pytest.mark.parametrize("theta_i", [0.0, 60.0, 85.0])
def test_albedo_quadrature_agrees_with_mitsubas_importance_sampling(theta_i):
    """The energy check's albedo of a GGX conductor against the mean of Mitsuba's sampled weights (f cos / pdf)."""
    mi = mitsuba()
    alpha, n, k = 0.15, 0.27, 2.78
    bsdf = mi.load_dict(roughconductor(alpha=alpha, eta=n, k=k))
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(*np.asarray(brdffit.direction(theta_i, 0.0)))
    rng = np.random.default_rng(1)
    ctx = mi.BSDFContext()
    weights = np.array([bsdf.sample(ctx, si, float(u0), mi.Point2f(float(u1), float(u2)))[1][0]
                        for u0, u1, u2 in rng.random((40000, 3))])
    sampled, stderr = weights.mean(), weights.std() / np.sqrt(len(weights))
    from brdffit._models._energy import directional_albedo

    ours = directional_albedo(brdffit.model("ggx-conductor"), dict(ks=1 / (4 * np.pi * alpha**2), c3=alpha, n=n, k=k), theta_i)
    assert ours == pytest.approx(sampled, abs=4 * stderr + 1e-4)
