"""Comparison and selection: Phong vs Torrance-Sparrow residuals, identifiability, the cheapest model."""

import json
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._analysis._select import RENDERER_PRESETS, candidates

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"
# costs per sample (once measured ns; any numbers will do) fixed here, so that these selection tests do not depend
# on the operation counts of brdffit._analysis._compare.evaluation_cost_flops.
COSTS = {
    "lambert": 0.5, "blinn-phong-lobe": 4.3, "lambert+blinn-phong-lobe": 4.6, "phong-lobe": 4.9,
    "lambert+phong-lobe": 4.9, "trowbridge-reitz": 1.7, "lambert+trowbridge-reitz": 2.2,
    "trowbridge-reitz+schlick": 1.9, "lambert+trowbridge-reitz+schlick": 2.3, "trowbridge-reitz+fresnel": 2.8,
    "lambert+trowbridge-reitz+fresnel": 2.95, "trowbridge-reitz+v-groove": 1.9, "lambert+trowbridge-reitz+v-groove": 2.0,
    "trowbridge-reitz+v-groove+schlick": 2.4, "lambert+trowbridge-reitz+v-groove+schlick": 2.8,
    "trowbridge-reitz+v-groove+fresnel": 3.1, "lambert+trowbridge-reitz+v-groove+fresnel": 3.2,
    **{f: 10.0 + 0.3 * f.count("+") for f in candidates() if "gaussian" in f},
    **{f: 3.5 + 0.3 * f.count("+") for f in candidates(RENDERER_PRESETS) if "smith" in f},
}


def test_candidates_cover_the_presets_and_their_subsets():
    c = candidates()
    assert len(c) == len(set(c)) == 29 and set(COSTS) == set(c) | set(candidates(RENDERER_PRESETS))
    for preset in ("phong", "blinn-phong", "torrance-sparrow", "blinn"):
        assert brdffit.PRESETS[preset] in c
    wider = candidates(RENDERER_PRESETS)
    assert len(wider) == 35 and brdffit.PRESETS["ggx"] in wider and set(c) < set(wider)
    assert "trowbridge-reitz+v-groove" in c and "lambert+gaussian+v-groove+schlick" in c


@pytest.fixture(scope="module")
def mgo_comparison():
    m = brdffit.load(f"{DATA}/mgo_blinn_in-plane.csv")
    return m, brdffit.compare(m, ["phong", "blinn-phong", "torrance-sparrow", "blinn"])


def test_compare_shows_where_phong_fails(mgo_comparison):
    m, c = mgo_comparison
    j = c.to_json()
    assert [row["model"] for row in j["models"]] == ["phong", "blinn-phong", "torrance-sparrow", "blinn"]
    for row in j["models"]:
        assert {"model", "rmse", "rmse_rel", "aic", "bic", "n_params", "cost_ns_per_sample"} <= set(row)
        assert row["cost_ns_per_sample"] > 0
    assert j["best_aic"] == "blinn"
    rows = {row["model"]: row for row in j["models"]}
    phong, blinn = rows["phong"]["residuals_by_incidence"], rows["blinn"]["residuals_by_incidence"]
    # at 30 degrees the two are closer than at 70, where Phong fails by far
    assert phong["70"]["rmse_rel"] > 5 * blinn["70"]["rmse_rel"]
    assert phong["70"]["rmse_rel"] / blinn["70"]["rmse_rel"] > phong["10"]["rmse_rel"] / blinn["10"]["rmse_rel"]
    # Phong's peak stays at the mirror direction; the data's (and Blinn's) moves off it, towards grazing
    assert phong["70"]["peak_model_deg"] == 70 and phong["70"]["peak_data_deg"] > 80
    assert abs(blinn["70"]["peak_model_deg"] - blinn["70"]["peak_data_deg"]) <= 2
    assert 0.8 < rows["blinn"]["chi2_dof"] < 1.2 and rows["phong"]["chi2_dof"] > 50


def test_comparison_report(tmp_path, mgo_comparison):
    m, c = mgo_comparison
    from brdffit._report._pages import write_comparison_report

    page = write_comparison_report(m, c, tmp_path / "rep")
    text = page.read_text()
    assert "data:image/png;base64" in text and "blinn" in text
    assert (tmp_path / "rep" / "figures" / "residuals.svg").exists()
    assert (tmp_path / "rep" / "figures" / "polar.png").stat().st_size > 1000 and "polar view" in text
    from brdffit._report._plots import fit_polar

    assert fit_polar(brdffit.load(f"{DATA}/mgo_blinn_hemisphere.csv"), list(c.results), tmp_path / "p") is None
    assert json.loads((tmp_path / "rep" / "compare.json").read_text())["best_aic"] == "blinn"


def test_identifiability_in_words():
    al = brdffit.fit(brdffit.load(f"{DATA}/aluminium_blinn_in-plane.csv"), "blinn")
    lines = brdffit._analysis._compare.identifiability(al)
    assert any("n is poorly determined" in line and "grazing" in line for line in lines)
    # a few samples around one specular peak cannot separate the diffuse from the specular part
    m = brdffit.load(f"{DATA}/mgo_blinn_in-plane.csv").at_incidence(30.0)
    sparse = m.select(np.abs(m.signed_theta_o - 38) <= 6)
    r = brdffit.fit(sparse, "blinn", fixed={"n": 1.8, "c3": 0.35})
    lines = brdffit._analysis._compare.identifiability(r)
    assert any(line.startswith("kd and ks trade off") and "far from the specular peak" in line for line in lines), lines
    good = brdffit.fit(brdffit.load(f"{DATA}/mgo_blinn_hemisphere.csv"), "blinn")
    assert brdffit._analysis._compare.identifiability(good) == [
        "all parameters are determined by these data (no strong correlations, no flags)"]


def test_select_drops_fresnel_for_aluminium():
    s = brdffit.select(brdffit.load(f"{DATA}/aluminium_blinn_in-plane.csv"), tolerance=0.005, costs=COSTS,
                       criterion="statistical")
    assert "fresnel" not in s.selected and "schlick" not in s.selected
    assert "trowbridge-reitz" in s.selected
    j = s.to_json()
    assert j["selected"] == s.selected and len(j["candidates"]) == 29
    status = {row["model"]: row for row in j["candidates"]}
    assert status["lambert+trowbridge-reitz+v-groove+fresnel"]["status"] == "not needed"
    assert status["lambert"]["status"] == "not good enough"


def test_select_keeps_fresnel_for_mgo_at_70_degrees():
    m = brdffit.load(f"{DATA}/mgo_blinn_in-plane.csv").at_incidence(70.0)
    s = brdffit.select(m, tolerance=0.002, costs=COSTS, criterion="statistical")
    assert "fresnel" in s.selected or "schlick" in s.selected
    assert s.selected.endswith("v-groove+fresnel") or s.selected.endswith("v-groove+schlick")


def test_blinn_phong_data_do_not_select_a_facet_model():
    m = brdffit.synthesize("mgo", model="blinn-phong", pattern="in-plane", seed=9)
    s = brdffit.select(m, tolerance=0.002, costs=COSTS, criterion="statistical")
    assert "blinn-phong-lobe" in s.selected
    assert not any(x in s.selected for x in ("gaussian", "trowbridge-reitz"))


def test_select_rejects_an_empty_scene():
    m = brdffit.load(f"{DATA}/mgo_blinn_in-plane.csv")
    with pytest.raises(ValueError, match="only 0 samples"):
        brdffit.select(m.at_incidence(70.0), max_theta=60.0, costs=COSTS)


def test_incidence_groups_bin_scattered_data_by_ten_degrees():
    from brdffit._analysis._compare import incidence_groups

    plane = brdffit.load(DATA / "mgo_blinn_in-plane.csv")
    assert [g for g, _ in incidence_groups(plane)] == ["10", "30", "50", "70"]
    hemi = brdffit.load(DATA / "mgo_blinn_hemisphere.csv")
    groups = incidence_groups(hemi)
    assert [g for g, _ in groups] == [f"{10 * b}-{10 * b + 10}" for b in range(9)]
    masks = np.stack([mask for _, mask in groups])
    assert np.all(masks.sum(axis=0) == 1)  # a partition of the samples
    lo = np.array([int(g.split("-")[0]) for g, _ in groups])
    assert all(np.all((hemi.theta_i[mk] >= a) & (hemi.theta_i[mk] < a + 10)) for a, mk in zip(lo, masks))


def test_one_lobe_on_coat_and_base_data_asks_for_a_second_and_two_lobes_separate_them():
    from brdffit._analysis._select import second_lobe

    two = "lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel"
    m = brdffit.synthesize("mgo", model=two, pattern="hemisphere", samples=3000, seed=3,
                           params={"c3": 0.05, "ks": 0.3, "n": 1.5, "c3_2": 0.4, "ks_2": 1.0, "n_2": 2.0, "kd": 0.4})
    one = brdffit.fit(m, "ggx")
    assert one.adequate is False and second_lobe(one) == two
    r = brdffit.fit(m, two)
    assert r.converged and r.adequate, r.warnings
    sharp, broad = sorted([(r.params["c3"], "c3"), (r.params["c3_2"], "c3_2")])
    assert sharp[0] == pytest.approx(0.05, rel=0.05) and broad[0] == pytest.approx(0.4, rel=0.05)
    assert r.unexplained < one.unexplained / 2 and second_lobe(r) is None


def test_the_closest_candidate_is_the_cheapest_of_those_whose_mean_delta_e_differs_by_rounding():
    """When none is adequate, select returns the lowest scene-weighted mean ΔE; means within SAME_MEAN of it are one
    misfit (the VCH file's lambert and minnaert under two lobes: 4e-10 apart) and the cheaper form wins."""
    from types import SimpleNamespace

    from brdffit._analysis._select import SAME_MEAN, _lowest_mean

    def fitted(mean):
        return SimpleNamespace(converged=True, visual=SimpleNamespace(delta_e={"mean": mean}))

    lam, minn = "lambert+phong-lobe+phong-lobe", "minnaert+phong-lobe+phong-lobe"
    costs = {lam: 94.0, minn: 140.0}
    tied = {lam: fitted(15.273147413679702), minn: fitted(15.273147407501718)}
    assert _lowest_mean([minn, lam], tied, costs) == lam
    apart = {lam: fitted(15.3 * (1 + 3 * SAME_MEAN)), minn: fitted(15.3)}  # a real, if small, difference
    assert _lowest_mean([lam, minn], apart, costs) == minn
    failed = {lam: SimpleNamespace(converged=False, visual=None), minn: fitted(20.0)}
    assert _lowest_mean([lam, minn], failed, costs) == minn
