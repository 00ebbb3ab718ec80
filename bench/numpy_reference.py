"""The blinn and blinn-phong models in plain NumPy: the peers' side of the benchmarks and cross-checks."""

import numpy as np


def cosines(theta_i, phi_i, theta_o, phi_o):
    ti, pi, to, po = (np.radians(a) for a in (theta_i, phi_i, theta_o, phi_o))
    light = np.stack([np.sin(ti) * np.cos(pi), np.sin(ti) * np.sin(pi), np.cos(ti)], -1)
    eye = np.stack([np.sin(to) * np.cos(po), np.sin(to) * np.sin(po), np.cos(to)], -1)
    h = light + eye
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    return light[:, 2], eye[:, 2], h[:, 2], np.sum(eye * h, -1)


def fresnel(c, n):
    g = np.sqrt(n * n + c * c - 1)
    return 0.5 * (g - c) ** 2 / (g + c) ** 2 * (1 + (c * (g + c) - 1) ** 2 / (c * (g - c) + 1) ** 2)


def schlick(c, n):
    f0 = ((n - 1) / (n + 1)) ** 2
    return f0 + (1 - f0) * (1 - c) ** 5


def blinn_brdf(params, cos, fresnel_term=fresnel):
    kd, ks, c3, n = params
    nl, ne, nh, eh = cos
    d = (c3 * c3 / (nh * nh * (c3 * c3 - 1) + 1)) ** 2
    g = np.minimum(1, np.minimum(2 * nh * ne / eh, 2 * nh * nl / eh))
    return kd / np.pi + ks * d * g * fresnel_term(eh, n) / (ne * nl)


def blinn_phong_brdf(params, cos):
    kd, ks, shininess = params
    nl, ne, nh, eh = cos
    return kd / np.pi + ks * nh**shininess / nl
