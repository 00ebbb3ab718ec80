"""Exports to glTF, MaterialX and Blender: exact where the fit is the renderer's own model, the deviation stated
otherwise, files that their own libraries read and validate, and the alpha mapping applied once."""

import json
import math

import numpy as np
import pytest

import brdffit
from brdffit._cli import main
from brdffit._fit._results import FitResult, ParameterEstimate
from brdffit._judge._visual import visual_verdict
from brdffit._models._renderers._materialx import compensation
from brdffit._report._export_renderers import export, fit_from_json, read_blender, read_gltf, read_materialx
from brdffit._report._targets import ExportRefused, deviation, target_values, to_target
from brdffit._terms._fresnel_conductor import fresnel_conductor

pytest.importorskip("pygltflib")
pytest.importorskip("MaterialX")


def _angles(n=600, seed=3):
    rng = np.random.default_rng(seed)
    ti = rng.uniform(0, 85, n)
    to = rng.uniform(0, 85, n)
    return ti, np.zeros(n), to, rng.uniform(0, 360, n)


def _result(components, params, channels=()):
    return FitResult(model=components, method="lsq", converged=True, message="", n_samples=0, residual="",
                     estimates={k: ParameterEstimate(v) for k, v in params.items()}, rmse=0.0, rmse_rel=0.0, cost=0.0,
                     aic=0.0, bic=0.0, components=components, channels=channels)


def _data(result, noise=0.01, seed=0):
    angles = _angles()
    m = brdffit.Measurements(*angles, np.ones(len(angles[0])))
    value = np.asarray(result.predict(m))
    value = value * (1 + noise * np.random.default_rng(seed).standard_normal(value.shape))
    return brdffit.Measurements(*angles, value, sigma=noise * np.abs(value) + 1e-9)


ALPHA = 0.3
UNIT = 1 / (4 * math.pi * ALPHA**2)  # the ks whose lobe a renderer's Fresnel holds exactly (s = 1)


@pytest.mark.parametrize("renderer,components,params", [
    ("gltf", "trowbridge-reitz+smith-correlated+schlick", {"ks": UNIT, "c3": ALPHA, "n": 2.2}),
    ("principled", "trowbridge-reitz+smith+fresnel", {"ks": UNIT, "c3": ALPHA, "n": 1.7}),
])
def test_a_fit_in_the_renderers_own_model_exports_exactly(renderer, components, params):
    r = _result(components, params)
    m = _data(r)
    d = deviation(r, to_target(r, renderer), m)
    assert d.p95 < 1e-10 and d.maximum < 1e-10
    own = visual_verdict(m, r)
    assert d.visual.delta_e["p95"] == pytest.approx(own.delta_e["p95"], rel=1e-8)


def test_materialx_departs_from_the_fit_by_its_energy_compensation_alone():
    params = {"ks": UNIT, "c3": ALPHA, "n": 0.2, "k": 3.6}
    r = _result("trowbridge-reitz+smith-correlated+fresnel-conductor", params)
    m = _data(r)
    target = to_target(r, "materialx")
    ratio = target_values(r, target, m) / np.asarray(r.predict(m))
    expected = np.asarray(compensation(m.cos_theta_o, ALPHA, fresnel_conductor(1.0, 0.2, 3.6)))
    np.testing.assert_allclose(ratio, expected, rtol=1e-10)
    assert 0.05 < deviation(r, target, m).p95 < 0.3  # stated, and not zero (MaterialX albedo 0.88 at alpha 0.3)


@pytest.fixture(scope="module")
def ggx_fit():
    """A fit of ggx data (a dielectric lobe of twice the renderers' amplitude over a diffuse base), with its verdict."""
    truth = _result("ggx", {"kd": 0.4, "ks": 2 * UNIT, "c3": ALPHA, "n": 1.5})
    m = _data(truth, noise=0.02)
    return m, brdffit.fit(m, "ggx")


@pytest.mark.parametrize("suffix,renderer", [(".gltf", "gltf"), (".mtlx", "materialx"), (".mtlx", "openpbr"),
                                             (".py", "principled")])
def test_each_file_reads_back_the_exported_values_with_alpha_mapped_once(ggx_fit, tmp_path, suffix, renderer):
    m, r = ggx_fit
    path = str(tmp_path / f"material{suffix}")
    dev = export(r, path, m, renderer=renderer)
    assert dev.renderer == renderer and np.isfinite(dev.p95) and dev.visual is not None
    assert "p95" in dev.text and "%" in dev.text
    c3 = r.params["c3"]
    if suffix == ".gltf":
        back = read_gltf(path)
        doc = json.loads(open(path).read())
        assert set(doc["extensionsUsed"]) == {"KHR_materials_ior", "KHR_materials_specular"}
        assert back["ior"] == pytest.approx(r.params["n"], rel=1e-12)
        assert doc["materials"][0]["extras"]["brdffit"]["p95_relative"] == pytest.approx(dev.p95)
        from pygltflib import GLTF2
        from pygltflib.validator import validate

        validate(GLTF2().load(path))  # pygltflib's validator, on the file as written
        pbr = doc["materials"][0]["pbrMetallicRoughness"]  # the schema's ranges
        assert all(0 <= v <= 1 for v in pbr["baseColorFactor"]) and 0 <= pbr["roughnessFactor"] <= 1
        spec = doc["materials"][0]["extensions"]["KHR_materials_specular"]
        assert 0 <= spec["specularFactor"] <= 1 and min(spec["specularColorFactor"]) >= 0
        assert doc["materials"][0]["extensions"]["KHR_materials_ior"]["ior"] >= 1
    elif renderer == "materialx":
        back, (ok, why) = read_materialx(path)
        assert ok, why
        back["alpha"] = back["dielectric_bsdf.roughness"][0]
        assert back["dielectric_bsdf.roughness"][1] == back["alpha"]
        assert back["dielectric_bsdf.ior"] == pytest.approx(r.params["n"], rel=1e-12)
    elif renderer == "openpbr":
        back, (ok, why) = read_materialx(path)
        assert ok, why
        assert '<open_pbr_surface name="fitted_surface"' in open(path).read()
        back["alpha"] = back["open_pbr_surface.specular_roughness"] ** 2
        assert back["open_pbr_surface.specular_ior"] == pytest.approx(r.params["n"], rel=1e-12)
    else:
        back = read_blender(path)
        compile(open(path).read(), path, "exec")
    assert back["alpha"] == pytest.approx(c3, rel=1e-12)  # not c3^2, not sqrt(c3)


def test_an_export_close_to_the_fit_keeps_the_fits_visual_verdict(ggx_fit):
    m, r = ggx_fit
    dev = deviation(r, to_target(r, "materialx"), m)
    assert dev.p95 < 0.1
    close = _result("trowbridge-reitz+smith-correlated+schlick", {"ks": UNIT, "c3": ALPHA, "n": 2.2})
    data = _data(close)
    fitted = brdffit.fit(data, "trowbridge-reitz+smith-correlated+schlick")
    exact = deviation(fitted, to_target(fitted, "gltf"), data)
    assert exact.p95 < 0.01
    assert exact.visual.adequate == fitted.visual.adequate


def test_what_a_target_cannot_hold_is_refused_in_words():
    two = _result("lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel",
                  {"kd": 0.3, "ks": 0.5, "c3": 0.3, "n": 1.5, "ks_2": 0.2, "c3_2": 0.05, "n_2": 1.5})
    with pytest.raises(ExportRefused, match="2 specular lobes.*Mitsuba"):
        to_target(two, "gltf")
    aniso = _result("trowbridge-reitz-aniso+smith+fresnel", {"ks": 1.0, "c3_u": 0.2, "c3_v": 0.4, "n": 1.5})
    with pytest.raises(ExportRefused, match="anisotropic"):
        to_target(aniso, "materialx")
    rgb = _result("ggx", {"kd[R]": 0.3, "kd[G]": 0.2, "kd[B]": 0.1, "ks[R]": 1.0, "ks[G]": 1.0, "ks[B]": 1.0,
                          "c3[R]": 0.2, "c3[G]": 0.3, "c3[B]": 0.3, "n": 1.5}, channels=("R", "G", "B"))
    with pytest.raises(ExportRefused, match="roughness varies per channel"):
        to_target(rgb, "principled")


def test_a_metal_exports_as_metallic_and_says_what_it_drops(tmp_path):
    r = _result("ggx-conductor", {"ks": UNIT, "c3": ALPHA, "n": 0.2, "k": 3.6})
    path = str(tmp_path / "metal.mtlx")
    export(r, path)  # no data: the deviation over a hemisphere grid
    back, (ok, why) = read_materialx(path)
    assert ok, why
    assert back["conductor_bsdf.ior"] == [0.2] * 3 and back["conductor_bsdf.extinction"] == [3.6] * 3
    assert back["conductor_bsdf.roughness"] == [ALPHA, ALPHA]
    t = to_target(r, "gltf")
    assert t.kind == "metal" and t.per_channel[""]["metallic"] == 1.0
    assert t.per_channel[""]["base_color"] == pytest.approx(float(fresnel_conductor(1.0, 0.2, 3.6)))
    assert any("Schlick" in loss for loss in t.losses)
    o = to_target(r, "openpbr")
    assert o.per_channel[""]["base_metalness"] == 1.0 and any("F82" in loss for loss in o.losses)
    # the F82-tint metal equals the exact conductor at normal incidence: along the normal, only the energy
    # compensation separates OpenPBR from the fit
    g = brdffit.Geometry.from_degrees(np.array([0.0]), 0.0, np.array([0.0]), 0.0)
    ratio = o.brdf("", g)[0] / float(np.asarray(r.predict(brdffit.Measurements([0.0], [0.0], [0.0], [0.0], [1.0])))[0])
    assert ratio == pytest.approx(float(compensation(1.0, ALPHA, fresnel_conductor(1.0, 0.2, 3.6))), rel=1e-10)


def test_cli_export_from_a_fit_json_and_its_errors(ggx_fit, tmp_path, capsys):
    m, r = ggx_fit
    data = tmp_path / "data.csv"
    brdffit.save(m, str(data))
    fit_json = tmp_path / "fit.json"
    fit_json.write_text(json.dumps(r.to_json() | {"source": str(data)}, default=float))
    assert fit_from_json(json.loads(fit_json.read_text())).params == pytest.approx(r.params)
    out = tmp_path / "m.gltf"
    assert main(["export", str(fit_json), str(out), "--json", str(tmp_path / "dev.json")]) == 0
    dev = json.loads((tmp_path / "dev.json").read_text())
    assert dev["renderer"] == "gltf" and dev["visual"]["adequate"] in (True, False) and dev["where"] == "the data's directions"
    capsys.readouterr()
    assert main(["export", str(fit_json), str(tmp_path / "m.obj")]) == 2
    assert "the extension picks the renderer" in capsys.readouterr().err
    assert not (tmp_path / "m.obj").exists()
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "ggx",\n "params": }')
    assert main(["export", str(bad), str(out)]) == 2
    assert "line 2, column" in capsys.readouterr().err


def _rgb_measurements(brdf, truth, colours=(0.7, 0.4, 0.15), noise=0.01, seed=1, n=900):
    """R, G, B data from a renderer's own BRDF with multiplicative noise (no sigma: the default path)."""
    rng = np.random.default_rng(seed)
    ti, to, po = rng.uniform(0, 80, n), rng.uniform(0, 85, n), rng.uniform(0, 360, n)
    g = brdffit.Geometry.from_degrees(ti, 0.0, to, po)
    rows = [np.asarray(brdf({**truth, "base_color": c}, g)) * (1 + noise * rng.standard_normal(n)) for c in colours]
    return brdffit.Measurements(np.tile(ti, 3), np.zeros(3 * n), np.tile(to, 3), np.tile(po, 3), np.concatenate(rows),
                                channel=np.repeat(list("RGB"), n))


@pytest.mark.parametrize("preset,truth", [
    ("gltf", {"roughness": 0.4, "ior": 1.7}),
    ("openpbr", {"specular_roughness": 0.35, "specular_ior": 1.45, "specular_color": 0.8}),
])
def test_a_renderer_preset_recovers_its_parameters_from_the_specifications_brdf(preset, truth):
    from brdffit._models._renderers._gltf import gltf_brdf
    from brdffit._models._renderers._openpbr import openpbr_brdf

    brdf = {"gltf": gltf_brdf, "openpbr": openpbr_brdf}[preset]
    m = _rgb_measurements(brdf, truth)
    r = brdffit.fit(m, preset)
    assert r.converged
    for c, colour in zip("RGB", (0.7, 0.4, 0.15)):
        assert r.params[f"base_color[{c}]"] == pytest.approx(colour, rel=0.02)
    for k, v in truth.items():
        if k == "specular_color":
            assert all(r.params[f"specular_color[{c}]"] == pytest.approx(v, rel=0.02) for c in "RGB")
        else:
            assert r.params[k] == pytest.approx(v, rel=0.02)
    target = to_target(r, preset)
    assert target.losses == () and deviation(r, target, m).maximum < 1e-12  # exact by construction


def test_principled_recovers_mitsubas_parameters_and_exports_back_to_it_exactly():
    from mitsuba_reference import evaluate, hemisphere, mitsuba

    mi = mitsuba()
    truth = {"base_color": 0.6, "roughness": 0.45, "eta": 1.6}
    angles = hemisphere(theta_i=(10.0, 30.0, 50.0, 70.0), theta_o_step=5.0, phi_o_step=20.0)
    bsdf = mi.load_dict({"type": "principled", "base_color": {"type": "rgb", "value": [0.6] * 3}, "roughness": 0.45,
                         "eta": 1.6})
    value = evaluate(bsdf, *angles)
    value = value * (1 + 0.01 * np.random.default_rng(0).standard_normal(value.shape))
    m = brdffit.Measurements(*angles, value)
    r = brdffit.fit(m, "principled")
    for k, v in truth.items():
        assert r.params[k] == pytest.approx(v, rel=0.02)
    exported = mi.load_dict(brdffit.to_mitsuba_dict(r))
    back = evaluate(exported, *angles)
    np.testing.assert_allclose(back, np.asarray(r.predict(m)), rtol=1e-4)
    assert brdffit.mitsuba_departure(r).exact
    assert to_target(r, "principled").losses == ()
    assert any("converted from the principled preset" in loss for loss in to_target(r, "gltf").losses)


REAL_FILES = ("alta_cea_retro_3M_yellow.dat", "cornell_garnet_red.astm", "cornell_krylon_blue.astm",
              "rgl_golden_paper_pgII.txt", "rgl_satin_rosaline_rgb.bsdf", "rgl_vch_golden_yellow_rgb.bsdf",
              "zemax_radiant_imaging_sphere.bsdf")


@pytest.mark.parametrize("name", REAL_FILES)
def test_real_files_state_a_deviation_for_every_target(name, tmp_path):
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "shared" / "realdata" / name
    if not path.exists():
        pytest.skip(f"{path} is not here")
    m = brdffit.load(path)
    r = brdffit.fit(m, "blinn")
    for suffix, renderer in ((".gltf", "gltf"), (".mtlx", "materialx"), (".mtlx", "openpbr"), (".py", "principled")):
        out = tmp_path / f"{renderer}{suffix}"
        dev = export(r, str(out), m, renderer=renderer)
        assert out.exists() and np.isfinite(dev.p95) and dev.n_samples > 0
        assert dev.visual is not None and set(dev.visual.regions) == set(r.visual.regions)
        for k, region in r.visual.regions.items():  # the fit's own bar in every region
            assert dev.visual.regions[k]["threshold"] == pytest.approx(region["threshold"]), (renderer, k)
        assert f"{renderer}: " in dev.text and "% from the fit at the data's directions" in dev.text
        if suffix == ".mtlx":
            assert read_materialx(str(out))[1][0]


def _blender_python():
    import os
    from pathlib import Path

    path = Path(os.environ.get("BRDFFIT_BLENDER_PYTHON", Path(__file__).resolve().parents[1] / ".venv-blender/bin/python"))
    return str(path) if path.exists() else None


_READ_BACK = """
import json, runpy, sys
ns = runpy.run_path(sys.argv[1], run_name="brdffit_test")
mat = ns["build"]()
b = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
print(json.dumps({"distribution": b.distribution, "base_color": list(b.inputs["Base Color"].default_value)[:3],
                  "metallic": b.inputs["Metallic"].default_value, "roughness": b.inputs["Roughness"].default_value,
                  "ior": b.inputs["IOR"].default_value}))
"""


def test_the_blender_script_builds_the_material_in_blender(ggx_fit, tmp_path):
    import subprocess

    python = _blender_python()
    if python is None:
        pytest.skip("no Blender Python module (make blender installs the bpy wheel in .venv-blender)")
    m, r = ggx_fit
    path = tmp_path / "material.py"
    export(r, str(path), m)
    run = subprocess.run([python, "-c", _READ_BACK, str(path)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    node = json.loads(run.stdout.strip().splitlines()[-1])
    want = read_blender(str(path))
    assert node["distribution"] == "GGX"
    for key in ("metallic", "roughness", "ior"):
        assert node[key] == pytest.approx(want[key], rel=1e-6)  # Blender keeps float32
    assert node["base_color"] == pytest.approx(want["base_color"], rel=1e-6)
    assert node["roughness"] ** 2 == pytest.approx(r.params["c3"], rel=1e-6)  # Blender's alpha is the fitted c3


def test_every_renderer_preset_parameter_has_a_posterior_prior_within_its_bounds():
    from brdffit._fit._priors import priors_for
    from brdffit._models._presets import RENDERER_PRESETS

    for name in RENDERER_PRESETS:
        m = brdffit.model(name)
        params = {p.name: p for p in m.parameters}
        priors = priors_for(m.param_names, None, params)
        for k, prior in priors.items():
            assert params[k].lower <= prior.lower < prior.upper <= max(params[k].upper, 1e4)
