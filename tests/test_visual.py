"""The visual verdict (ΔE_ITP), its weights and noise floor, scenes, and the visual select."""

import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

import brdffit
from brdffit._data._scene import Scene, SceneError
from brdffit._judge._visual import JND, solid_angle_weights, visual_verdict, weighted_quantile

TWO_LOBES = "lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel"


def _no_sigma(m):
    return m.replace(sigma=None)


def test_the_reference_white_is_203_nits_and_one_jnd_is_about_one():
    import colour

    from brdffit._judge._visual import delta_e_itp, radiance_ictcp

    white = radiance_ictcp(np.array([[1 / math.pi]]), ("",), np.array([1.0]))
    xyz = colour.ICtCp_to_XYZ(white[0, 0])
    assert xyz[1] == pytest.approx(203.0, rel=1e-6)
    # ITU-R BT.2124: a 1 % luminance step at 203 cd/m² is well below one JND; a 10 % step above it
    one = delta_e_itp(radiance_ictcp(np.array([[1.01 / math.pi]]), ("",), np.array([1.0])), white)[0]
    ten = delta_e_itp(radiance_ictcp(np.array([[1.10 / math.pi]]), ("",), np.array([1.0])), white)[0]
    assert 0.2 < one < JND < ten


def test_weights_are_solid_angle_not_sample_density():
    # directions four times denser below 30 degrees than above: the weights give each region its solid angle
    rng = np.random.default_rng(0)
    cos_t = np.concatenate([rng.uniform(0, 1, 2000), rng.uniform(math.cos(math.radians(30)), 1, 4 * 268)])
    theta_o = np.degrees(np.arccos(cos_t))
    phi_o = rng.uniform(0, 360, theta_o.size)
    geometry = np.stack([np.full_like(theta_o, 20.0), np.zeros_like(theta_o), theta_o, phi_o], axis=1)
    w = solid_angle_weights(geometry, Scene.everything())
    assert w.sum() == pytest.approx(1.0)
    cap = 1 - math.cos(math.radians(30))  # the solid-angle fraction of the cap theta_o < 30
    assert w[theta_o < 30].sum() == pytest.approx(cap, rel=0.1)
    assert (theta_o < 30).mean() > 2 * cap  # what equal weights per sample would have given
    # a scene that shows only theta_o < 40 gives the rest no weight
    w40 = solid_angle_weights(geometry, Scene.from_json({"regions": [{"theta_i": [0, 90], "theta_o": [0, 40]}]}))
    assert w40[theta_o > 41].sum() == 0 and w40.sum() == pytest.approx(1.0)


def test_weighted_quantile():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert weighted_quantile(x, np.ones(4), 0.5) == 2.0
    assert weighted_quantile(x, np.array([0.0, 0.0, 0.0, 1.0]), 0.5) == 4.0
    assert weighted_quantile(x, np.array([1.0, 1.0, 1.0, 97.0]), 0.03) == 3.0
    assert weighted_quantile(x, np.array([1.0, 1.0, 1.0, 97.0]), 0.05) == 4.0


@pytest.mark.slow
def test_a_correct_model_on_pure_noise_is_at_the_noise_floor_and_visually_adequate():
    m = _no_sigma(brdffit.synthesize("mgo", model="ggx", pattern="hemisphere", samples=2000, noise=0.003,
                                     channels="rgb", seed=11))
    r = brdffit.fit(m, "ggx")
    v = r.visual
    assert v.adequate and v.colour.startswith("linear sRGB")
    # the misfit of the right model is the noise: its p95 is within 30 % of the floor's
    assert v.delta_e["p95"] == pytest.approx(v.noise_floor["p95_median"], rel=0.3)
    j = r.to_json()["visual"]
    assert set(j["delta_e"]) == {"mean", "p50", "p95", "max"} and j["jnd"] == 1.0 and j["adequate"] is True
    assert j["noise_floor"]["p95"] >= j["noise_floor"]["p95_median"] and j["scale"]["calibrated"]
    assert "visually: the misfit is not visible" in r.summary() and "statistically, the model describes the data" in r.summary()
    # every region is judged, each against the largest of one JND, its noise floor and its resolution floor
    assert set(j["regions"]) == {"highlight", "off-specular", "grazing"}
    for region in j["regions"].values():
        assert region["adequate"] and region["threshold"] == max(1.0, region["noise_floor"], region["resolution_floor"])
    assert sum(region["weight"] for region in j["regions"].values()) == pytest.approx(1.0)


@pytest.mark.slow
def test_one_lobe_on_coat_and_base_is_visibly_wrong_and_its_p95_checks_out_independently():
    import colour

    m = _no_sigma(brdffit.synthesize("mgo", model=TWO_LOBES, pattern="hemisphere", samples=3000, seed=3, noise=0.003,
                                     channels="rgb", params={"c3": 0.05, "ks": 1.0, "n": 1.5, "c3_2": 0.4, "ks_2": 1.0,
                                                             "n_2": 2.0, "kd": 0.05}))
    r = brdffit.fit(m, "ggx")
    v = r.visual
    assert not v.adequate and v.delta_e["p95"] > 2 * v.threshold
    # scattered samples and a model that misses: no noise estimate to trust (and it says so); the bar is what the
    # data resolve, from their own reference in (theta_h, theta_d)
    assert v.noise_floor["sigma"].startswith("not estimated")
    assert v.threshold == v.regions[v.worst]["resolution_floor"] > JND
    assert "visible" in v.describe()
    # independently: colour-science from the fitted parameters, each direction weighted alike (stratified samples)
    f = r.predict(m)
    dirs = {}
    for k in range(len(m)):
        key = (m.theta_i[k], m.phi_i[k], m.theta_o[k], m.phi_o[k])
        dirs.setdefault(key, {})[m.channel[k]] = (m.value[k], f[k])
    de = []
    space = colour.RGB_COLOURSPACES["sRGB"]
    for (ti, _, _, _), ch in dirs.items():
        meas = np.array([ch[c][0] for c in "RGB"])
        fit = np.array([ch[c][1] for c in "RGB"])
        scale = 203 * math.pi * math.cos(math.radians(ti))
        a = colour.XYZ_to_ICtCp(np.maximum(colour.RGB_to_XYZ(meas, space), 0) * scale)
        b = colour.XYZ_to_ICtCp(colour.RGB_to_XYZ(fit, space) * scale)
        de.append(colour.delta_E(a, b, method="ITP"))
    assert v.delta_e["p95"] == pytest.approx(np.percentile(de, 95), rel=0.2)


@pytest.mark.slow
def test_a_spectral_file_is_judged_in_colour_and_an_uncalibrated_one_says_its_scale():
    m = _no_sigma(brdffit.synthesize("mgo", model="blinn", pattern="in-plane", noise=0.01, channels="spectral", seed=2))
    r = brdffit.fit(m, "blinn")
    assert r.visual.colour.startswith("spectral (7 channels") and r.visual.adequate
    raw = m.replace(value=m.value * 50.0, metadata={**m.metadata, "units": "detector current (uncalibrated)"})
    r50 = brdffit.fit(raw, "blinn")
    s = r50.visual.scale
    assert s["calibrated"] is False and "uncalibrated" in s["why"]
    assert s["factor"] == pytest.approx(1 / r50.energy.maximum[0])


def test_scene_files_are_read_and_bad_ones_name_the_field(tmp_path):
    good = tmp_path / "shot.json"
    good.write_text(json.dumps({"name": "product shot", "regions": [
        {"theta_i": [30, 60], "theta_o": [0, 40], "weight": 1.0}, {"theta_i": [0, 30], "theta_o": [0, 40], "weight": 0.25}]}))
    s = Scene.read(good)
    assert s.name == "product shot" and len(s.regions) == 2
    assert list(s.weight([45, 10, 45, 70], [20, 20, 50, 20])) == [1.0, 0.25, 0.0, 0.0]
    bad = {
        '{"regions": []}': "non-empty list",
        '{"regions": [{"theta_i": [60, 30], "theta_o": [0, 40]}]}': "regions[0].theta_i: expected [lo, hi]",
        '{"regions": [{"theta_i": [0, 30], "theta_o": [0, 95]}]}': "regions[0].theta_o",
        '{"regions": [{"theta_i": [0, 30], "theta_o": [0, 40], "weight": -1}]}': "regions[0].weight",
        '{"regions": [{"theta_i": [0, 30], "theta_o": [0, 40], "wieght": 1}]}': "unknown key(s) wieght",
        '{"regions": [{"theta_o": [0, 40]}]}': "'theta_i' is missing",
        '{"region": []}': "unknown key(s) region",
        '{"regions": [}': "line 1, column 14: not JSON",
    }
    for k, (text, message) in enumerate(bad.items()):
        path = tmp_path / f"bad{k}.json"
        path.write_text(text)
        with pytest.raises(SceneError, match=re.escape(message)):
            Scene.read(path)
    with pytest.raises(SceneError, match="cannot read"):
        Scene.read(tmp_path / "absent.json")


@pytest.mark.slow
def test_bad_scene_files_exit_2_in_one_line(tmp_path):
    data = tmp_path / "m.csv"
    brdffit.save(brdffit.synthesize("mgo", pattern="in-plane", seed=1), data)
    scene = tmp_path / "scene.json"
    scene.write_text('{"regions": [{"theta_i": [0, 30], "theta_o": [0, 140]}]}')
    for command in (["fit", str(data), "--model", "blinn", "--scene", str(scene)],
                    ["select", str(data), "--scene", str(scene)],
                    ["compare", str(data), "--scene", str(scene)],
                    ["fit", str(data), "--model", "blinn", "--max-theta", "120"]):
        p = subprocess.run([sys.executable, "-m", "brdffit._cli", *command], capture_output=True, text=True)
        assert p.returncode == 2, (command, p.stderr)
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("brdffit: error:"), p.stderr
    p = subprocess.run([sys.executable, "-m", "brdffit._cli", "select", str(data), "--scene", str(scene),
                        "--max-theta", "60"], capture_output=True, text=True)
    assert p.returncode == 2 and "not allowed with argument" in p.stderr


@pytest.mark.slow
def test_the_cost_of_a_candidate_is_a_deterministic_operation_count():
    from brdffit._analysis._compare import _count_flops, evaluation_cost_flops

    full = "lambert+trowbridge-reitz+v-groove+fresnel"
    assert _count_flops(full, 1024) == _count_flops(full, 1024) == evaluation_cost_flops(full)
    assert evaluation_cost_flops("lambert") == pytest.approx(1.0, abs=0.01)
    assert (evaluation_cost_flops("lambert") < evaluation_cost_flops("lambert+trowbridge-reitz")
            < evaluation_cost_flops("lambert+trowbridge-reitz+v-groove") < evaluation_cost_flops(full))


@pytest.mark.slow
def test_a_scene_restricts_the_fit_and_the_verdict():
    m = _no_sigma(brdffit.synthesize("mgo", model="blinn", pattern="hemisphere", samples=1500, noise=0.01, seed=4))
    scene = Scene.within(50.0)
    r = brdffit.fit(m, "blinn", scene=scene)
    assert r.n_samples == int(((m.theta_i <= 50) & (m.theta_o <= 50)).sum())
    assert r.visual.domain["regions"][0]["theta_o"] == [0.0, 50.0]
    assert np.all(r.visual.geometry[r.visual.weight > 0][:, 2] <= 50)
    assert visual_verdict(m, r, Scene.within(50.0)).delta_e == pytest.approx(r.visual.delta_e, rel=0.05)


def _select_table(s):
    return [(row["model"], row["status"], row["p95_delta_e"]) for row in s.rows]


def test_select_visual_keeps_fresnel_for_glass_to_85_and_drops_it_for_a_metal_within_60():
    glass = _no_sigma(brdffit.synthesize("glass", model="blinn", pattern="hemisphere", samples=2000, noise=0.01, seed=3))
    s = brdffit.select(glass)
    assert s.criterion == "visual" and ("fresnel" in s.selected or "schlick" in s.selected), s.summary()
    assert s.verdict.startswith("visually adequate")
    metal = _no_sigma(brdffit.synthesize("aluminium", model="blinn", pattern="hemisphere", samples=2000, noise=0.01,
                                         seed=3))
    first, again = brdffit.select(metal, max_theta=60), brdffit.select(metal, max_theta=60)
    assert "fresnel" not in first.selected and "schlick" not in first.selected, first.summary()
    assert first.selected == again.selected and _select_table(first) == _select_table(again)  # deterministic
    j = first.to_json()
    assert j["criterion"] == "visual" and j["scene"]["regions"][0]["theta_o"] == [0.0, 60.0]
    assert all(isinstance(row["cost_flops_per_sample"], float) for row in j["candidates"])


def test_greys_take_the_pq_of_their_luminance_as_colour_s_whole_path_does():
    """Non-colour channels are greys of D65's chromaticity: their ICtCp is (PQ(Y), 0, 0), which colour's whole path
    (XYZ -> BT.2020 RGB -> LMS -> PQ -> ICtCp) gives too, to rounding; so do their ΔE_ITP."""
    import colour

    from brdffit._judge._visual import PEAK, REFERENCE_WHITE, delta_e_itp, radiance_ictcp

    rng = np.random.default_rng(0)
    brdf, cos_i = 10 ** rng.uniform(-6, 2, (3000, 2)), rng.uniform(0.01, 1, 3000)
    fast = radiance_ictcp(brdf, ("850 nm?", "IR"), cos_i)
    x, y = 0.3127, 0.3290  # D65
    xyz = REFERENCE_WHITE * math.pi * cos_i[:, None, None] * brdf[..., None] * np.array([x / y, 1.0, (1 - x - y) / y])
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["ITU-R BT.2020"])
    full = colour.RGB_to_ICtCp(np.maximum(rgb, 0.0), L_p=PEAK)
    np.testing.assert_allclose(fast, full, atol=1e-12)
    np.testing.assert_allclose(delta_e_itp(fast, fast[::-1]), delta_e_itp(full, full[::-1]), rtol=1e-9, atol=1e-9)


def _coat_over_base(pattern, samples=1, model=TWO_LOBES, **params):
    card = {"c3": 0.05, "ks": 1.0, "n": 1.5, "kd": 0.05, **params}
    if model == TWO_LOBES:
        card.update(c3_2=0.4, ks_2=1.0, n_2=2.0)
    return _no_sigma(brdffit.synthesize("mgo", model=model, pattern=pattern, samples=samples, seed=3, noise=0.003,
                                        channels="rgb", params=card))


@pytest.mark.slow
def test_a_misfit_confined_to_the_highlight_fails_there_and_the_right_model_passes():
    """A sharp coat over a broad lobe, scanned in the plane (1 degree steps): one lobe misses the coat, and the
    region that fails worst is the highlight; two lobes, the data's own model, pass in every region."""
    m = _coat_over_base("in-plane")
    one, two = brdffit.fit(m, "ggx").visual, brdffit.fit(m, TWO_LOBES).visual
    assert not one.adequate and one.worst == "highlight" and not one.regions["highlight"]["adequate"]
    assert one.regions["highlight"]["p95"] > 5 * one.regions["highlight"]["threshold"]
    assert "near the mirror direction (the highlight)" in one.describe() and "JND above it" in one.describe()
    assert two.adequate and all(v["adequate"] for v in two.regions.values()), two.describe()


@pytest.mark.slow
def test_lambert_under_a_sharp_highlight_is_not_adequate_though_its_misfit_covers_two_percent_of_the_scene():
    m = _coat_over_base("hemisphere", 3000, model="lambert+trowbridge-reitz+smith+fresnel", kd=0.3, ks=1.0)
    v = brdffit.fit(m, "lambert").visual
    assert not v.adequate and v.worst == "highlight"
    assert v.regions["highlight"]["weight"] < 0.03  # a p95 over the whole scene cannot see it ...
    assert v.regions["off-specular"]["adequate"] and v.delta_e["p95"] < 3  # ... and there it is small
    assert v.regions["highlight"]["p95"] > 1.5 * v.regions["highlight"]["threshold"]


def test_the_noise_floor_ignores_a_sharp_highlight_s_curvature():
    """Neighbouring samples across a highlight narrower than the sampling differ by the lobe, not by the noise;
    left out of the estimate, they no longer raise it (a proportional noise of 1 %: 2.4 % before)."""
    from brdffit._fit._noise import neighbour_noise

    for c3 in (0.3, 0.02):
        m = brdffit.synthesize("mgo", model="lambert+trowbridge-reitz+smith+fresnel", pattern="in-plane", noise=0.01,
                               floor=1e-4, seed=5, params={"c3": c3, "ks": 1.0, "n": 1.5, "kd": 0.3})
        assert neighbour_noise(m, "brdf").proportional[0] == pytest.approx(0.01, rel=0.1), c3


def test_the_reference_is_leave_one_out_and_exact_on_a_constant():
    from brdffit._judge._reference import references

    rng = np.random.default_rng(0)
    views = np.repeat(np.arange(-80.0, 81.0, 4.0)[None], 3, axis=0)
    geometry = np.stack([np.repeat([10.0, 40.0, 70.0], views.shape[1]), np.zeros(views.size), np.abs(views.ravel()),
                         np.where(views.ravel() >= 0, 180.0, 0.0)], axis=1)
    constant = np.full((len(geometry), 2), 0.3)
    for name, ref in references(constant, geometry).items():
        np.testing.assert_allclose(ref, constant, rtol=1e-14, err_msg=name)
    spike = constant + 0.01 * rng.standard_normal(constant.shape)
    spike[17] = 5.0  # one direction far from its neighbours: its own value does not predict it
    for name, ref in references(spike, geometry).items():
        assert abs(ref[17, 0] - 0.3) < 0.05, name
        assert np.all(np.abs(ref[np.arange(len(ref)) != 17] - 0.3) < 2.5), name


@pytest.mark.slow
def test_on_densely_sampled_smooth_data_the_resolution_floor_is_close_to_the_noise_floor():
    """Where the data resolve the signal, the reference's error is its noise (the sample's and its neighbours'
    mean: about 1.1 times), so the bar is not loosened; Lambert on the same data fails in every region."""
    m = _no_sigma(brdffit.synthesize("mgo", model="blinn", pattern="in-plane", noise=0.01, channels="spectral", seed=2))
    v = brdffit.fit(m, "blinn").visual
    assert v.adequate
    for name, region in v.regions.items():
        assert region["resolution_floor"] < 1.5 * region["noise_floor"], name
    flat = brdffit.fit(m, "lambert").visual
    assert not any(region["adequate"] for region in flat.regions.values())


def test_fit_judges_visually_and_its_energy_when_first_read_and_once(monkeypatch):
    """A bare fit() leaves the visual verdict and the energy to be made when read; reading them twice (or from a
    copy made before) makes each once, and the JSON reads them."""
    from brdffit._judge import _api

    calls = {"visual": 0, "energy": 0}

    def counted(name, f):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return f(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(_api, "visual_verdict", counted("visual", _api.visual_verdict))
    monkeypatch.setattr(_api, "energy", counted("energy", _api.energy))
    m = brdffit.synthesize("mgo", pattern="in-plane", noise=0.01, seed=3)
    r = brdffit.fit(m, "blinn")
    assert calls == {"visual": 0, "energy": 0}
    copy = r.replace(message="copied before either was read")
    assert r.visual.adequate and r.visual is copy.visual and r.energy is copy.energy
    assert calls == {"visual": 1, "energy": 1}
    out = copy.to_json()
    assert out["visual"]["adequate"] is True and "energy" in out and calls == {"visual": 1, "energy": 1}


def test_predict_returns_the_solver_s_values_only_for_the_fitted_samples_at_the_fitted_params():
    """The visual verdict reads ``r.predict(m)``: for the fitted measurements at the fitted parameters it is the
    solver's own model values (no program to load), equal to evaluating the model; other samples, or parameters
    replaced since, are evaluated."""
    from brdffit import fit, synthesize
    from brdffit._fit._results import ParameterEstimate

    for quantity in ("brdf", "intensity"):
        m = synthesize("aluminium", model="blinn", pattern="in-plane", samples=200, seed=2, quantity=quantity)
        r = fit(m, "blinn", visual=False, check_energy=False)
        kept = r.predict(m)
        assert kept is r._fitted[2] and not kept.flags.writeable
        assert r.predict(m.replace()) is kept  # a copy of the same samples
        np.testing.assert_allclose(kept, r.replace(fitted=None).predict(m), rtol=1e-13)
        half = m.select(np.arange(len(m)) % 2 == 0)
        np.testing.assert_allclose(r.predict(half), kept[::2], rtol=1e-13)  # evaluated: other samples
        estimates = dict(r.estimates, kd=ParameterEstimate(r.params["kd"] * 2))
        moved = r.replace(estimates=estimates)
        assert np.all(moved.predict(m) > kept) and moved.predict(m) is not kept
