"""The renderers' own BRDFs (glTF 2.0, MaterialX pbrlib, Mitsuba 3 principled) against their references: the
specifications' formulas at 50 digits, and Mitsuba itself."""

import numpy as np
import pytest
import reference as ref

import brdffit
from brdffit._models._renderers._gltf import gltf_brdf
from brdffit._models._renderers._materialx import materialx_brdf
from brdffit._models._renderers._openpbr import f82_tint_fresnel, openpbr_brdf, tint_of_conductor
from brdffit._models._renderers._principled import principled_brdf
from brdffit._terms._geometry import Geometry

# every angle, grazing included: incidences and views to 89.9 degrees, in the plane and across it
_T = np.array([0.0, 5.0, 30.0, 60.0, 80.0, 88.0, 89.9])
_TI, _TO, _PO = (a.ravel() for a in np.meshgrid(_T, _T, np.array([0.0, 60.0, 150.0, 180.0]), indexing="ij"))
GEOMETRY = Geometry.from_degrees(_TI, 0.0, _TO, _PO)


def _cosines(geom):
    return zip(*(np.asarray(x) for x in (geom.n_dot_l, geom.n_dot_e, geom.n_dot_h, geom.e_dot_h)))


def _relative_error(ours, exact):
    exact = np.array([float(x) for x in exact])
    return np.max(np.abs(np.asarray(ours) / exact - 1))


GLTF_CASES = [
    {"base_color": 0.6, "roughness": 0.5},
    {"base_color": 0.3, "roughness": 0.08, "ior": 1.8, "specular": 0.7, "specular_color": 1.3, "specular_color_max": 1.6},
    {"base_color": 0.9, "roughness": 0.3, "metallic": 1.0},
    {"base_color": 0.2, "roughness": 1.0, "metallic": 0.4, "ior": 200.0},
]


@pytest.mark.parametrize("p", GLTF_CASES)
def test_gltf_equals_its_specification_at_50_digits(p):
    exact = [ref.gltf_brdf(*c, p) for c in _cosines(GEOMETRY)]
    assert _relative_error(gltf_brdf(p, GEOMETRY), exact) < 1e-10


MATERIALX_CASES = [
    ("dielectric", {"base_color": 0.5, "ior": 1.5, "alpha": 0.2}),
    ("dielectric", {"base_color": 0.1, "ior": 1.9, "alpha": 0.01, "weight": 0.6, "tint": 2.5}),
    ("conductor", {"base_color": 0.0, "n": 0.2, "k": 3.6, "alpha": 0.35}),
    ("conductor", {"base_color": 0.05, "n": 1.4, "k": 7.0, "alpha": 0.9, "weight": 0.8}),
]


@pytest.mark.parametrize("kind,p", MATERIALX_CASES)
def test_materialx_graphs_equal_the_reference_glsl_at_50_digits(kind, p):
    exact = [ref.materialx_brdf(kind, *c, p) for c in _cosines(GEOMETRY)]
    assert _relative_error(materialx_brdf(kind, p, GEOMETRY), exact) < 1e-10


OPENPBR_CASES = [
    {"base_color": 0.6, "specular_roughness": 0.5},
    {"base_color": 0.2, "specular_roughness": 0.1, "specular_ior": 1.8, "specular_weight": 0.6, "specular_color": 1.4},
    {"base_color": 0.9, "specular_roughness": 0.4, "base_metalness": 1.0, "specular_color": 0.8},
    {"base_color": 0.5, "specular_roughness": 0.95, "base_metalness": 0.3, "specular_weight": 0.7, "base_weight": 0.8},
]


@pytest.mark.parametrize("p", OPENPBR_CASES)
def test_openpbr_equals_its_reference_graph_at_50_digits(p):
    exact = [ref.openpbr_brdf(*c, p) for c in _cosines(GEOMETRY)]
    assert _relative_error(openpbr_brdf(p, GEOMETRY), exact) < 1e-10


@pytest.mark.parametrize("n,k", [(0.2, 3.6), (1.4, 7.0), (2.9, 3.0)])  # silver-, aluminium-, iron-like
def test_the_f82_tint_is_exact_at_normal_incidence_and_82_degrees_only(n, k):
    from brdffit._terms._fresnel_conductor import fresnel_conductor

    f0 = float(fresnel_conductor(1.0, n, k))
    tint = tint_of_conductor(fresnel_conductor(1 / 7, n, k), f0)
    for mu in (1.0, 1 / 7):
        assert float(f82_tint_fresnel(mu, f0, tint)) == pytest.approx(float(fresnel_conductor(mu, n, k)), rel=1e-12)
    mu = np.linspace(0.02, 0.98, 49)
    assert np.max(np.abs(np.asarray(f82_tint_fresnel(mu, f0, tint)) / np.asarray(fresnel_conductor(mu, n, k)) - 1)) > 1e-4


def test_renderer_brdfs_have_finite_gradients_at_the_extremes():
    import jax

    g = Geometry.from_degrees(np.array([0.0, 89.99, 45.0]), 0.0, np.array([0.0, 89.99, 45.0]), 180.0)
    for f, p in [(gltf_brdf, {"base_color": 0.5, "roughness": 0.02}), (principled_brdf, {"base_color": 0.5, "roughness": 0.02}),
                 (lambda q, geo: materialx_brdf("dielectric", q, geo), {"base_color": 0.5, "alpha": 0.001, "ior": 1.5}),
                 (openpbr_brdf, {"base_color": 0.5, "specular_roughness": 0.03, "base_metalness": 0.5})]:
        grads = jax.jacfwd(lambda q: f(q, g))(p)
        assert all(np.all(np.isfinite(np.asarray(v))) for v in grads.values())
        assert np.all(np.isfinite(np.asarray(f(p, g)))) and np.all(np.asarray(f(p, g)) > 0)


def _mitsuba_principled(p):
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    return mi.load_dict({"type": "principled", "base_color": {"type": "rgb", "value": [p["base_color"]] * 3},
                         "roughness": p["roughness"], "metallic": p.get("metallic", 0.0), "eta": p.get("eta", 1.5)})


@pytest.mark.parametrize("p", [
    {"base_color": 0.7, "roughness": 0.5},
    {"base_color": 0.25, "roughness": 0.2, "eta": 1.9},
    {"base_color": 0.9, "roughness": 0.35, "metallic": 1.0},
    {"base_color": 0.5, "roughness": 0.8, "metallic": 0.3, "eta": 1.33},
])
def test_principled_equals_mitsuba_at_every_angle(p):
    from mitsuba_reference import evaluate

    t = np.array([0.0, 10.0, 30.0, 50.0, 70.0, 80.0, 87.0, 89.5])
    ti, to, po = (a.ravel() for a in np.meshgrid(t, t, np.array([0.0, 45.0, 135.0, 180.0]), indexing="ij"))
    theirs = evaluate(_mitsuba_principled(p), ti, np.zeros_like(ti), to, po)
    ours = np.asarray(principled_brdf(p, brdffit.Geometry.from_degrees(ti, 0.0, to, po)))
    assert np.max(np.abs(ours / theirs - 1)) < 1e-4
