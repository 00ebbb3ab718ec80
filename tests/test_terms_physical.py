"""The renderer-side terms of docs/conventions.md section 2 (Beckmann, anisotropic GGX, Smith, conductor
Fresnel): 50-digit mpmath references at the extremes, identities with the classic terms, finite gradients."""

import itertools
import math

import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from test_terms import COS_EXTREMES, DTYPES, _check_against

import brdffit


@pytest.mark.parametrize("dtype", DTYPES)
def test_d_beckmann_against_mpmath_at_extremes(dtype):
    ms = [1e-3, 0.05, 0.3, 1.0, 5.0]
    _check_against(brdffit.d_beckmann, ref.d_beckmann, itertools.product(COS_EXTREMES, ms), dtype)


def test_d_beckmann_is_pi_m_squared_times_the_normalized_distribution():
    cos = np.linspace(0.05, 1.0, 40)
    for m in (0.1, 0.4):
        tan_sq = (1 - cos**2) / cos**2
        normalized = np.exp(-tan_sq / m**2) / (math.pi * m**2 * cos**4)
        np.testing.assert_allclose(brdffit.d_beckmann(cos, m), math.pi * m**2 * normalized, rtol=1e-12)
    # the normalized distribution integrates to 1 over projected solid angle: int D cos sin dtheta dphi = 1
    t = (np.arange(20000) + 0.5) * (0.5 * math.pi / 20000)
    for m in (0.1, 0.4):
        d = np.asarray(brdffit.d_beckmann(np.cos(t), m)) / (math.pi * m**2)
        assert np.sum(d * np.cos(t) * np.sin(t)) * 2 * math.pi * (0.5 * math.pi / 20000) == pytest.approx(1.0, rel=1e-6)


def _aniso(hx, hy, hz, u, v):
    return brdffit.d_trowbridge_reitz_aniso(jnp.stack([hx, hy, hz], -1), u, v)


_aniso.__name__ = "d_trowbridge_reitz_aniso"


@pytest.mark.parametrize("dtype", DTYPES)
def test_d_trowbridge_reitz_aniso_against_mpmath(dtype):
    pts = []
    for theta, phi, u, v in itertools.product([0.0, 1e-6, 10.0, 45.0, 89.9, 90.0], [0.0, 30.0, 90.0],
                                              [1e-3, 0.1, 1.0], [0.05, 0.35, 1.0]):
        h = np.asarray(brdffit.direction(theta, phi))
        pts.append((h[0], h[1], h[2], u, v))
    _check_against(_aniso, lambda hx, hy, hz, u, v: ref.d_trowbridge_reitz_aniso(hx, hy, hz, u, v), pts, dtype)


def test_d_trowbridge_reitz_aniso_is_d3_when_isotropic_and_follows_the_tangent():
    h = brdffit.direction(np.linspace(0, 89, 30)[:, None], np.array([0.0, 37.0, 90.0]))
    for c3 in (0.05, 0.35, 0.9):
        np.testing.assert_allclose(brdffit.d_trowbridge_reitz_aniso(h, c3, c3), brdffit.d_trowbridge_reitz(h[..., 2], c3),
                                   rtol=1e-12)
    along_u, along_v = brdffit.direction(20.0, 0.0), brdffit.direction(20.0, 90.0)
    # along the tangent the lobe is as wide as c3_u: rougher direction -> larger D off the peak
    assert float(brdffit.d_trowbridge_reitz_aniso(along_u, 0.4, 0.1)) == pytest.approx(
        float(brdffit.d_trowbridge_reitz(along_u[2], 0.4)), rel=1e-12)
    assert float(brdffit.d_trowbridge_reitz_aniso(along_v, 0.4, 0.1)) == pytest.approx(
        float(brdffit.d_trowbridge_reitz(along_v[2], 0.1)), rel=1e-12)


SMITH_COS = [1.0, np.nextafter(1.0, 0.0), 1 - 1e-9, 0.9, 0.5, 0.1, 1e-4, 1e-9, 0.0]


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("distribution", ["trowbridge-reitz", "beckmann"])
@pytest.mark.parametrize("correlated", [False, True])
def test_g_smith_against_mpmath(dtype, distribution, correlated):
    fn = brdffit.g_smith_correlated if correlated else brdffit.g_smith

    def ours(nl, ne, alpha):
        return fn(nl, ne, alpha, distribution=distribution)

    ours.__name__ = f"{fn.__name__}[{distribution}]"
    pts = list(itertools.product(SMITH_COS, [1.0, 0.5, 1e-4, 0.0], [1e-4, 0.05, 0.3, 1.0]))
    _check_against(ours, lambda nl, ne, a: ref.g_smith(nl, ne, a, distribution, correlated), pts, dtype)


def test_smith_identities():
    c = np.linspace(0.0, 1.0, 201)
    for distribution in ("trowbridge-reitz", "beckmann"):
        sep = np.asarray(brdffit.g_smith(c[:, None], c, 0.3, distribution=distribution))
        cor = np.asarray(brdffit.g_smith_correlated(c[:, None], c, 0.3, distribution=distribution))
        assert np.all(cor >= sep - 1e-15) and np.all((0 <= sep) & (cor <= 1))
        np.testing.assert_allclose(sep, sep.T, rtol=0, atol=1e-15)  # symmetric in L and E
        np.testing.assert_array_equal(sep[0], 0.0)  # grazing light: fully shadowed
        assert sep[-1, -1] == 1.0  # normal incidence and view: no shadowing
        # alpha -> 0: a mirror-smooth surface shadows nothing short of grazing
        np.testing.assert_allclose(brdffit.g_smith(c[1:], c[1:], 1e-8, distribution=distribution), 1.0, atol=1e-6)
    # GGX G1 in closed form (Walter et al. 2007, eq. 34)
    g1 = 2 * c[1:] / (c[1:] + np.sqrt(c[1:] ** 2 + 0.09 * (1 - c[1:] ** 2)))
    np.testing.assert_allclose(brdffit.g_smith(c[1:], 1.0, 0.3), g1, rtol=1e-13)


def test_smith_g1_walter_approximation_for_beckmann_is_within_its_stated_error():
    # Mitsuba 3 evaluates Beckmann's G1 by Walter et al.'s rational fit: brdffit's exact Lambda agrees within 0.5 %.
    c = np.linspace(0.01, 1.0, 500)
    m = 0.3
    a = c / (m * np.sqrt(1 - np.minimum(c, 1 - 1e-16) ** 2))
    walter = np.where(a >= 1.6, 1.0, (3.535 * a + 2.181 * a * a) / (1 + 2.276 * a + 2.577 * a * a))
    exact = np.asarray(brdffit.g_smith(c, 1.0, m, distribution="beckmann"))
    assert np.max(np.abs(exact / walter - 1)) < 5e-3


@pytest.mark.parametrize("dtype", DTYPES)
def test_fresnel_conductor_against_mpmath_at_extremes(dtype):
    cs = [0.0, 1e-9, 0.3, 1 - 1e-9, 1.0]
    ns = [0.05, 0.27, 1.0, 1.5, 200.0]
    ks = [0.0, 1e-9, 2.78, 1e3]
    _check_against(brdffit.fresnel_conductor, ref.fresnel_conductor, itertools.product(cs, ns, ks), dtype)


def test_fresnel_conductor_limits():
    c = np.linspace(0.0, 1.0, 101)
    for n in (1.0001, 1.5, 200.0):  # k = 0 is the dielectric
        np.testing.assert_allclose(brdffit.fresnel_conductor(c, n, 0.0), brdffit.fresnel(c, n), rtol=3e-12, atol=1e-300)
    np.testing.assert_array_equal(brdffit.fresnel_conductor(0.0, np.array([0.27, 0.96, 2.0]), np.array([2.78, 6.69, 0.0])), 1.0)
    n, k = 0.27, 2.78  # gold, 600 nm
    assert float(brdffit.fresnel_conductor(1.0, n, k)) == pytest.approx(((n - 1)**2 + k * k) / ((n + 1) ** 2 + k * k), rel=1e-13)
    assert float(brdffit.fresnel_conductor(1.0, 0.96, 6.69)) == pytest.approx(0.921, abs=5e-4)  # aluminium: F0 ~ 0.92
    # k large: a perfect mirror at every angle
    assert np.all(np.asarray(brdffit.fresnel_conductor(c, 1.0, 1e4)) > 1 - 1e-3)
