"""The terms of docs/conventions.md section 2: seed values, identities, mpmath accuracy at the extremes."""

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import brdffit

COS_EXTREMES = [1.0, np.nextafter(1.0, 0.0), 1 - 1e-12, 1 - 1e-6, 0.999, 0.9, 0.5, 0.1, 1e-5, 0.0]
TOL = {jnp.float64: 1e-12, jnp.float32: 1e-5}
REPRESENTABLE = {jnp.float64: 1e-300, jnp.float32: 1e-30}


def _check_against(fn, reffn, points, dtype):
    """Relative error against mpmath at the dtype-rounded inputs, plus finite gradients (one compiled gradient
    per call: tracing grad afresh at every point was most of the quick loop's time)."""
    gradient = None
    for args in points:
        args = tuple(np.asarray(a, dtype=dtype) for a in args)
        want = reffn(*args)
        got = fn(*(jnp.asarray(a) for a in args))
        assert got.dtype == dtype
        if abs(want) > REPRESENTABLE[dtype]:
            rel = abs((float(got) - want) / want)
            assert rel <= TOL[dtype], (fn.__name__, args, float(got), float(want))
        else:
            assert abs(float(got)) <= 10 * REPRESENTABLE[dtype]
        gradient = gradient or jax.jit(jax.grad(fn, argnums=tuple(range(len(args)))))
        grads = gradient(*(jnp.asarray(a) for a in args))
        assert all(np.isfinite(np.asarray(g)) for g in grads), (fn.__name__, args, grads)


DTYPES = [jnp.float64, jnp.float32]


@pytest.mark.parametrize("dtype", DTYPES)
def test_fresnel_against_mpmath_at_extremes(dtype):
    cs = [0.0, 1e-9, 1e-5, 0.01, 0.3, 0.5, 0.9, 1 - 1e-9, 1.0]
    ns = [1.0, 1 + 1e-9, 1 + 1e-6, 1.0001, 1.5, 1.8, 200.0, 1e6]
    _check_against(brdffit.fresnel, ref.fresnel, itertools.product(cs, ns), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_schlick_against_mpmath(dtype):
    cs = [0.0, 1e-5, 0.5, 1.0]
    ns = [1.0, 1 + 1e-9, 1.5, 200.0, 1e6]
    _check_against(brdffit.schlick, ref.schlick, itertools.product(cs, ns), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_d_gaussian_against_mpmath_at_extremes(dtype):
    c2s = [1e-6, 0.1, 3.428, 50.0, 1e4]
    _check_against(brdffit.d_gaussian, ref.d_gaussian, itertools.product(COS_EXTREMES, c2s), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_d_trowbridge_reitz_against_mpmath_at_extremes(dtype):
    c3s = [1e-6, 1e-3, 0.05, 0.35, 0.9, 1.0]
    _check_against(brdffit.d_trowbridge_reitz, ref.d_trowbridge_reitz, itertools.product(COS_EXTREMES, c3s), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_d_phong_against_mpmath_at_extremes(dtype):
    shininess = [0.0, 1.0, 23.27, 1000.0, 1e5]
    _check_against(brdffit.d_phong, ref.d_phong, itertools.product(COS_EXTREMES, shininess), dtype)


@pytest.mark.parametrize("dtype", DTYPES)
def test_g_v_groove_against_mpmath(dtype):
    pts = []
    for tl, te, pe in itertools.product([0.0, 30.0, 70.0, 89.999], [0.0, 45.0, 85.0, 89.999], [0.0, 90.0, 180.0]):
        g = brdffit.Geometry.from_degrees(tl, 0.0, te, pe)
        pts.append((g.n_dot_l, g.n_dot_e, g.n_dot_h, g.e_dot_h))
    _check_against(brdffit.g_v_groove, ref.g_v_groove, pts, dtype)


def test_seed_fresnel_values():
    ns = jnp.array([1.0001, 1.5, 1.8, 200.0, 1e6])
    np.testing.assert_array_equal(brdffit.fresnel(0.0, ns), 1.0)  # grazing: exactly 1 for every n > 1
    assert float(brdffit.fresnel(1.0, 1.5)) == pytest.approx(0.04, abs=1e-12)
    assert float(brdffit.fresnel(1.0, 200.0)) == pytest.approx(0.980, abs=5e-4)
    angles = np.linspace(0.0, 84.79, 8480)
    assert np.all(brdffit.fresnel(np.cos(np.deg2rad(angles)), 200.0) > 0.9)
    assert float(brdffit.fresnel(math.cos(math.radians(84.81)), 200.0)) < 0.9  # crosses 0.9 at 84.8 degrees
    # Nearer grazing the n = 200 curve dips to 0.50 at 89.71 degrees, then returns to 1.
    fine = np.linspace(89.0, 90.0, 100001)
    f = np.asarray(brdffit.fresnel(np.cos(np.deg2rad(fine)), 200.0))
    assert f.min() == pytest.approx(0.50, abs=5e-3)
    assert fine[f.argmin()] == pytest.approx(89.71, abs=0.01)


def test_schlick_is_exact_at_the_ends_and_its_error_is_as_documented():
    for n in (1.5, 1.8, 200.0):
        assert float(brdffit.schlick(1.0, n)) == pytest.approx(float(brdffit.fresnel(1.0, n)), rel=1e-12)
        assert float(brdffit.schlick(0.0, n)) == 1.0
    c = np.linspace(0, 1, 100001)
    for n, worst, at_deg in ((1.5, 0.0357, 85.0), (1.8, 0.0345, 85.4), (200.0, 0.4996, 89.71)):
        err = np.asarray(brdffit.schlick(c, n) - brdffit.fresnel(c, n))
        assert np.max(np.abs(err)) == pytest.approx(worst, abs=2e-4)
        assert math.degrees(math.acos(c[np.abs(err).argmax()])) == pytest.approx(at_deg, abs=0.05)



def test_d3_is_pi_c3_squared_times_normalized_ggx():
    cos = np.linspace(0.01, 1.0, 50)
    for alpha in (0.05, 0.35, 0.8):
        tan_sq = (1 - cos**2) / cos**2
        d_ggx = alpha**2 / (math.pi * cos**4 * (alpha**2 + tan_sq) ** 2)
        np.testing.assert_allclose(brdffit.d_trowbridge_reitz(cos, alpha), math.pi * alpha**2 * d_ggx, rtol=1e-12)


def test_blinn_half_maximum_matching():
    c3 = 0.35
    cos_sq = (1 - math.sqrt(2) * c3**2) / (1 - c3**2)
    beta = math.acos(math.sqrt(cos_sq))
    shininess, c2 = -math.log(2) / math.log(math.cos(beta)), math.sqrt(math.log(2)) / beta
    assert math.degrees(beta) == pytest.approx(13.91, abs=0.005)
    assert c2 == pytest.approx(3.428, abs=5e-4) and shininess == pytest.approx(23.27, abs=5e-3)
    cb = math.cos(beta)
    for value in (brdffit.d_phong(cb, shininess), brdffit.d_gaussian(cb, c2), brdffit.d_trowbridge_reitz(cb, c3)):
        assert float(value) == pytest.approx(0.5, rel=1e-12)
    for d in (brdffit.d_phong(1.0, shininess), brdffit.d_gaussian(1.0, c2), brdffit.d_trowbridge_reitz(1.0, c3)):
        assert float(d) == 1.0  # peak-normalized


def test_c2_large_is_shiny():
    cos = math.cos(math.radians(10))
    assert float(brdffit.d_gaussian(cos, 20.0)) < float(brdffit.d_gaussian(cos, 2.0))


def test_gradient_at_specular_peak_is_the_one_sided_limit():
    # d/d(N.H) exp(-alpha^2 c2^2) -> 2 c2^2 as N.H -> 1 (alpha^2 ~ 2 (1 - N.H)).
    assert float(jax.grad(brdffit.d_gaussian)(1.0, 3.0)) == pytest.approx(18.0, rel=1e-12)
    # D3 = c3^4/(c^2 c3^2 + 1 - c^2)^2 -> dD3/dc at 1 = 4 (1 - c3^2) / c3^2
    c3 = 0.35
    assert float(jax.grad(brdffit.d_trowbridge_reitz)(1.0, c3)) == pytest.approx(4 * (1 - c3**2) / c3**2, rel=1e-12)


TERMS = [
    (brdffit.fresnel, (0.5, 1.8)),
    (brdffit.schlick, (0.5, 1.8)),
    (brdffit.d_gaussian, (0.9, 3.0)),
    (brdffit.d_trowbridge_reitz, (0.9, 0.35)),
    (brdffit.d_phong, (0.9, 20.0)),
    (brdffit.g_v_groove, (0.5, 0.6, 0.9, 0.8)),
    (brdffit.d_beckmann, (0.9, 0.3)),
    (brdffit.fresnel_conductor, (0.5, 0.27, 2.78)),
    (brdffit.g_smith, (0.5, 0.7, 0.3)),
    (brdffit.g_smith_correlated, (0.5, 0.7, 0.3)),
]


@pytest.mark.parametrize("fn,args", TERMS, ids=lambda x: getattr(x, "__name__", ""))
def test_broadcasting_jit_vmap_and_nan_propagation(fn, args):
    scalar = float(fn(*args))
    # broadcasting: first argument (3, 1), second (4,) -> (3, 4)
    a0 = jnp.full((3, 1), args[0])
    a1 = jnp.full((4,), args[1])
    out = fn(a0, a1, *args[2:])
    assert out.shape == (3, 4)
    np.testing.assert_allclose(out, scalar, rtol=1e-14)
    np.testing.assert_allclose(jax.jit(fn)(*args), scalar, rtol=1e-14)
    vm = jax.vmap(fn, in_axes=(0,) + (None,) * (len(args) - 1))(jnp.full((5,), args[0]), *args[1:])
    np.testing.assert_allclose(vm, scalar, rtol=1e-14)
    # NaN in, NaN out (never a silent number), in the first argument and in the last
    assert np.isnan(float(fn(jnp.nan, *args[1:])))
    assert np.isnan(float(fn(*args[:-1], jnp.nan)))
