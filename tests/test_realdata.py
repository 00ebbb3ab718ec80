"""Real measurements (../shared/realdata/, not made by brdffit): readers, defaults and verdicts that hold on them.

Skipped, saying so, when the folder is absent (a clone without the shared data)."""

from pathlib import Path

import numpy as np
import pytest

import brdffit

REAL = Path(__file__).resolve().parents[2] / "shared" / "realdata"
GARNET, KRYLON, PGII = REAL / "cornell_garnet_red.astm", REAL / "cornell_krylon_blue.astm", REAL / "rgl_golden_paper_pgII.txt"

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not REAL.is_dir(), reason=f"real measurements not found at {REAL}: real-data tests skipped")]


@pytest.fixture(scope="module")
def garnet():
    return brdffit.load(GARNET)


def _band(r, m, lo, hi, name="kd"):
    return np.mean([r.params[f"{name}[{c}]"] for c in m.channels if lo <= float(c) <= hi])


def _unexplained_brdf(m, r):
    y = m.brdf
    return float(np.sqrt(np.mean((y - r.predict(m)) ** 2)) / np.sqrt(np.mean(y**2)))


def test_astm_in_plane_rows_are_found_within_the_angle_tolerance(garnet):
    # the file stores radians to 6 decimals: the mirror azimuth reads 180.00002 degrees
    plane = garnet.in_plane()
    rel = np.mod(garnet.phi_o - garnet.phi_i, 180.0)
    expected = (np.minimum(rel, 180.0 - rel) <= 0.01) | (garnet.theta_o <= 0.01) | (garnet.theta_i <= 0.01)
    assert len(plane) == int(expected.sum()) == 3875 and len(plane) > 1643
    assert len(garnet.incidence_angles) == 8 and np.allclose(garnet.incidence_angles, np.arange(10, 81, 10), atol=1e-4)
    at30 = garnet.at_incidence(30.0)
    assert len(at30) == int(np.sum(np.abs(garnet.theta_i - 30.0) < 0.01)) > 0
    # the mirror side is where the highlight is
    part = plane.at_incidence(30.0).of_channel("600")
    assert part.signed_theta_o[np.argmax(part.brdf)] == pytest.approx(30.0, abs=5.0)  # off-specular: a rough paint


def test_pgii_export_loads_with_negative_values_and_its_metadata():
    m = brdffit.load(PGII)
    assert len(m) == 127039 and np.allclose(m.theta_i, 26.8421)
    assert int(np.sum(m.value < 0)) == 368  # dark-subtracted noise is data, not an error
    assert m.metadata["sample"] == "Golden_glossy_paper" and m.metadata["instrument"].startswith("pab pgII")


@pytest.mark.parametrize("path, channel_ratio", [(GARNET, "red"), (KRYLON, "blue")])
def test_default_fit_is_plausible_and_explains_the_signal(path, channel_ratio):
    m = brdffit.load(path)
    r = brdffit.fit(m, "blinn")
    assert r.converged and r.residual == "floor-proportional" and r.noise is not None
    absolute = brdffit.fit(m, "blinn", residual="absolute")
    # within 2x of the absolute-residual optimum's unexplained fraction (in BRDF, the measure)
    assert _unexplained_brdf(m, r) <= 2 * _unexplained_brdf(m, absolute)
    assert 1.3 <= r.params["n"] <= 1.9
    red, blue = _band(r, m, 600, 670), _band(r, m, 400, 500)
    if channel_ratio == "red":
        assert red > 3 * blue and abs(r.params["c3"] / 0.17 - 1) < 0.25
    else:
        assert blue > 2 * red
    # one lobe over a clear-coated paint: the verdict says the model does not describe it, in words
    assert r.adequate is False and r.warnings[0].startswith("the model does not describe the data")
    assert r.to_json()["adequate"] is False and r.to_json()["noise"]["channels"]


def test_pgii_fit_peaks_at_the_mirror_direction():
    m = brdffit.load(PGII)
    r = brdffit.fit(m, "blinn")
    assert r.converged
    f = r.predict(m)
    peak = int(np.argmax(f))
    assert m.theta_o[peak] == pytest.approx(26.84, abs=3.0)
    assert abs(np.mod(m.phi_o[peak] - m.phi_i[peak], 360.0) - 180.0) < 10.0
    data_peak = int(np.argmax(m.value * np.sin(np.radians(90 - m.theta_o))))  # in detector units
    assert m.theta_o[data_peak] == pytest.approx(m.theta_o[peak], abs=3.0)


@pytest.mark.parametrize("kind", ["log", "e1", "e2", "ngan", "relative"])
def test_every_residual_kind_converges_or_says_why(garnet, kind):
    part = garnet.select(np.isin(garnet.channel, ["450", "550", "650"]))
    r = brdffit.fit(part, "blinn", residual=kind)
    assert r.residual == kind
    assert r.converged or r.message  # a failure is in words
    assert all(np.isfinite(v) for v in r.params.values())


def test_select_and_compare_run_on_a_spectral_file(garnet):
    part = garnet.select(np.isin(garnet.channel, ["450", "650"]))
    c = brdffit.compare(part, ["blinn", "phong"])
    assert [x.model for x in c.results] == ["blinn", "phong"]
    # candidates without a lobe (lambert) take kd per channel and no ks
    r = brdffit.fit(part, "lambert")
    assert set(r.params) == {"kd[450]", "kd[650]"}


def _split_half():
    import split_half  # bench/split_half.py: the check the README's table comes from

    return split_half


@pytest.mark.parametrize("path", [GARNET, KRYLON, PGII], ids=lambda p: p.name)
def test_the_two_halves_of_a_real_file_agree_within_the_stated_error_bars(path):
    # alternate incidences (one incidence: alternate 30-degree sectors of phi_o - phi_i), each half fitted by the
    # default path; with the textbook errors the halves were 13-81 stated standard errors apart
    res = _split_half().check(str(path), "blinn", "sandwich")
    for k in ("c3", "n"):
        row = res["params"][k]
        assert row["z"] is not None and row["z"] <= 3, (k, row)
    c3 = res["params"]["c3"]
    assert c3["half_width_rel"] <= 0.5, c3  # the full file's interval still says something
    assert c3["inflation"] > 3  # and the misfit did inflate it: the model does not describe these surfaces
    assert res["adequate"] is False


def test_mcmc_posterior_under_misfit_is_as_wide_as_the_robust_interval(garnet):
    # the whole file, 31 wavelengths: its marginal likelihood runs on the (channels x directions) grid
    r = brdffit.fit(garnet, "blinn", method="mcmc")
    lsq = r.posterior.start
    width = lambda ci: ci[1] - ci[0]  # noqa: E731
    assert r.converged, r.message
    assert r.posterior.adjustment["stretch"]["c3"] > 10 and "curvature" in r.posterior.adjustment["kind"]
    for k in ("c3", "n"):
        assert width(r.ci95[k]) >= 0.5 * width(lsq.ci95[k]), k
    # widened about the likelihood's own optimum: the posterior stays where the data put it
    assert abs(r.params["c3"] - lsq.params["c3"]) < 0.5 * width(lsq.ci95["c3"])


ALL_REAL = sorted(p for p in REAL.glob("*") if p.suffix != ".md") if REAL.is_dir() else []


@pytest.mark.parametrize("path", ALL_REAL, ids=lambda p: p.name)
def test_the_default_reproduces_the_signal_as_an_unweighted_fit_does(path):
    # every real file: the default path (the noise model, or the floor-weighted fit it falls back to) leaves at most
    # twice the share of the signal that an unweighted (absolute) fit of the same model leaves (measured: 0.76-1.01x)
    m = brdffit.load(path)
    default = brdffit.fit_many([m], "blinn", uncertainty="model")[0]
    unweighted = brdffit.fit_many([m], "blinn", residual="absolute", uncertainty="model")[0]
    assert default.converged or "step limit" in default.message, default.message
    assert default.unexplained <= 2 * unweighted.unexplained


class _Predicting:
    """A fit whose predictions are given: what the visual verdict needs of a result."""

    def __init__(self, result, predictions):
        self._result, self._predictions = result, predictions

    def __getattr__(self, name):
        return getattr(self._result, name)

    def predict(self, m):
        return self._predictions


@pytest.mark.parametrize("path", ALL_REAL, ids=lambda p: p.name)
def test_lambert_is_visibly_wrong_and_the_data_s_own_reference_passes_on_every_real_file(path):
    """Both directions of the visual verdict on real files: a model without a highlight fails (in every region that
    has one), and the data's own model-free reference, judged as a fit by the same rule, passes in every region."""
    m = brdffit.load(path)
    flat = brdffit.fit(m, "lambert", check_energy=False)
    v = flat.visual
    assert not v.adequate and not v.regions["highlight"]["adequate"], v.describe()
    own = brdffit.visual_verdict(m, _Predicting(flat, v.reference_predictions(m, flat)))
    assert own.adequate, own.describe()
    for name, region in own.regions.items():  # its misfit is what the data resolve there, no more
        assert region["p95"] == pytest.approx(v.regions[name]["resolution_floor"], rel=1e-6), name


def test_fitting_garnet_for_what_shows_lowers_its_visible_misfit_as_an_independent_oracle_found(garnet):
    """DESIGN section 5e's NumPy oracle (outside the project), one Blinn lobe on the garnet paint: the likelihood
    fit's p95 33 and mean 16.9; fitted for ΔE directly, 29 and 15.0."""
    likelihood = brdffit.fit(garnet, "blinn")
    visual = brdffit.fit(garnet, "blinn", objective="visual")
    assert visual.converged, visual.message
    assert likelihood.visual.delta_e["p95"] == pytest.approx(33.0, abs=0.5)
    assert visual.visual.delta_e["p95"] == pytest.approx(29.0, abs=1.0)
    assert visual.visual.delta_e["mean"] == pytest.approx(15.0, abs=0.5)
    assert visual.estimates["c3"].stderr is not None  # the shared roughness is determined; single wavelengths are not
