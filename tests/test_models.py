"""Models of docs/conventions.md section 3: names, parameters, reciprocity, stability, transformations."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import brdffit
from brdffit import Geometry

PARAMS = {
    "phong": dict(kd=0.5, ks=0.8, shininess=23.27),
    "blinn-phong": dict(kd=0.5, ks=0.8, shininess=23.27),
    "torrance-sparrow": dict(kd=0.5, ks=0.8, c2=3.428, n=1.8),
    "blinn": dict(kd=0.5, ks=0.8, c3=0.35, n=1.8),
}


def _random_geometry(key, shape):
    k1, k2, k3, k4 = jax.random.split(key, 4)
    ti = jax.random.uniform(k1, shape, minval=0.0, maxval=89.0)
    to = jax.random.uniform(k2, shape, minval=0.0, maxval=89.0)
    pi = jax.random.uniform(k3, shape, minval=-180.0, maxval=180.0)
    po = jax.random.uniform(k4, shape, minval=-180.0, maxval=180.0)
    return ti, pi, to, po


def test_presets_have_documented_components_and_parameters():
    assert brdffit.model("blinn").components_form == "lambert+trowbridge-reitz+v-groove+fresnel"
    assert brdffit.model("torrance-sparrow").param_names == ("kd", "ks", "c2", "n")
    assert brdffit.model("phong").param_names == ("kd", "ks", "shininess")
    m = brdffit.model("fresnel + trowbridge-reitz + v-groove + lambert")  # any order, spaces
    assert m.name == "blinn" and m == brdffit.model("blinn")
    sub = brdffit.model("trowbridge-reitz+v-groove")
    assert sub.param_names == ("ks", "c3") and sub.name == "trowbridge-reitz+v-groove"
    assert brdffit.model("lambert").param_names == ("kd",)
    assert brdffit.model("blinn").bounds["c3"] == (0.0, 1.0)


@pytest.mark.parametrize("bad,needle", [
    ("blin", "unknown model or component 'blin'"),
    ("trowbridge-reitz+v-groove+smith", "a lobe has two shadowing components (v-groove, smith)"),
    ("lambert+fresnel", "comes before any distribution"),
    ("fresnel+trowbridge-reitz+gaussian", "comes before any distribution"),
    ("lambert+lambert", "two diffuse components"),
    ("blinn-phong-lobe+smith", "needs a distribution with a Smith Lambda"),
    ("gaussian+smith-correlated", "needs a distribution with a Smith Lambda"),
])
def test_bad_model_names_list_the_valid_ones(bad, needle):
    with pytest.raises(brdffit.ModelError) as err:
        brdffit.model(bad)
    assert needle in str(err.value)
    if "unknown" in needle or "two" in needle:
        assert "torrance-sparrow" in str(err.value) and "v-groove" in str(err.value)
    assert isinstance(err.value, ValueError)


def test_blinn_by_hand_at_one_geometry():
    ti, to, po = 30.0, 50.0, 180.0
    L = np.array([math.sin(math.radians(ti)), 0, math.cos(math.radians(ti))])
    E = np.array([math.sin(math.radians(to)) * math.cos(math.radians(po)), 0, math.cos(math.radians(to))])
    H = (L + E) / np.linalg.norm(L + E)
    nh, eh, nl, ne = H[2], E @ H, L[2], E[2]
    p = PARAMS["blinn"]
    d = (p["c3"] ** 2 / (nh**2 * (p["c3"] ** 2 - 1) + 1)) ** 2
    g = min(1, 2 * nh * ne / eh, 2 * nh * nl / eh)
    gg = math.sqrt(p["n"] ** 2 + eh**2 - 1)
    f = 0.5 * (gg - eh) ** 2 / (gg + eh) ** 2 * (1 + (eh * (gg + eh) - 1) ** 2 / (eh * (gg - eh) + 1) ** 2)
    intensity = p["kd"] / math.pi * nl + p["ks"] * d * g * f / ne
    geom = Geometry.from_degrees(ti, 0.0, to, po)
    m = brdffit.model("blinn")
    assert float(m.intensity(p, geom)) == pytest.approx(intensity, rel=1e-13)
    assert float(m.brdf(p, geom)) == pytest.approx(intensity / nl, rel=1e-13)


@pytest.mark.parametrize("name", ["torrance-sparrow", "blinn", "lambert+gaussian+v-groove+schlick"])
def test_facet_models_are_reciprocal(name):
    m = brdffit.model(name)
    p = PARAMS.get(name, dict(kd=0.3, ks=1.0, c2=5.0, n=1.5))
    ti, pi, to, po = _random_geometry(jax.random.PRNGKey(0), (2000,))
    fwd = m.brdf(p, Geometry.from_degrees(ti, pi, to, po))
    back = m.brdf(p, Geometry.from_degrees(to, po, ti, pi))
    np.testing.assert_allclose(fwd, back, rtol=1e-12)


def test_phong_forms_are_not_reciprocal():
    m = brdffit.model("blinn-phong")
    fwd = m.brdf(PARAMS["blinn-phong"], Geometry.from_degrees(20.0, 0.0, 60.0, 180.0))
    back = m.brdf(PARAMS["blinn-phong"], Geometry.from_degrees(60.0, 180.0, 20.0, 0.0))
    assert abs(float(fwd) / float(back) - 1) > 0.1


def test_phong_lobe_peaks_at_the_mirror_direction_and_blinn_phong_at_h_equals_n():
    for name in ("phong", "blinn-phong"):
        m = brdffit.model(name)
        p = dict(PARAMS[name], kd=0.0)
        to = np.linspace(0.0, 89.0, 891)
        i = m.intensity(p, Geometry.from_degrees(40.0, 0.0, to, 180.0))
        assert to[int(jnp.argmax(i))] == pytest.approx(40.0)
        assert float(jnp.max(i)) == pytest.approx(0.8, rel=1e-12)  # peak = ks: D = 1 there


EXTREME_ANGLES = [(0.0, 0.0, 0.0, 0.0), (30.0, 0.0, 30.0, 180.0), (89.999, 0.0, 89.999, 180.0),
                  (89.999, 0.0, 0.0, 0.0), (0.0, 0.0, 89.999, 0.0), (89.999, 0.0, 89.999, 0.0),
                  (70.0, 0.0, 89.999, 90.0), (45.0, 10.0, 45.0, 190.0)]
EXTREME_PARAMS = {
    "phong": [dict(kd=0.0, ks=1.0, shininess=0.0), dict(kd=1.0, ks=0.0, shininess=1e5)],
    "blinn-phong": [dict(kd=0.0, ks=1.0, shininess=0.0), dict(kd=1.0, ks=1e3, shininess=1e5)],
    "torrance-sparrow": [dict(kd=0.0, ks=1.0, c2=1e-6, n=1.0), dict(kd=1.0, ks=1.0, c2=1e4, n=1e6),
                         dict(kd=0.5, ks=1.0, c2=3.0, n=1 + 1e-9)],
    "blinn": [dict(kd=0.0, ks=1.0, c3=1e-6, n=1.0), dict(kd=1.0, ks=1.0, c3=1.0, n=1e6),
              dict(kd=0.5, ks=1.0, c3=0.35, n=1 + 1e-9)],
    "cook-torrance": [dict(kd=0.0, ks=1.0, m=1e-4, n=1.0), dict(kd=1.0, ks=1.0, m=10.0, n=1e6)],
    "ggx": [dict(kd=0.0, ks=1.0, c3=1e-6, n=1.0), dict(kd=1.0, ks=1.0, c3=1.0, n=1e6),
            dict(kd=0.5, ks=1.0, c3=0.35, n=1 + 1e-9)],
    "ggx-conductor": [dict(ks=1.0, c3=1e-4, n=0.27, k=2.78), dict(ks=1.0, c3=1.0, n=1e-3, k=0.0),
                      dict(ks=1.0, c3=0.3, n=1.0, k=100.0)],
    "lambert+beckmann+smith-correlated+schlick": [dict(kd=0.5, ks=1.0, m=1e-4, n=1.5), dict(kd=0.5, ks=1.0, m=5.0, n=1.5)],
    "trowbridge-reitz-aniso+smith+fresnel-conductor": [dict(ks=1.0, c3_u=1e-4, c3_v=1.0, n=0.27, k=2.78),
                                                       dict(ks=1.0, c3_u=0.1, c3_v=0.35, n=1.5, k=0.0)],
    "lambert+trowbridge-reitz+smith+fresnel+gaussian+v-groove": [
        dict(kd=0.2, ks=1.0, c3=0.05, n=1.5, ks_2=0.3, c2_2=1e-3), dict(kd=0.2, ks=1.0, c3=1e-6, n=1e6, ks_2=1e3, c2_2=1e4)],
}


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
@pytest.mark.parametrize("name", [n if n in PARAMS else pytest.param(n, marks=pytest.mark.slow) for n in EXTREME_PARAMS])
def test_values_and_gradients_finite_at_the_extremes(name, dtype):
    m = brdffit.model(name)
    ang = np.array(EXTREME_ANGLES, dtype=np.float64).T
    geom = Geometry.from_degrees(*ang).astype(dtype)
    for p in EXTREME_PARAMS[name]:
        p = {k: jnp.asarray(v, dtype) for k, v in p.items()}
        for quantity in (m.brdf, m.intensity):
            value = quantity(p, geom)
            assert value.dtype == dtype and np.all(np.isfinite(value)), (name, p, value)
            grads = jax.jit(jax.jacfwd(quantity))(p, geom)  # compiled: eager tracing dominated the quick loop
            for k, g in grads.items():
                assert np.all(np.isfinite(g)), (name, k, p)
            # d/d(every geometry field) at once: the Geometry is a pytree
            dg = jax.jit(jax.grad(lambda gm: jnp.sum(quantity(p, gm))))(geom)
            for field in ("n_dot_l", "n_dot_e", "n_dot_h", "e_dot_h", "tangential"):
                assert np.all(np.isfinite(getattr(dg, field))), (name, field, p)


def test_intensity_is_brdf_times_cos_theta_i_and_grazing_limits_are_finite():
    m = brdffit.model("blinn")
    p = PARAMS["blinn"]
    ti, pi, to, po = _random_geometry(jax.random.PRNGKey(1), (500,))
    g = Geometry.from_degrees(ti, pi, to, po)
    np.testing.assert_allclose(m.intensity(p, g), m.brdf(p, g) * g.n_dot_l, rtol=1e-12)
    # As N.E -> 0 the masking G cancels 1/(N.E): the intensity tends to a finite limit.
    near = [m.intensity(p, Geometry.from_degrees(60.0, 0.0, 90.0 - eps, 180.0)) for eps in (1e-3, 1e-6, 1e-9)]
    assert np.all(np.isfinite(near)) and abs(float(near[2]) - float(near[1])) < 1e-5 * abs(float(near[1]))


@pytest.mark.parametrize("name", ["phong", "blinn-phong", "lambert+gaussian"])
def test_a_lobe_that_is_zero_around_grazing_incidence_is_zero_there_not_nan(name):
    # theta_i = 90: without shadowing the brdf's 1/(N.L) is infinite; where the lobe itself is 0 (viewing away
    # from the mirror, shininess high) the brdf is kd/pi, the limit from every nearby direction
    m = brdffit.model(name)
    p = {k: jnp.asarray(v) for k, v in m.defaults.items()} | {"shininess": jnp.asarray(1e4), "c2": jnp.asarray(1e3),
                                                              "c3": jnp.asarray(1e-3)}
    p = {k: v for k, v in p.items() if k in m.param_names}
    geom = Geometry.from_degrees(np.array([90.0, 89.9]), np.zeros(2), np.array([0.0, 0.0]), np.zeros(2))
    value = np.asarray(m.brdf(p, geom))
    diffuse = float(p.get("kd", 0.0)) / np.pi
    assert value[0] == pytest.approx(diffuse, abs=1e-300) and value[1] == pytest.approx(diffuse, rel=1e-12)
    grads = jax.jacfwd(m.brdf)(p, geom)
    assert all(np.all(np.isfinite(g)) for g in grads.values()), grads
    grads = jax.grad(lambda q: m.brdf(q, geom)[0])(p)
    assert all(np.isfinite(float(g)) for g in grads.values()), grads


def test_jit_and_vmap_agree_with_eager():
    m = brdffit.model("torrance-sparrow")
    p = PARAMS["torrance-sparrow"]
    ang = _random_geometry(jax.random.PRNGKey(2), (4, 50))
    eager = m.brdf(p, Geometry.from_degrees(*ang))
    jitted = jax.jit(lambda p, *a: m.brdf(p, Geometry.from_degrees(*a)))(p, *ang)
    batched_params = {k: jnp.full((4,), v) for k, v in p.items()}
    vmapped = jax.vmap(lambda p, *a: m.brdf(p, Geometry.from_degrees(*a)))(batched_params, *ang)
    np.testing.assert_allclose(jitted, eager, rtol=1e-14)
    np.testing.assert_allclose(vmapped, eager, rtol=1e-14)


def test_float32_on_request_matches_float64():
    m = brdffit.model("blinn")
    ang = _random_geometry(jax.random.PRNGKey(3), (200,))
    g64 = Geometry.from_degrees(*ang)
    p32 = {k: jnp.float32(v) for k, v in PARAMS["blinn"].items()}
    out32 = m.brdf(p32, g64.astype(jnp.float32))
    assert out32.dtype == jnp.float32
    np.testing.assert_allclose(out32, m.brdf(PARAMS["blinn"], g64), rtol=2e-5)


def test_geometry_conventions():
    g = Geometry.from_degrees(30.0, 0.0, 30.0, 180.0)  # mirror direction: H = N
    assert float(g.n_dot_h) == pytest.approx(1.0, abs=1e-15)
    assert float(g.e_dot_h) == pytest.approx(math.cos(math.radians(30.0)), rel=1e-14)
    h = brdffit.half_vector(brdffit.direction(30.0, 0.0), brdffit.direction(60.0, 180.0))
    assert float(jnp.linalg.norm(h)) == pytest.approx(1.0, rel=1e-15)
    assert float(brdffit.direction(89.999, 0.0)[2]) == pytest.approx(math.sin(math.radians(0.001)), rel=1e-15)


def test_direction_components_to_the_last_digits():
    """cos and sin of the polar angle against mpmath at 50 digits, near 0, 90 and in between."""
    import mpmath

    mpmath.mp.dps = 50
    thetas = np.array([0.0, 1e-9, 1e-4, 0.5, 17.3, 45.0, 60.0, 89.5, 89.9999, 90.0])
    d = np.asarray(brdffit.direction(thetas, 0.0))
    for t, (x, _, z) in zip(thetas, d):
        rad = mpmath.mpf(t) * mpmath.pi / 180
        for got, want in ((x, mpmath.sin(rad)), (z, mpmath.cos(rad))):
            assert abs(got - float(want)) <= 2.3e-16 * abs(float(want)) + 1e-45, (t, got, want)


TWO_LOBES = "lambert+trowbridge-reitz+smith+fresnel+trowbridge-reitz+smith+fresnel"


def test_several_lobes_name_their_parameters_and_add_up():
    m = brdffit.model(TWO_LOBES)
    assert m.param_names == ("kd", "ks", "c3", "n", "ks_2", "c3_2", "n_2") and len(m.lobes) == 2
    assert m.components_form == TWO_LOBES and brdffit.model("ggx+trowbridge-reitz+smith+fresnel") == m
    p = dict(kd=0.3, ks=0.9, c3=0.05, n=1.5, ks_2=0.4, c3_2=0.4, n_2=2.5)
    g = Geometry.from_degrees(*_random_geometry(jax.random.PRNGKey(7), (300,)))
    one = brdffit.model("ggx")
    base = brdffit.model("trowbridge-reitz+smith+fresnel")
    want = one.brdf(p, g) + base.brdf(dict(ks=0.4, c3=0.4, n=2.5), g)
    np.testing.assert_allclose(m.brdf(p, g), want, rtol=1e-13)
    assert set(m.linear_basis(p, g)) == {"kd", "ks", "ks_2"}
    # a conductor lobe after a dielectric one: its own n_2, k_2
    mixed = brdffit.model("ggx+trowbridge-reitz+smith+fresnel-conductor")
    assert mixed.param_names[-3:] == ("c3_2", "n_2", "k_2") and mixed.bounds["n_2"][0] == 0.0


def test_ggx_by_hand_is_the_renderer_microfacet_brdf():
    """ks D3 G F / (N.L N.E) = (4 pi c3^2 ks) D_GGX G_Smith F / (4 N.L N.E): Walter et al. (2007), eq. 20."""
    ti, pi, to, po = 35.0, 0.0, 60.0, 160.0
    g = Geometry.from_degrees(ti, pi, to, po)
    a, n, ks = 0.3, 1.6, 0.7
    nl, ne, nh, c = (float(x) for x in (g.n_dot_l, g.n_dot_e, g.n_dot_h, g.e_dot_h))
    d_ggx = a * a / (math.pi * (nh * nh * (a * a - 1) + 1) ** 2)
    g1 = lambda x: 2 * x / (x + math.sqrt(x * x + a * a * (1 - x * x)))  # noqa: E731
    want = 4 * math.pi * a * a * ks * d_ggx * g1(nl) * g1(ne) * float(brdffit.fresnel(c, n)) / (4 * nl * ne)
    assert float(brdffit.model("ggx").brdf(dict(kd=0.0, ks=ks, c3=a, n=n), g)) == pytest.approx(want, rel=1e-13)


def test_anisotropic_lobe_follows_the_tangent_and_is_isotropic_when_equal():
    g = Geometry.from_degrees(*_random_geometry(jax.random.PRNGKey(8), (300,)))
    aniso = brdffit.model("trowbridge-reitz-aniso+smith+fresnel-conductor")
    iso = brdffit.model("ggx-conductor")
    p = dict(ks=1.0, n=0.27, k=2.78)
    np.testing.assert_allclose(aniso.brdf(dict(p, c3_u=0.3, c3_v=0.3), g), iso.brdf(dict(p, c3=0.3), g), rtol=1e-12)
    # in the plane of the tangent (phi = 0) it is the isotropic lobe of c3_u; across it (phi = 90) that of c3_v
    along = Geometry.from_degrees(30.0, 180.0, np.linspace(0, 80, 9), 0.0)
    across = Geometry.from_degrees(30.0, 270.0, np.linspace(0, 80, 9), 90.0)
    pa = dict(p, c3_u=0.1, c3_v=0.35)
    np.testing.assert_allclose(aniso.brdf(pa, along), iso.brdf(dict(p, c3=0.1), along), rtol=1e-12)
    np.testing.assert_allclose(aniso.brdf(pa, across), iso.brdf(dict(p, c3=0.35), across), rtol=1e-12)
    cosines_only = Geometry(g.n_dot_l, g.n_dot_e, g.n_dot_h, g.e_dot_h, g.l_dot_e)
    with pytest.raises(ValueError, match="x and y components"):
        aniso.brdf(dict(pa), cosines_only)


@pytest.mark.parametrize("name", ["ggx", "cook-torrance", "ggx-conductor", TWO_LOBES,
                                  "lambert+beckmann+smith-correlated+fresnel"])
def test_renderer_models_are_reciprocal(name):
    m = brdffit.model(name)
    p = {k: v for k, v in dict(kd=0.3, ks=0.8, c3=0.2, m=0.3, n=1.5, k=2.0, ks_2=0.3, c3_2=0.5, n_2=1.3).items()
         if k in m.param_names}
    ti, pi, to, po = _random_geometry(jax.random.PRNGKey(9), (200,))
    np.testing.assert_allclose(m.brdf(p, Geometry.from_degrees(ti, pi, to, po)),
                               m.brdf(p, Geometry.from_degrees(to, po, ti, pi)), rtol=1e-11)


def test_every_preset_and_renderer_preset_builds_an_equal_hashable_model():
    """Each name builds its model, equal to and hashing as another build of it (a model is a compile-time
    constant): a subclass that overrides a field's default must be a dataclass itself for its default to hold."""
    from brdffit._models._names import PRESETS
    from brdffit._models._presets import RENDERER_PRESETS

    for name in (*PRESETS, *RENDERER_PRESETS):
        a, b = brdffit.model(name), brdffit.model(name)
        assert a == b and hash(a) == hash(b), name
        assert a.param_names, name
