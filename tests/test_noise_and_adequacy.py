"""The default noise model, the literature's residuals, the adequacy verdict, the pgII reader's errors."""

import math

import numpy as np
import pytest

import brdffit
from brdffit import MeasurementError
from brdffit._fit._noise import estimate, estimate_one, floor_scale
from brdffit._fit._residuals import scales, solid_angle_weights


@pytest.mark.parametrize("a, b", [(1e-3, 0.05), (1e-2, 0.0), (1e-6, 0.1)])
def test_noise_model_recovers_a_known_floor_and_proportional_part(a, b):
    rng = np.random.default_rng(1)
    n = 20000
    f = 10 ** rng.uniform(-7, 1, n)  # eight decades, as a highlight over a dim diffuse part and the floor
    s = 1 / np.cos(np.radians(rng.uniform(0, 80, n)))
    r = rng.standard_normal(n) * np.sqrt((a * s) ** 2 + (b * f) ** 2)
    ea, eb = estimate_one(r, f, s)
    assert ea == pytest.approx(a, rel=0.05)
    assert eb == pytest.approx(b, abs=0.05 * b + 1e-3)


def test_exact_zeros_are_a_clamp_not_noise():
    """An instrument that subtracts its dark level and clamps at 0: 40 % of the readings exactly 0, most of them a
    diffuse plateau. Their residual -f is the clamp; the noise is estimated from the other readings."""
    rng = np.random.default_rng(2)
    n = 20000
    f = np.where(rng.random(n) < 0.5, 0.006 * (1 + 0.1 * rng.random(n)), 10 ** rng.uniform(-2.2, 1, n))
    s = np.ones(n)
    y = f + rng.standard_normal(n) * np.sqrt(1e-10 + (0.02 * f) ** 2)
    y[f < np.quantile(f, 0.4)] = 0.0
    noise = estimate(y, f, s, np.zeros(n, dtype=int), ("all",))
    assert noise.proportional[0] == pytest.approx(0.02, rel=0.1)
    assert noise.floor[0] < 3e-5  # true 1e-5
    assert estimate_one(y - f, f, s)[0] > 1e-3  # the clamp counted as noise: a floor hundreds of times too high


def _near_mirror(seed, pattern, c3, channels=None, dark_in="detector"):
    """Near-mirror data as an instrument with a dark level reports them: the level subtracted from each reading (in
    the detector's units, value x cos(theta_o), or in BRDF units) and the result clamped at 0, 40 % of the readings
    exactly 0 (a lobe a degree or two wide carries most of the signal)."""
    m = brdffit.synthesize("mgo", pattern=pattern, samples=2000, noise=0.02, seed=seed, channels=channels,
                           params={"c3": c3, "kd": 0.02, "n": 1.5})
    unit = m.cos_theta_o if dark_in == "detector" else np.ones(len(m))
    seen = m.value * unit
    return m.replace(value=np.maximum(seen - np.quantile(seen, 0.4), 0.0) / unit, sigma=None)


@pytest.mark.parametrize("seed, pattern, c3, channels, dark_in", [
    (1, "hemisphere", 0.02, None, "detector"), (6, "hemisphere", 0.03, None, "detector"),
    (2, "in-plane", 0.01, None, "brdf"), (3, "in-plane", 0.02, "rgb", "detector")])
def test_the_default_reproduces_a_near_mirror_peak_as_an_unweighted_fit_does(seed, pattern, c3, channels, dark_in):
    m = _near_mirror(seed, pattern, c3, channels, dark_in)
    default = brdffit.fit(m, "blinn", visual=False)
    unweighted = brdffit.fit(m, "blinn", residual="absolute", visual=False)
    assert default.unexplained <= 2 * unweighted.unexplained  # before: 2.5-6.7x on such data
    assert default.params["c3"] == pytest.approx(c3, rel=0.15)
    # n stays plausible, or the summary says it is not determined
    assert 1.2 < default.params["n"] < 2.0 or any(w.startswith("n is poorly determined") for w in default.warnings)


def test_noise_floor_scale_is_one_over_cos_theta_o_in_brdf_units():
    m = brdffit.Measurements([30, 30], [0, 0], [0, 89.9], [180, 180], [0.1, 0.1])
    np.testing.assert_allclose(floor_scale(m, "brdf"), [1.0, 1 / math.cos(math.radians(89.9))], rtol=1e-12)
    np.testing.assert_allclose(floor_scale(m, "intensity"), floor_scale(m, "brdf") * math.cos(math.radians(30)))


def test_literature_residuals_match_their_definitions():
    y = np.array([0.0, -0.01, 1.0, 20.0])
    c = np.cos(np.radians([0.0, 30.0, 60.0, 80.0]))
    d, eps = scales("e1", y, None, c)
    np.testing.assert_allclose((y - 0.5) / d, (y - 0.5) * c)  # E1 = (y - f) cos(theta_i)
    d, eps = scales("e2", y, None, c)
    np.testing.assert_allclose(np.log(0.5 + eps) - np.log(y + eps), np.log1p(0.5 * c) - np.log1p(y * c))
    d, eps = scales("log", y, None, c)
    assert np.all(y + eps > 0)  # zeros and negatives stay inside the logarithm's domain


def test_solid_angle_weights_for_a_scan_and_a_hemisphere():
    signed = np.r_[np.linspace(-80, 0, 9), np.linspace(1, 80, 80)]  # coarse then fine: the coarse ones weigh more
    n_scan = signed.size
    w = solid_angle_weights(brdffit.Measurements(np.full(n_scan, 30.0), np.zeros(n_scan), np.abs(signed),
                                                 np.where(signed >= 0, 180.0, 0.0), np.ones(n_scan)))
    assert w[:8].mean() == pytest.approx(10 * w[-40:].mean(), rel=0.05) and w.mean() == pytest.approx(1.0)
    rng = np.random.default_rng(0)
    n = 4000  # uniform over the hemisphere's solid angle, but twice as dense for phi in [0, 90): half the weight there
    mu = rng.uniform(0, 1, n)
    phi = np.where(rng.uniform(size=n) < 0.4, rng.uniform(0, 90, n), rng.uniform(0, 360, n))
    w = solid_angle_weights(brdffit.Measurements(np.full(n, 30.0), np.zeros(n), np.degrees(np.arccos(mu)), phi,
                                                 np.ones(n)))
    dense = phi < 90
    ratio = w[~dense].mean() / w[dense].mean()
    density_ratio = (0.4 / 90 + 0.6 / 360) / (0.6 / 360)
    assert ratio == pytest.approx(density_ratio, rel=0.25)


def _two_lobe(seed=0):
    """A sharp clear coat (c3 0.05) over a broad base lobe (c3 0.4), 2 % noise and a floor."""
    base = brdffit.synthesize("mgo", pattern="hemisphere", samples=3000, noise=0.0, floor=0.0, seed=seed,
                              params={"kd": 0.3, "ks": 0.5, "c3": 0.4, "n": 1.5}).replace(sigma=None)
    coat_model = brdffit.model("trowbridge-reitz+v-groove+fresnel")
    coat = np.asarray(coat_model.brdf({"ks": 0.8, "c3": 0.05, "n": 1.5}, base.geometry()))
    rng = np.random.default_rng(seed)
    y = base.brdf + coat
    y = y + rng.standard_normal(y.size) * np.sqrt((0.02 * y) ** 2 + 1e-4**2)
    return base.replace(value=y)


def test_a_two_lobe_material_fitted_with_one_lobe_is_not_described():
    r = brdffit.fit(_two_lobe(), "blinn")
    assert r.converged and r.adequate is False
    assert r.warnings[0].startswith("the model does not describe the data") and "second lobe" in r.warnings[0]


@pytest.mark.parametrize("seed", [0, 1])
def test_the_right_model_is_judged_adequate_and_recovers_its_parameters(seed):
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=2000, noise=0.03, floor=1e-3, seed=seed)
    r = brdffit.fit(m.replace(sigma=None), "blinn")  # without sigma: the noise model is estimated
    assert r.converged and r.adequate is True and r.noise.applied
    assert r.params["c3"] == pytest.approx(0.35, rel=0.03)
    assert r.noise.proportional[0] == pytest.approx(0.03, rel=0.2)


@pytest.mark.parametrize("text, needle", [
    ("#pgII [uA]\n#intheta\t30\n30 180 0.1\n30 x 0.2\n", "line 4, column 2 (phi): 'x' is not a number"),
    ("#pgII [uA]\n#intheta\t30\n30 180\n", "line 3: 2 cells"),
    ("#pgII [uA]\n30 180 0.1\n", "names no incidence"),
    ("#pgII [uA]\n#intheta\tabc\n30 180 0.1\n", "line 2: the incidence 'abc' is not a number"),
    ("#pgII [uA]\n#intheta\t30\n95 180 0.1\n", "line 3, column 1 (theta): 95 is outside"),
])
def test_malformed_pgii_is_rejected_with_its_line(tmp_path, text, needle):
    p = tmp_path / "x.txt"
    p.write_text(text)
    with pytest.raises(MeasurementError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        brdffit.load(p)
    assert p.read_text() == text  # never modified


def test_negative_and_zero_values_are_data(tmp_path):
    p = tmp_path / "m.csv"
    p.write_text("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,-0.001\n30,0,40,180,0\n30,0,50,180,0.2\n")
    m = brdffit.load(p)
    np.testing.assert_array_equal(m.brdf, [-0.001, 0.0, 0.2])


def test_a_purely_proportional_noise_keeps_its_proportional_part():
    """A floor far below the signal: the profile runs to rho -> infinity, where a^2 -> 0 and b = rho a stays
    finite. b comes from the profile's own a, not from the positive a that is reported (with it, b came out as
    rho x 1e-12 rms(f / s), wherever on the flat ridge rho ended: 3.6 times too high here, and
    above 1.3 times in 13 of 20 such seeds)."""
    rng = np.random.default_rng(0)
    n = 1500
    f = np.exp(rng.normal(0, 1.4, n))
    s = 1 / np.cos(np.radians(rng.uniform(0, 85, n)))
    ea, eb = estimate_one(np.sqrt((1e-9 * s) ** 2 + (1.3e-4 * f) ** 2) * rng.standard_normal(n), f, s)
    assert eb == pytest.approx(1.3e-4, rel=0.06)
    assert ea < 1e-6


@pytest.mark.parametrize("seed", range(6))
def test_the_noise_profile_reaches_the_optimum_of_a_fine_grid(seed):
    """The coarse grid and the golden-section search end at least as low as a brute-force 0.002-decade grid of
    rho = b / a over the whole range (its optimum is the likelihood's, to that resolution)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(50, 3000))
    f = np.exp(rng.normal(0, rng.uniform(0.5, 3), n))
    s = 1 / np.cos(np.radians(rng.uniform(0, 85, n)))
    a, b = 10 ** rng.uniform(-4, 0), 10 ** rng.uniform(-4, 0)
    r = rng.standard_normal(n) * np.sqrt((a * s) ** 2 + (b * f) ** 2)

    def nll(a, b):
        v = (a * s) ** 2 + (b * f) ** 2
        return float(np.sum(r * r / v + np.log(v)))

    q = np.max(f / s)
    rho = np.concatenate([[0.0], 10 ** np.arange(-4, 10, 0.002) / q])
    v = s[None] ** 2 + rho[:, None] ** 2 * f[None] ** 2
    a2 = np.mean(r[None] ** 2 / v, axis=1)
    best = int(np.argmin(n * np.log(a2) + np.sum(np.log(v), axis=1)))
    fine = nll(np.sqrt(a2[best]), rho[best] * np.sqrt(a2[best]))
    assert nll(*estimate_one(r, f, s)) <= fine + 1e-6 * abs(fine)


def _acryl_like(seed=4):
    """A near-mirror lacquer as a spectral goniometer (Cornell-like) reports it: 8 incidences (10-80 degrees), the
    views on a hemisphere grid 7.5 degrees apart (a lobe of c3 0.012 is narrower than the sampling), 31 wavelengths
    of a blue body, 2 % noise, and a dark level subtracted in the detector's units and clamped at 0 (about 40 % of
    the readings exactly 0)."""
    rng = np.random.default_rng(seed)
    rows = [(ti, to, po) for ti in range(10, 81, 10) for to in np.arange(3.75, 86, 7.5)
            for po in np.arange(0, 360, 15 if to < 45 else 10)]
    ti, to, po = (np.array(c, dtype=float) for c in zip(*rows))
    wavelengths = np.arange(400.0, 701.0, 10.0)
    kd = 0.004 + 0.12 * np.exp(-(((wavelengths - 450.0) / 45.0) ** 2))
    geom = brdffit.Geometry.from_degrees(ti, 0 * ti, to, po)
    blinn = brdffit.model("blinn")
    values, labels = [], []
    for w, k in zip(wavelengths, kd):
        f = np.asarray(blinn.brdf({"kd": k, "ks": 1.0, "c3": 0.012, "n": 1.5}, geom))
        values.append(f * (1 + 0.02 * rng.standard_normal(f.size)))
        labels.append(np.full(f.size, f"{w:g}"))
    value = np.concatenate(values)
    seen = value * np.tile(np.cos(np.radians(to)), len(wavelengths))
    dark = np.quantile(seen, 0.4)
    value = np.maximum(seen - dark, 0.0) / np.tile(np.cos(np.radians(to)), len(wavelengths))
    n = len(wavelengths)
    return brdffit.Measurements(np.tile(ti, n), np.zeros(ti.size * n), np.tile(to, n), np.tile(po, n), value,
                                channel=np.concatenate(labels))


def test_the_default_on_a_near_mirror_spectral_lacquer_explains_what_an_unweighted_fit_does_and_twice_the_same():
    m = _acryl_like()
    assert 0.3 < np.mean(m.value == 0) < 0.5
    default = brdffit.fit(m, "blinn", visual=False)
    unweighted = brdffit.fit(m, "blinn", residual="absolute", visual=False)
    assert default.converged, default.message
    assert default.unexplained <= 1.5 * unweighted.unexplained
    assert default.params["c3"] == pytest.approx(0.012, rel=0.15)
    again = brdffit.fit(m, "blinn", visual=False)  # the same file gives the same answer
    assert again.params == default.params and again.unexplained == default.unexplained
