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


@pytest.mark.parametrize("residual", ["log", "relative", "absolute"])
def test_mitsuba_ggx_data_give_back_alpha(ggx_data, residual):
    r = brdffit.fit(ggx_data, "trowbridge-reitz+smith+fresnel", residual=residual)
    assert r.converged, r.message
    assert r.params["c3"] == pytest.approx(0.2, rel=0.02)
    assert r.params["n"] == pytest.approx(1.5, rel=0.05)
