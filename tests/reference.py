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


def _d_ggx(nh, alpha):
    return alpha**2 / (mp.pi * ((nh**2) * (alpha**2 - 1) + 1) ** 2)


def gltf_brdf(nl, nv, nh, vh, p):
    """The glTF 2.0 BRDF (specification Appendix B, KHR_materials_ior and _specular) from the cosines."""
    nl, nv, nh, vh = (_m(x) for x in (nl, nv, nh, vh))
    q = {"metallic": 0.0, "ior": 1.5, "specular": 1.0, "specular_color": 1.0, **p}
    q.setdefault("specular_color_max", q["specular_color"])
    q = {k: _m(v) for k, v in q.items()}
    alpha = q["roughness"] ** 2
    a2 = alpha**2
    v = mp.mpf("0.5") / (nl * mp.sqrt(nv**2 * (1 - a2) + a2) + nv * mp.sqrt(nl**2 * (1 - a2) + a2))
    lobe = _d_ggx(nh, alpha) * v
    w = (1 - vh) ** 5
    base = q["base_color"]
    metal = (base + (1 - base) * w) * lobe
    f0_ior = ((q["ior"] - 1) / (q["ior"] + 1)) ** 2
    f0, f0_max = (min(f0_ior * q[k], mp.mpf(1)) for k in ("specular_color", "specular_color_max"))
    fr, fr_max = f0 + (1 - f0) * w, f0_max + (1 - f0_max) * w
    dielectric = (1 - q["specular"] * fr_max) * base / mp.pi + q["specular"] * fr * lobe
    return (1 - q["metallic"]) * dielectric + q["metallic"] * metal


def materialx_brdf(kind, nl, nv, nh, vh, p):
    """MaterialX pbrlib's layer(dielectric_bsdf, oren_nayar_diffuse_bsdf) or add(conductor_bsdf, ...) from the
    cosines (the GLSL reference's formulas)."""
    from brdffit._models._renderers._materialx import _ALBEDO_FIT

    nl, nv, nh, vh = (_m(x) for x in (nl, nv, nh, vh))
    q = {k: _m(v) for k, v in {"weight": 1.0, "tint": 1.0, "base_color": 0.0, **p}.items()}
    alpha = q["alpha"]
    if kind == "dielectric":
        f0 = ((q["ior"] - 1) / (q["ior"] + 1)) ** 2
        f = fresnel(vh, q["ior"]) * q["tint"]
    else:
        f0 = fresnel_conductor(1.0, q["n"], q["k"])
        f = fresnel_conductor(vh, q["n"], q["k"])
    basis = [1, nv, alpha, nv * alpha, nv**2, alpha**2, nv**2 * alpha, nv * alpha**2, nv**2 * alpha**2]
    r = [mp.fsum(_m(c) * b for c, b in zip(_ALBEDO_FIT[:, j], basis)) for j in range(4)]
    a, b = (min(max(r[i] / r[i + 2], mp.mpf(0)), mp.mpf(1)) for i in (0, 1))
    comp = 1 + (f0 + (1 - f0) / 21) * (1 - (a + b)) / (a + b)
    a2 = alpha**2
    g2 = 2 * nl * nv / (mp.sqrt(a2 + (1 - a2) * nl**2) * nv + mp.sqrt(a2 + (1 - a2) * nv**2) * nl)
    top = q["weight"] * _d_ggx(nh, alpha) * f * g2 * comp / (4 * nl * nv)
    base = q["base_color"] / mp.pi
    return top + base if kind == "conductor" else top + (1 - q["weight"] * (f0 * a + b) * comp) * base


def openpbr_brdf(nl, nv, nh, vh, p):
    """OpenPBR's base and specular (MaterialX open_pbr_surface: no coat, fuzz, thin film, transmission) from the
    cosines."""
    q = {"base_weight": 1.0, "base_metalness": 0.0, "specular_weight": 1.0, "specular_color": 1.0,
         "specular_ior": 1.5, **p}
    q = {k: _m(v) for k, v in q.items()}
    ior = q["specular_ior"]
    f0 = min(max(q["specular_weight"] * ((ior - 1) / (ior + 1)) ** 2, mp.mpf(0)), mp.mpf("0.99999"))
    eta = (1 + mp.sign(ior - 1) * mp.sqrt(f0)) / (1 - mp.sign(ior - 1) * mp.sqrt(f0))
    alpha = q["specular_roughness"] ** 2
    base = q["base_weight"] * q["base_color"]
    dielectric = materialx_brdf("dielectric", nl, nv, nh, vh, {"base_color": base, "tint": q["specular_color"],
                                                              "alpha": alpha, "ior": eta})
    # the metal: F82-tint Fresnel (mx_fresnel_hoffman_schlick), energy-compensated like the conductor
    mu82 = mp.mpf(1) / 7
    a = (base + (1 - base) * (1 - mu82) ** 5) * (1 - q["specular_color"]) / (mu82 * (1 - mu82) ** 6)
    x = _m(vh)
    f = base + (1 - base) * (1 - x) ** 5 - a * x * (1 - x) ** 6
    unit = materialx_brdf("conductor", nl, nv, nh, vh, {"alpha": alpha, "n": 0.0, "k": 1.0})  # F = 1, F0 = 1
    nv_m = _m(nv)
    basis = [1, nv_m, alpha, nv_m * alpha, nv_m**2, alpha**2, nv_m**2 * alpha, nv_m * alpha**2, nv_m**2 * alpha**2]
    from brdffit._models._renderers._materialx import _ALBEDO_FIT

    r = [mp.fsum(_m(c) * b for c, b in zip(_ALBEDO_FIT[:, j], basis)) for j in range(4)]
    e_ss = sum(min(max(r[i] / r[i + 2], mp.mpf(0)), mp.mpf(1)) for i in (0, 1))
    comp_unit, comp = 1 + (1 - e_ss) / e_ss, 1 + (base + (1 - base) / 21) * (1 - e_ss) / e_ss
    metal = q["specular_weight"] * unit / comp_unit * comp * f
    return (1 - q["base_metalness"]) * dielectric + q["base_metalness"] * metal


def minnaert_factor(cos_l, cos_e, k_m):
    product = _m(cos_l) * _m(cos_e)
    if product == 0:
        return mp.mpf(1) if _m(k_m) == 1 else mp.mpf(0)
    return product ** (_m(k_m) - 1)


def smooth_coat_factor(cos_i, cos_o, n):
    """(1 - F_i)(1 - F_o) / (n^2 (1 - F_dr,int)), F_dr,int = 0.6681 + 0.7099/n - 1.4399/n^2 + 0.0636 n."""
    n_ = _m(n)
    inside = mp.mpf("0.6681") + mp.mpf("0.7099") / n_ - mp.mpf("1.4399") / n_**2 + mp.mpf("0.0636") * n_
    return (1 - fresnel(cos_i, n)) * (1 - fresnel(cos_o, n)) / (n_**2 * (1 - inside))


def d_charlie(cos_h, r):
    """(2 + 1/r) sin^(1/r) / (2 pi) (Estevez & Kulla 2017, eq. 2)."""
    s2 = 1 - _m(cos_h) ** 2
    r = _m(r)
    return (2 + 1 / r) * (s2 ** (1 / (2 * r)) if s2 > 0 else mp.mpf(0)) / (2 * mp.pi)


def sheen_visibility(cos_l, cos_e):
    cos_l, cos_e = _m(cos_l), _m(cos_e)
    return 1 / (4 * (cos_l + cos_e - cos_l * cos_e))


def _fujii_albedo(mu, r):
    """E_FON(mu) as the EON paper writes it (Portsmouth, Kutz & Hill 2025, listing 1), uncancelled: at 50 digits
    the subtractions cost nothing. At mu = 0 the term sin/mu (1 - sin^3) is its limit 0."""
    mu, r = _m(mu), _m(r)
    a = 1 / (1 + (mp.mpf(1) / 2 - 2 / (3 * mp.pi)) * r)
    si = mp.sqrt(1 - mu * mu)
    tail = (si / mu) * (1 - si**3) if mu != 0 else mp.mpf(0)
    g = si * (mp.acos(mu) - si * mu) + mp.mpf(2) / 3 * (tail - si)
    return a + r * a * g / mp.pi


def eon_factor(mu_i, mu_o, l_dot_e, kd, r):
    """f_EON / (kd/pi) (the paper's listing 1, exact albedos); the multiple-scattering lobe is 0 at r = 0 (its
    limit: both factors 1 - E vanish as r, their quotient by 1 - E_avg as r)."""
    mu_i, mu_o, l_dot_e, kd, r = (_m(x) for x in (mu_i, mu_o, l_dot_e, kd, r))
    c1, c2 = mp.mpf(1) / 2 - 2 / (3 * mp.pi), mp.mpf(2) / 3 - 28 / (15 * mp.pi)
    s = l_dot_e - mu_i * mu_o
    t = max(mu_i, mu_o)
    s_over_t = (s / t if t > 0 else mp.mpf(0)) if s > 0 else s
    a = 1 / (1 + c1 * r)
    single = a * (1 + r * s_over_t)
    if r == 0:
        return single
    avg = a * (1 + c2 * r)
    ms_ratio = kd * avg / (1 - kd * (1 - avg))
    return single + ms_ratio * (1 - _fujii_albedo(mu_i, r)) * (1 - _fujii_albedo(mu_o, r)) / (1 - avg)


def burley_factor(cos_l, cos_e, cos_d, r):
    """Burley's f_diff + f_retro (Mitsuba 3 principledhelpers.h)."""
    f_l, f_e = (1 - _m(cos_l)) ** 5, (1 - _m(cos_e)) ** 5
    retro = 2 * _m(r) * _m(cos_d) ** 2
    return (1 - f_l / 2) * (1 - f_e / 2) + retro * (f_l + f_e + f_l * f_e * (retro - 1))
