"""The rendered verdict (docs/conventions.md §5c.5): the measured material and the fit on a sphere, under a point
light and an environment, and the ΔE_ITP image between them."""

import math
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._judge import _rendered
from brdffit._judge._rendered import rendered_verdict

REAL = Path(__file__).resolve().parents[2] / "shared" / "realdata"
SATIN = REAL / "rgl_satin_rosaline_rgb.bsdf"


def _fit_of(model, params, channels=("R", "G", "B")):
    """A FitResult-like object: what the renderer reads of a fit."""

    class Fit:
        components = None
        model = None
        residual = "log"

        def channel_params(self, c):
            return params[c]

    f = Fit()
    f.model, f.channels, f.params = model, channels, params[channels[0]]
    return f


def _render_of(model, truth, fitted, scene=("point light", np.array([[math.sin(0.8), 0.0, math.cos(0.8)]]),
                                              np.array([1.0]))):
    mod = brdffit.model(model)

    def measured(light, view):
        g = brdffit.Geometry.from_vectors(light, view)
        return np.stack([np.asarray(mod.brdf(truth[c], g)) for c in "RGB"], axis=-1)

    return _rendered._render(scene[0], scene[1], scene[2], measured, _fit_of(model, fitted), 1.0, ("R", "G", "B"))


def test_a_fit_equal_to_the_material_renders_without_difference_and_a_wrong_one_shows():
    truth = {c: {"kd": kd, "ks": 0.4, "c3": 0.1, "n": 1.5} for c, kd in zip("RGB", (0.6, 0.3, 0.2))}
    same = _render_of("ggx", truth, truth)
    assert same.max < 1e-9  # the same BRDF, evaluated by two programs
    rougher = _render_of("ggx", truth, {c: {**p, "c3": 0.2} for c, p in truth.items()})
    assert rougher.p95 > 1.0  # the highlight's spread shows
    # both scenes light the sphere: the environment from every side, the point light only its lit half
    env = _render_of("ggx", truth, {c: {**p, "c3": 0.2} for c, p in truth.items()},
                     ("environment", *_rendered._environment()))
    lit = lambda r: int((r.measured.max(axis=-1) > 0).sum())  # noqa: E731
    assert lit(env) > lit(rougher) and env.mean > 0  # the sky lights the side the point light leaves dark


def test_a_white_lambertian_facing_the_light_receives_one_over_pi():
    white = {c: {"kd": 1.0} for c in "RGB"}
    r = _render_of("lambert", white, white)
    normal, _, _, inside = _rendered.sphere_frame()
    a = 0.8
    facing = np.unravel_index(np.argmax(np.where(inside, normal @ np.array([math.sin(a), 0.0, math.cos(a)]), -1)),
                              inside.shape)
    assert r.measured[facing][0] == pytest.approx(1 / math.pi, rel=2e-3)  # the nearest pixel's cosine


def test_a_file_that_is_not_an_rgl_tensor_says_why_it_is_not_rendered(tmp_path):
    m = brdffit.load(Path(__file__).resolve().parents[1] / "data_synthetic" / "mgo_blinn_in-plane.csv")
    v = rendered_verdict(m, brdffit.fit(m, "lambert", visual=False))
    assert not v.renders and "RGL tensor" in v.reason and v.to_json()["rendered"] is False


@pytest.fixture(scope="module")
def satin():
    pytest.importorskip("mitsuba")
    if not SATIN.exists():
        pytest.skip("no ../shared/realdata")
    return brdffit.load(SATIN)


@pytest.mark.slow
def test_mitsubas_measured_plugin_reads_the_file_as_brdffit_does(satin):
    """The measured sphere's renderer agrees with the reader at the file's own samples."""
    rng = np.random.default_rng(0)
    sel = rng.choice(len(satin), 400, replace=False)
    light = np.asarray(brdffit.direction(satin.theta_i[sel], satin.phi_i[sel]))
    view = np.asarray(brdffit.direction(satin.theta_o[sel], satin.phi_o[sel]))
    values = _rendered._mitsuba_measured(_rendered._mitsuba_bsdf(str(satin.source)), light, view, 3)
    channel = np.array(["RGB".index(c) for c in np.asarray(satin.channel)[sel]])
    theirs, ours = values[np.arange(sel.size), channel], satin.value[sel]
    shown = ours > 1e-3 * ours.max()
    ratio = np.abs(theirs[shown] / ours[shown] - 1)
    assert np.median(ratio) < 1e-4 and np.percentile(ratio, 90) < 1e-2


@pytest.mark.slow
def test_the_satin_renders_show_lambert_worse_than_a_lobe_in_both_scenes(satin):
    lobe = rendered_verdict(satin, brdffit.fit(satin, "blinn", visual=False))
    flat = rendered_verdict(satin, brdffit.fit(satin, "lambert", visual=False))
    assert [r.scene for r in lobe.renders] == ["point light", "environment"]
    for with_lobe, without in zip(lobe.renders, flat.renders):
        assert with_lobe.p95 < without.p95 and with_lobe.mean < without.mean, with_lobe.scene
    j = lobe.to_json()
    assert j["rendered"] and j["point light"]["p95"] == lobe.renders[0].p95
