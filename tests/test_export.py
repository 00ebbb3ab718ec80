"""Renderer export: the GGX mapping, the Mitsuba dictionary and XML."""

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import brdffit

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"


@pytest.fixture(scope="module")
def mgo_fit():
    return brdffit.fit(brdffit.load(DATA / "mgo_blinn_in-plane.csv"), "blinn")


def test_mitsuba_dict_maps_c3_to_ggx_alpha(mgo_fit):
    d = brdffit.to_mitsuba_dict(mgo_fit)
    p = mgo_fit.params
    assert d["type"] == "blendbsdf" and d["weight"] == 0.5
    assert d["bsdf_0"]["reflectance"]["value"] == pytest.approx(2 * p["kd"])
    spec = d["bsdf_1"]
    assert spec["alpha"] == p["c3"] and spec["distribution"] == "ggx" and spec["eta"]["value"] == p["n"]
    assert spec["specular_reflectance"]["value"] == pytest.approx(2 * 4 * math.pi * p["c3"] ** 2 * p["ks"])


def test_the_mapping_reproduces_the_fitted_lobe_with_smith_replaced(mgo_fit):
    # Mitsuba's GGX lobe s D_GGX G F / (4 N.E N.L) with s = 4 pi c3^2 ks equals brdffit's lobe
    # ks D3 G F / (N.E N.L) when both use the same G: check on the specular peak (G = 1 there)
    p = mgo_fit.params
    geom = brdffit.Geometry.from_degrees(30.0, 0.0, 30.0, 180.0)
    ours = float(brdffit.model("trowbridge-reitz+fresnel").brdf({"ks": p["ks"], "c3": p["c3"], "n": p["n"]}, geom))
    a = p["c3"]
    d_ggx = 1 / (math.pi * a * a)  # at N.H = 1
    f = float(brdffit.fresnel(math.cos(math.radians(30)), p["n"]))
    nl = ne = math.cos(math.radians(30))
    mitsuba_like = 4 * math.pi * a * a * p["ks"] * d_ggx * f / (4 * ne * nl)
    assert ours == pytest.approx(mitsuba_like, rel=1e-12)


def test_mitsuba_xml_and_plain_json(mgo_fit):
    root = ET.fromstring(brdffit.to_mitsuba_xml(mgo_fit))
    assert root.tag == "bsdf" and root.get("type") == "blendbsdf"
    inner = [b.get("type") for b in root.findall("bsdf")]
    assert inner == ["diffuse", "roughconductor"]
    alpha = root.find("bsdf[@type='roughconductor']/float[@name='alpha']")
    assert float(alpha.get("value")) == mgo_fit.params["c3"]
    j = brdffit.to_plain_json(mgo_fit)
    assert j["model"] == "lambert+trowbridge-reitz+v-groove+fresnel" and j["lobes"][0]["alpha"] == mgo_fit.params["c3"]
    lobe, n = j["lobes"][0], mgo_fit.params["n"]
    assert lobe["roughness"]["roughness"] == pytest.approx(math.sqrt(mgo_fit.params["c3"]), rel=1e-15)
    assert lobe["F0"] == pytest.approx(((n - 1) / (n + 1)) ** 2, rel=1e-14) and lobe["k"] == 0.0
    assert lobe["specular_scale"] == pytest.approx(4 * math.pi * mgo_fit.params["c3"] ** 2 * mgo_fit.params["ks"], rel=1e-14)
    assert j["mitsuba"]["exact"] is False and "v-groove" in j["mitsuba"]["note"]
    with pytest.raises(ValueError, match="trowbridge-reitz"):
        brdffit.to_mitsuba_dict(brdffit.fit(brdffit.load(DATA / "mgo_blinn_in-plane.csv"), "blinn-phong"))


def test_mitsuba_evaluates_close_to_the_fit(mgo_fit):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    bsdf = mi.load_dict(brdffit.to_mitsuba_dict(mgo_fit))
    ctx = mi.BSDFContext()
    def ratio(ti, to):
        si = mi.SurfaceInteraction3f()
        si.wi = mi.Vector3f(*np.asarray(brdffit.direction(ti, 0.0)))
        wo = mi.Vector3f(*np.asarray(brdffit.direction(to, 180.0)))
        value = bsdf.eval(ctx, si, wo)[0] / math.cos(math.radians(to))  # Mitsuba returns f cos(theta_o)
        return value / float(brdffit.model("blinn").brdf(mgo_fit.params, brdffit.Geometry.from_degrees(ti, 0.0, to, 180.0)))

    # Smith vs V-groove shadowing: the same near the normal, Smith lower towards grazing (see _export)
    assert ratio(10.0, 10.0) == pytest.approx(1.0, abs=0.005)
    assert ratio(30.0, 30.0) == pytest.approx(1.0, abs=0.02)
    assert 0.2 < ratio(80.0, 85.0) < ratio(60.0, 60.0) < 0.95


def test_rendered_spheres_show_the_highlight_where_h_equals_n(mgo_fit, tmp_path):
    from brdffit._report import _plots, _spheres

    mod = brdffit.model("blinn")
    img = _spheres.sphere_image(mod, mgo_fit.params, 0.0, size=101)
    assert img.shape == (101, 101) and np.all(np.isfinite(img)) and img[0, 0] == 0.0
    assert np.unravel_index(np.argmax(img), img.shape) == (50, 50)  # lit from the camera: peak at the centre
    side = _spheres.sphere_image(mod, mgo_fit.params, 80.0, size=101)
    assert np.all(side[:, :30] == 0.0)  # the half facing away from a grazing light is dark
    iy, ix = np.unravel_index(np.argmax(side), side.shape)
    assert ix > 50  # the highlight moves towards the light, where H = N (x = sin 40 deg of the radius)
    paths = _plots.render_spheres({"mgo": mgo_fit}, tmp_path / "spheres")
    assert paths[0].exists() and paths[0].suffix == ".png"
