"""Mitsuba 3 as the independent reference: its BSDFs evaluated at brdffit's geometry (scalar_rgb, one
direction pair at a time), and measurements made from them."""

import numpy as np
import pytest

import brdffit


def mitsuba():
    mi = pytest.importorskip("mitsuba")
    mi.set_variant("scalar_rgb")
    return mi


def evaluate(bsdf, theta_i, phi_i, theta_o, phi_o) -> np.ndarray:
    """The BSDF f (1/sr), channel 0, at each direction pair (degrees). Mitsuba's eval returns f cos(theta_o)."""
    mi = mitsuba()
    ctx = mi.BSDFContext()
    si = mi.SurfaceInteraction3f()
    light = np.asarray(brdffit.direction(theta_i, phi_i)).reshape(-1, 3)
    eye = np.asarray(brdffit.direction(theta_o, phi_o)).reshape(-1, 3)
    out = np.empty(len(light))
    for j, (wi, wo) in enumerate(zip(light, eye)):
        si.wi = mi.Vector3f(*wi)
        out[j] = bsdf.eval(ctx, si, mi.Vector3f(*wo))[0] / wo[2]
    return out


def hemisphere(theta_i=(0.0, 20.0, 40.0, 60.0, 75.0), phi_i=(0.0,), theta_o_step=5.0, phi_o_step=15.0, max_theta=85.0):
    """A goniometer's grid: every (theta_i, phi_i) against theta_o in steps up to max_theta and phi_o all round."""
    rows = []
    for ti in theta_i:
        for pi in phi_i:
            for to in np.arange(theta_o_step / 2, max_theta + 1e-9, theta_o_step):
                for po in np.arange(0.0, 360.0, phi_o_step):
                    rows.append((ti, pi, to, po))
    return tuple(np.array(c) for c in zip(*rows))


def measurements(bsdf_dict: dict, angles, noise: float = 0.01, seed: int = 0) -> brdffit.Measurements:
    """Mitsuba's values with multiplicative Gaussian noise (relative sd ``noise``)."""
    mi = mitsuba()
    bsdf = mi.load_dict(bsdf_dict)
    value = evaluate(bsdf, *angles)
    value = value * (1 + noise * np.random.default_rng(seed).standard_normal(value.shape))
    return brdffit.Measurements(*angles, value, source="mitsuba " + bsdf_dict["type"])


def roughconductor(alpha=None, eta=1.5, k=0.0, scale=1.0, alpha_u=None, alpha_v=None) -> dict:
    d = {"type": "roughconductor", "distribution": "ggx", "eta": {"type": "spectrum", "value": eta},
         "k": {"type": "spectrum", "value": k}, "specular_reflectance": {"type": "spectrum", "value": scale}}
    if alpha_u is None:
        d["alpha"] = alpha
    else:
        d["alpha_u"], d["alpha_v"] = alpha_u, alpha_v
    return d


def normal_reflectance(n, k):
    return ((n - 1) ** 2 + k * k) / ((n + 1) ** 2 + k * k)


def percentile_error(a, b, q=95.0) -> float:
    return float(np.percentile(np.abs(a / b - 1), q))

