"""Energy: the directional albedo over theta_i of a fitted model, and the flag when it exceeds 1."""

import math

import numpy as np
import pytest

import brdffit
from brdffit._models._energy import energy


def test_lambert_albedo_is_kd_at_every_incidence():
    e = energy(brdffit.model("lambert"), {"R": {"kd": 0.3}, "G": {"kd": 0.9}})
    np.testing.assert_allclose(e.albedo, [[0.3] * len(e.theta_i), [0.9] * len(e.theta_i)], rtol=3e-4)  # 128 x 64 points
    assert e.plausible and e.maximum[2] == "G"


def test_a_white_ggx_mirror_loses_only_what_single_scattering_loses():
    """Specular scale 1 and F = 1: albedo 1 minus the multiple-scattering loss, which grows with alpha."""
    m = brdffit.model("trowbridge-reitz+smith")
    albedo = [energy(m, {"": {"ks": 1 / (4 * math.pi * a * a), "c3": a}}).albedo[0][0] for a in (0.03, 0.2, 0.6)]
    assert 0.995 < albedo[0] <= 1.0 and albedo[2] < albedo[1] < albedo[0]


@pytest.mark.slow
def test_a_fit_that_reflects_more_than_it_receives_says_so():
    angles = [a.ravel() for a in np.meshgrid([0.0, 30.0, 60.0], [0.0], np.arange(2.5, 86, 5.0), np.arange(0, 360, 20.0))]
    m = brdffit.model("ggx-conductor")
    truth = {"ks": 2.0 / (4 * math.pi * 0.09), "c3": 0.3, "n": 0.27, "k": 2.78}  # twice what a mirror reflects
    data = brdffit.Measurements(*angles, np.asarray(m.brdf(truth, brdffit.Geometry.from_degrees(*angles))))
    r = brdffit.fit(data, m, residual="relative")
    assert r.converged and r.params["c3"] == pytest.approx(0.3, rel=1e-6)
    assert not r.energy.plausible and any("not physically plausible" in w for w in r.warnings)
    assert r.to_json()["energy"]["plausible"] is False
    ok = brdffit.fit(data.replace(value=data.value / 2), m, residual="relative")
    assert ok.energy.plausible and not any("physically" in w for w in ok.warnings)
    assert brdffit.fit(data, m, residual="relative", check_energy=False).energy is None
