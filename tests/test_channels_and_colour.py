"""Joint per-channel fits (R, G, B and spectral), colour with colour-science, albedo, per-channel export."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._analysis._colour import fit_colours
from brdffit._data._colour import colour_kind, encode_srgb, hex_colour, to_linear_srgb, to_xyz
from brdffit._data._synth import CHANNEL_TINTS
from brdffit._fit._priors import priors_for
from brdffit._models._energy import directional_albedo

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"
RGB = DATA / "mgo_blinn_hemisphere_rgb.csv"
SPECTRAL = DATA / "mgo_blinn_hemisphere_spectral.csv"
WAVELENGTHS = ("400", "450", "500", "550", "600", "650", "700")


@pytest.fixture(scope="module")
def rgb():
    m = brdffit.load(RGB)
    return m, brdffit.fit(m, "blinn")


@pytest.fixture(scope="module")
def spectral():
    m = brdffit.load(SPECTRAL)
    return m, brdffit.fit(m, "blinn", per_channel=("kd", "ks", "n"))


def _within(r, name, truth, k=3.5):
    e = r.estimates[name]
    return abs(e.value - truth) <= k * e.stderr


def test_rgb_joint_fit_shares_roughness_and_recovers_each_channel(rgb):
    m, r = rgb
    assert r.converged and r.channels == ("R", "G", "B")
    assert set(r.params) == {"kd[R]", "kd[G]", "kd[B]", "ks[R]", "ks[G]", "ks[B]", "c3", "n"}
    for c, tint in CHANNEL_TINTS.items():
        for name, truth in (("kd", 0.6 * tint), ("ks", 1.0 * tint)):
            assert _within(r, f"{name}[{c}]", truth) and abs(r.params[f"{name}[{c}]"] / truth - 1) < 0.02
    assert _within(r, "c3", 0.35) and _within(r, "n", 1.8)
    assert r.channel_params("G") == pytest.approx({"kd": r.params["kd[G]"], "ks": r.params["ks[G]"],
                                                   "c3": r.params["c3"], "n": r.params["n"]})
    j = r.to_json()
    assert j["channels"] == ["R", "G", "B"] and "kd[B]" in j["params"]


def test_joint_fit_pools_the_roughness_information(rgb):
    # c3 is seen by all three channels: the joint stderr is below any one channel's, about 1/sqrt(3) of the mean
    m, r = rgb
    singles = [brdffit.fit(m.of_channel(c), "blinn") for c in m.channels]
    se = [s.stderr["c3"] for s in singles]
    assert r.stderr["c3"] < min(se)
    assert r.stderr["c3"] == pytest.approx(np.sqrt(1 / np.sum(1 / np.square(se))), rel=0.15)
    for c, s in zip(m.channels, singles):
        assert abs(s.params["kd"] - r.params[f"kd[{c}]"]) < 3 * s.stderr["kd"]


def test_the_fit_evaluates_each_sample_in_its_own_channel(rgb):
    m, r = rgb
    mod = brdffit.model("blinn")
    f = np.asarray(mod.brdf(r.sample_params(m), m.geometry()))
    for c in m.channels:
        part = m.of_channel(c)
        assert f[m.channel == c] == pytest.approx(np.asarray(mod.brdf(r.channel_params(c), part.geometry())), rel=1e-12)


def test_spectral_fit_recovers_kd_and_the_dispersion_of_n(spectral):
    m, r = spectral
    assert r.converged and r.channels == WAVELENGTHS
    for c in WAVELENGTHS:
        assert _within(r, f"kd[{c}]", float(m.metadata[f"true_kd[{c}]"]))
        assert _within(r, f"n[{c}]", float(m.metadata[f"true_n[{c}]"]))
        assert _within(r, f"ks[{c}]", 1.0)
    assert _within(r, "c3", 0.35)
    # dispersion: n falls with wavelength by ~0.04 over 400-700 nm, several stderr: the fit sees it
    slope = np.polyfit([float(c) for c in WAVELENGTHS], [r.params[f"n[{c}]"] for c in WAVELENGTHS], 1)[0]
    assert slope * 300 == pytest.approx(-0.042, abs=0.02)


def test_per_channel_kd_with_a_shared_ks_is_solved_exactly():
    from scipy.optimize import lsq_linear

    from brdffit._fit._linear import _per_channel_with_shared_lsq

    rng = np.random.default_rng(0)
    for _ in range(60):  # random problems, truths inside and outside the bounds: the bounded optimum, as BVLS
        c, n = int(rng.integers(1, 6)), 30
        a, b = rng.uniform(0, 1, (c, n)), rng.uniform(0, 1, (c, n)) * rng.uniform(0, 3)
        y = a * rng.uniform(-0.5, 1.5, c)[:, None] + b * rng.uniform(-0.5, 2) + 0.05 * rng.standard_normal((c, n))
        sums = [np.sum(u * v, 1) for u, v in ((a, a), (a, b), (b, b), (a, y), (b, y))]
        p, s = _per_channel_with_shared_lsq(*sums, (0.0, 1.0), (0.0, math.inf))
        design = np.zeros((c * n, c + 1))
        for k in range(c):
            design[k * n:(k + 1) * n, k], design[k * n:(k + 1) * n, c] = a[k], b[k]
        ref = lsq_linear(design, y.reshape(-1), bounds=(np.zeros(c + 1), np.r_[np.ones(c), np.inf]), method="bvls",
                         tol=1e-14)
        cost = lambda x: np.sum((design @ x - y.reshape(-1)) ** 2)  # noqa: E731
        assert cost(np.r_[np.asarray(p), float(s)]) <= cost(ref.x) * (1 + 1e-9) + 1e-12


def test_spectral_fit_with_a_white_highlight(spectral):
    m, _ = spectral
    # the file's truth: kd and n vary with wavelength, ks does not (a dielectric's highlight is white)
    r = brdffit.fit(m.select(np.arange(len(m)) % 2 == 0), "blinn", per_channel=("kd", "n"))
    assert r.converged and "ks" in r.params and "ks[400]" not in r.params
    for c in WAVELENGTHS:
        assert _within(r, f"kd[{c}]", float(m.metadata[f"true_kd[{c}]"]))
        assert _within(r, f"n[{c}]", float(m.metadata[f"true_n[{c}]"]))
    assert _within(r, "ks", 1.0) and _within(r, "c3", 0.35)


def test_channel_options_that_cannot_work_say_why():
    m = brdffit.load(RGB)
    with pytest.raises(ValueError, match="shininess"):
        brdffit.fit(m, "blinn", per_channel=("kd", "ks", "shininess"))
    with pytest.raises(ValueError, match="different channels"):
        brdffit.fit_many([m, m.of_channel("R")], "blinn")
    # ks fixed: kd alone per channel is fine
    r = brdffit.fit(m.select(np.arange(len(m)) % 4 == 0), "blinn", per_channel=("kd",), fixed={"ks": 0.9})
    assert r.converged and r.params["ks"] == 0.9 and r.estimates["ks"].fixed and "kd[B]" in r.params


def test_priors_given_for_a_base_name_apply_to_every_channel():
    p = priors_for(["kd[R]", "kd[G]", "c3"], {"kd": ("uniform", 0.0, 0.5)})
    assert p["kd[R]"].upper == 0.5 and p["kd[G]"].upper == 0.5 and p["c3"].upper == 1.0
    with pytest.raises(ValueError, match="not fitted"):
        priors_for(["kd[R]"], {"ks": ("uniform", 0.0, 1.0)})


# --- colour ------------------------------------------------------------------------------------


def test_colour_kinds():
    assert colour_kind(("R", "G", "B")) == "rgb" and colour_kind(("b", "g", "r")) == "rgb"
    assert colour_kind(WAVELENGTHS) == "spectral"
    assert colour_kind(("a", "b")) is None and colour_kind(("1000", "2000")) is None and colour_kind(("550",)) is None


def test_a_perfect_white_reflector_is_the_d65_white_point_and_srgb_white():
    xyz = to_xyz(np.ones(len(WAVELENGTHS)), WAVELENGTHS)
    assert xyz == pytest.approx([0.95047, 1.0, 1.08883], abs=2e-4)  # D65, CIE 1931 2 degree
    assert to_linear_srgb(np.ones(7), WAVELENGTHS) == pytest.approx([1, 1, 1], abs=2e-4)
    assert hex_colour(np.ones(3)) == "#ffffff"
    assert encode_srgb(np.array([0.5]))[0] == pytest.approx(0.735356983, abs=1e-8)  # IEC 61966-2-1


def test_xyz_agrees_with_colour_science_on_the_interpolated_spectrum():
    import colour

    rng = np.random.default_rng(3)
    values = rng.uniform(0.05, 0.95, len(WAVELENGTHS))
    sd = colour.SpectralDistribution(dict(zip([float(w) for w in WAVELENGTHS], values)))
    sd = sd.copy().align(colour.SpectralShape(360, 780, 1), interpolator=colour.LinearInterpolator,
                         extrapolator_kwargs={"method": "Constant", "left": None, "right": None})
    expected = colour.sd_to_XYZ(sd, colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"],
                                colour.SDS_ILLUMINANTS["D65"], method="Integration") / 100
    assert to_xyz(values, WAVELENGTHS) == pytest.approx(expected, rel=1e-9)


def test_colour_broadcasts_keeps_nan_and_reorders_rgb():
    rng = np.random.default_rng(0)
    v = rng.uniform(0, 1, (4, 5, 7))
    out = to_xyz(v, WAVELENGTHS)
    assert out.shape == (4, 5, 3) and out[2, 3] == pytest.approx(to_xyz(v[2, 3], WAVELENGTHS))
    v[1, 1, 2] = np.nan
    out = to_xyz(v, WAVELENGTHS)
    assert np.all(np.isnan(out[1, 1])) and np.all(np.isfinite(out[0]))
    assert to_linear_srgb(np.array([0.1, 0.2, 0.3]), ("B", "G", "R")) == pytest.approx([0.3, 0.2, 0.1])
    with pytest.raises(ValueError, match="no colour"):
        to_xyz(np.ones(2), ("a", "b"))


def test_fit_colours_of_the_yellow_ceramic(spectral, rgb):
    _, r = spectral
    c = fit_colours(r)
    lin = np.array(c["diffuse albedo kd"]["srgb_linear"])
    assert lin[0] > lin[1] > lin[2] > 0 and c["diffuse albedo kd"]["in_gamut"]  # the tint rises to the red
    assert c["diffuse albedo kd"]["xyz"][1] == pytest.approx(0.52, abs=0.02)  # Y of the tinted kd
    # the albedo at normal incidence adds the white specular part: brighter, less saturated
    alb = np.array(c["albedo at normal incidence"]["srgb_linear"])
    assert np.all(alb > lin) and alb[2] / alb[0] > lin[2] / lin[0]
    _, r_rgb = rgb
    assert fit_colours(r_rgb)["diffuse albedo kd"]["srgb_linear"] == pytest.approx(
        [r_rgb.params[f"kd[{k}]"] for k in "RGB"])


def test_directional_albedo_of_a_lambertian_is_kd_and_converges_for_a_sharp_lobe():
    lam = brdffit.model("lambert")
    for ti in (0.0, 60.0):
        assert directional_albedo(lam, {"kd": 0.6}, ti) == pytest.approx(0.6, rel=5e-5)  # the horizon cuts cells
    blinn = brdffit.model("blinn")
    p = {"kd": 0.0, "ks": 1.0, "c3": 0.03, "n": 1.8}
    assert directional_albedo(blinn, p) == pytest.approx(directional_albedo(blinn, p, n_psi=1024, n_chi=512), rel=1e-4)


# --- export and reports ------------------------------------------------------------------------


def test_rgb_and_spectral_export(rgb, spectral):
    _, r = rgb
    d = brdffit.to_mitsuba_dict(r)
    refl = d["bsdf_0"]["reflectance"]
    assert refl["type"] == "srgb" and refl["color"] == pytest.approx([2 * r.params[f"kd[{c}]"] for c in "RGB"])
    spec = d["bsdf_1"]["specular_reflectance"]["color"]
    assert spec == pytest.approx([2 * 4 * math.pi * r.params["c3"] ** 2 * r.params[f"ks[{c}]"] for c in "RGB"])
    assert '<texture type="srgb" name="reflectance">' in brdffit.to_mitsuba_xml(r)
    _, s = spectral
    eta = brdffit.to_mitsuba_dict(s)["bsdf_1"]["eta"]
    assert eta["type"] == "spectrum" and [w for w, _ in eta["value"]] == [float(w) for w in WAVELENGTHS]
    assert eta["value"][0][1] == s.params["n[400]"]
    assert 'value="400:' in brdffit.to_mitsuba_xml(s)
    plain = brdffit.to_plain_json(s)
    assert plain["channels"]["550"]["n"] == s.params["n[550]"]
    assert plain["lobes"][0]["550"]["specular_scale"] > 0


@pytest.mark.parametrize("form", ["dict", "xml"])
def test_mitsuba_loads_the_rgb_export_and_keeps_the_channel_ratios(rgb, form):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    _, r = rgb
    if form == "dict":
        bsdf = mi.load_dict(brdffit.to_mitsuba_dict(r))
    else:
        bsdf_xml = brdffit.to_mitsuba_xml(r, standalone=False)
        scene = f"<scene version='3.0.0'>{bsdf_xml}<shape type='sphere'><ref id='fitted'/></shape></scene>"
        bsdf = mi.load_string(scene).shapes()[0].bsdf()
    t = math.radians(10.0)
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(math.sin(t), 0, math.cos(t))
    value = np.array(bsdf.eval(mi.BSDFContext(), si, mi.Vector3f(-math.sin(t), 0, math.cos(t))))
    ours = np.array([float(brdffit.model("blinn").brdf(r.channel_params(c), brdffit.Geometry.from_degrees(
        10.0, 0.0, 10.0, 180.0))) for c in "RGB"])
    assert value / value[0] == pytest.approx(ours / ours[0], rel=0.01)


def test_the_fit_report_of_a_colour_fit_has_swatches_and_colour_spheres(rgb, tmp_path):
    m, r = rgb
    from brdffit._report._pages import write_fit_report

    page = write_fit_report(m, r, tmp_path / "rgb")
    md = (tmp_path / "rgb" / "report.md").read_text()
    assert page.exists() and "## Channels" in md and "D65" in md
    colours = json.loads((tmp_path / "rgb" / "colours.json").read_text())
    assert colours["diffuse albedo kd"]["hex"] == hex_colour(np.array([r.params[f"kd[{c}]"] for c in "RGB"]))
    for fig in ("swatches", "spheres", "channel_parameters", "hemisphere"):
        assert (tmp_path / "rgb" / "figures" / f"{fig}.png").stat().st_size > 1000


def test_cli_fits_one_channel_or_refuses_a_split_it_cannot_do(tmp_path):
    out = tmp_path / "g.json"
    run = lambda *a: subprocess.run([sys.executable, "-m", "brdffit._cli", "fit", RGB, "--model", "blinn",  # noqa: E731
                                     "--quiet", *a], capture_output=True, text=True)
    p = run("--channel", "G", "--json", str(out))
    assert p.returncode == 0, p.stderr
    j = json.loads(out.read_text())
    assert "channels" not in j and j["params"]["kd"]["value"] == pytest.approx(0.54, rel=0.02)
    p = run("--per-channel", "kd,shininess")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "shininess" in p.stderr


def test_channel_codes_keep_first_appearance_order_and_follow_the_samples():
    from brdffit._data._channels import Channels

    labels = np.array(["G", "R", "G", "B", "R", "B", "G"])
    m = brdffit.Measurements(*(np.full(7, 30.0),) * 2, np.full(7, 30.0), np.full(7, 180.0), np.arange(7.0),
                             channel=labels)
    distinct, codes = m.channel_codes
    assert m.channels == distinct == ("G", "R", "B")
    assert [distinct[c] for c in codes] == labels.tolist()
    # a fit's own channel order maps each sample to its label there
    assert Channels(("R", "G", "B")).index_of(m).tolist() == [1, 0, 1, 2, 0, 2, 1]
    same = m.replace(sigma=np.ones(7))  # the labels unchanged: the codes handed on, not computed again
    assert same.__dict__["channel_codes"] is m.__dict__["channel_codes"]
    part = m.select(labels != "G")  # new labels: new codes
    assert part.channels == ("R", "B") and part.channel_codes[1].tolist() == [0, 1, 0, 1]
    with pytest.raises(ValueError, match="not among"):
        Channels(("R", "G")).index_of(m)
