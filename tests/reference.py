"""50-digit mpmath references for the terms, evaluated at the exact binary inputs."""

import mpmath as mp

mp.mp.dps = 50


def _m(x):
    return mp.mpf(float(x))


def fresnel(c, n):
    c, n = _m(c), _m(n)
    g_sq = n * n + c * c - 1
    if g_sq <= 0:
        return mp.mpf(1)
    g = mp.sqrt(g_sq)
    return (g - c) ** 2 / (2 * (g + c) ** 2) * (1 + (c * (g + c) - 1) ** 2 / (c * (g - c) + 1) ** 2)


def schlick(c, n):
    c, n = _m(c), _m(n)
    f0 = ((n - 1) / (n + 1)) ** 2
    return f0 + (1 - f0) * (1 - c) ** 5


def d_gaussian(cos, c2):
    return mp.exp(-((mp.acos(_m(cos)) * _m(c2)) ** 2))


def d_trowbridge_reitz(cos, c3):
    cos, c3 = _m(cos), _m(c3)
    return (c3**2 / (cos**2 * (c3**2 - 1) + 1)) ** 2


def d_phong(cos, s):
    cos, s = _m(cos), _m(s)
    if cos == 0:
        return mp.mpf(1) if s == 0 else mp.mpf(0)
    return cos**s


def g_v_groove(nl, ne, nh, eh):
    nl, ne, nh, eh = map(_m, (nl, ne, nh, eh))
    return min(mp.mpf(1), 2 * nh * ne / eh, 2 * nh * nl / eh)
