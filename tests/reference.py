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


def d_beckmann(cos, m):
    cos, m = _m(cos), _m(m)
    if cos == 0:
        return mp.mpf(0)
    return mp.exp(-(1 - cos**2) / (cos**2 * m**2)) / cos**4


def d_trowbridge_reitz_aniso(hx, hy, hz, u, v):
    hx, hy, hz, u, v = map(_m, (hx, hy, hz, u, v))
    return 1 / ((hx / u) ** 2 + (hy / v) ** 2 + hz**2) ** 2


def smith_lambda(cos, alpha, distribution):
    cos, alpha = _m(cos), _m(alpha)
    if cos == 1:
        return mp.mpf(0)
    if cos == 0:
        return mp.inf
    tan = mp.sqrt(1 - cos**2) / cos
    if distribution == "trowbridge-reitz":
        return (-1 + mp.sqrt(1 + (alpha * tan) ** 2)) / 2
    a = 1 / (alpha * tan)
    return (mp.erf(a) - 1) / 2 + mp.exp(-(a**2)) / (2 * a * mp.sqrt(mp.pi))


def g_smith(nl, ne, alpha, distribution, correlated=False):
    ll, le = smith_lambda(nl, alpha, distribution), smith_lambda(ne, alpha, distribution)
    if correlated:
        return mp.mpf(0) if mp.isinf(ll) or mp.isinf(le) else 1 / (1 + ll + le)
    g1 = [mp.mpf(0) if mp.isinf(x) else 1 / (1 + x) for x in (ll, le)]
    return g1[0] * g1[1]


def fresnel_conductor(c, n, k):
    c, eta = _m(c), mp.mpc(_m(n), _m(k))
    if c == 0:
        return mp.mpf(1)
    u = mp.sqrt(eta**2 - (1 - c**2))
    rs = (c - u) / (c + u)
    rp = (eta**2 * c - u) / (eta**2 * c + u)
    return (abs(rs) ** 2 + abs(rp) ** 2) / 2
