"""The readers of what instruments and databases write (brdffit._data._io; docs/conventions.md §4): Zemax ASCII
BSDF, RGL tensor files, ALTA .dat, pbrt-v2 .brdf, foreign CSV columns, convert, content sniffing, and malformed
copies of each. The real files come from ../shared/realdata (skipped, saying so, when it is absent)."""

import math
import struct
from pathlib import Path

import numpy as np
import pytest

import brdffit
from brdffit._cli import main
from brdffit._data._io._zemax import tis_of
from brdffit._models._energy import directional_albedo

REAL = Path(__file__).resolve().parents[2] / "shared" / "realdata"
ZEMAX, ALTA = REAL / "zemax_radiant_imaging_sphere.bsdf", REAL / "alta_cea_retro_3M_yellow.dat"
RGL = [REAL / "rgl_satin_rosaline_rgb.bsdf", REAL / "rgl_vch_golden_yellow_rgb.bsdf"]
GARNET = REAL / "cornell_garnet_red.astm"
real = pytest.mark.skipif(not REAL.is_dir(), reason=f"real measurements not found at {REAL}: real-file reader tests skipped")


def _radial_zero_values(path: Path) -> list[float]:
    """The first value after each TIS line: the radial-0 cell, read independently of the reader."""
    lines = path.read_text().splitlines()
    return [float(lines[i + 1].split()[0]) for i, ln in enumerate(lines) if ln.startswith("TIS")]


@real
def test_zemax_mirror_sample_holds_the_radial_zero_cell_and_nothing_lies_below_the_horizon():
    m = brdffit.load(ZEMAX)
    incidences = np.unique(m.theta_i)
    np.testing.assert_allclose(incidences, np.arange(15, 76, 5))
    for theta, value in zip(incidences, _radial_zero_values(ZEMAX)):
        at = m.at_incidence(theta)
        mirror = (np.abs(at.theta_o - theta) < 1e-9) & (np.abs(np.mod(at.phi_o, 360) - 180) < 1e-9)
        assert mirror.sum() == 1 and at.value[mirror][0] == value
    assert np.all(m.theta_o < 90) and np.all(m.value > 0)
    assert "not seen by the instrument" in m.metadata["reader_notes"]
    assert len(tis_of(m)) == 13


@real
def test_zemax_brdf_integrates_to_its_tis_in_the_specular_frame():
    # the midpoint rule over the file's own cells (solid angle in the specular frame) against its TIS lines:
    # the sense of azimuth decides it (docs/conventions.md §4: 0.129 against 0.135 at 15 degrees)
    m = brdffit.load(ZEMAX)
    tis = tis_of(m)
    for theta in (15.0, 45.0):
        at = m.at_incidence(theta)
        wo = np.asarray(brdffit.direction(at.theta_o, at.phi_o)).reshape(-1, 3)
        spec = np.array([-math.sin(math.radians(theta)), 0.0, math.cos(math.radians(theta))])
        rho = np.degrees(np.arccos(np.clip(wo @ spec, -1, 1)))
        # the radial grid 0,5,...,20,30,...80 and 19 azimuths mirrored (20 degree cells of solid angle)
        edges = np.array([0, 2.5, 7.5, 12.5, 17.5, 25, 35, 45, 55, 65, 75, 85])
        radial = np.array([0, 5, 10, 15, 20, 30, 40, 50, 60, 70, 80])
        k = np.argmin(np.abs(rho[:, None] - radial[None, :]), axis=1)
        band = 2 * math.pi * (np.cos(np.radians(edges[k])) - np.cos(np.radians(edges[k + 1])))
        per_band = np.bincount(k, minlength=radial.size)
        omega = band / np.maximum(per_band[k], 1)
        albedo = float(np.sum(at.value * wo[:, 2] * omega))
        assert albedo == pytest.approx(tis[theta], rel=0.2)


@real
@pytest.mark.slow
def test_zemax_fits_with_ggx_and_its_albedo_follows_the_tis():
    m = brdffit.load(ZEMAX)
    r = brdffit.fit(m, "ggx")
    assert r.converged, r.message
    tis = tis_of(m)
    for theta, value in tis.items():
        a = directional_albedo(brdffit.model("ggx"), r.params, theta)
        assert a == pytest.approx(value, rel=0.3), theta


def _write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


@real
def test_malformed_zemax_files_name_the_line(tmp_path):
    text = ZEMAX.read_text()
    lines = text.splitlines()
    cases = {
        "truncated.bsdf": ("\n".join(lines[:len(lines) // 2]), "ends before"),
        "count.bsdf": (text.replace("ScatterRadial 11", "ScatterRadial 12"), "values for ScatterRadial, expected 12"),
        "btdf.bsdf": (text.replace("ScatterType  BRDF", "ScatterType  BTDF"), "not transmission"),
        "number.bsdf": (text.replace("6.501E-02", "6.5O1E-02", 1), "is not a number"),
    }
    for name, (body, words) in cases.items():
        with pytest.raises(brdffit.MeasurementError, match=words) as err:
            brdffit.load(_write(tmp_path, name, body))
        assert name in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(brdffit.MeasurementError, match="line 19, column 2"):
        brdffit.load(_write(tmp_path, "nb.bsdf", text.replace("6.375E-02\t6.180E-02", "6.375E-02\tx", 1)))


@real
def test_alta_rows_below_the_horizon_are_samples_with_brdf_value_over_cos():
    m = brdffit.load(ALTA)
    rows = np.loadtxt(ALTA, comments="#")
    theta_v = np.hypot(rows[:, 1], rows[:, 2])
    keep = theta_v < math.pi / 2 - 1e-9
    assert len(m) == keep.sum() and (~keep).sum() > 0
    np.testing.assert_allclose(m.brdf, rows[keep, 3] / np.cos(theta_v[keep]), rtol=1e-12)
    np.testing.assert_allclose(np.unique(np.round(m.theta_i, 6)), [15, 30, 60])
    np.testing.assert_allclose(m.phi_o, np.degrees(np.arctan2(rows[keep, 2], rows[keep, 1])), atol=1e-9)


def test_alta_refuses_other_parametrisations_in_one_line(tmp_path):
    body = "#DIM 3 1\n#PARAM_IN RUSINKIEWICZ_TH_TD_PD\n#PARAM_OUT INV_STERADIAN\n0.1 0.2 0.3 1.0\n"
    with pytest.raises(brdffit.MeasurementError, match="RUSINKIEWICZ_TH_TD_PD: brdffit reads ALTA's"):
        brdffit.load(_write(tmp_path, "x.dat", body))
    with pytest.raises(brdffit.MeasurementError, match="line 4: 3 values"):
        brdffit.load(_write(tmp_path, "y.dat", body.replace("RUSINKIEWICZ_TH_TD_PD", "ISOTROPIC_TL_TV_PROJ_DPHI")
                            .replace("0.3 1.0", "0.3")))


@real
@pytest.mark.slow
def test_the_retro_reflector_is_judged_inadequate_because_its_lobe_is_not_where_the_model_puts_it():
    r = brdffit.fit(brdffit.load(ALTA), "blinn")
    assert r.adequate is False
    verdict = next(w for w in r.warnings if w.startswith("the model does not describe the data"))
    assert "back towards the source" in verdict and "not where the model puts it" in verdict


@real
@pytest.mark.parametrize("path", RGL, ids=lambda p: p.name)
def test_rgl_tensor_values_equal_mitsubas_measured_plugin(path):
    from mitsuba_reference import mitsuba

    mi = mitsuba()
    m = brdffit.load(path)
    assert set(m.channels) == {"R", "G", "B"}
    bsdf = mi.load_dict({"type": "measured", "filename": str(path)})
    ctx, si = mi.BSDFContext(), mi.SurfaceInteraction3f()
    idx = np.random.default_rng(0).choice(len(m), 1200, replace=False)
    light = np.asarray(brdffit.direction(m.theta_i[idx], m.phi_i[idx])).reshape(-1, 3)
    eye = np.asarray(brdffit.direction(m.theta_o[idx], m.phi_o[idx])).reshape(-1, 3)
    which = {"R": 0, "G": 1, "B": 2}
    ref = np.empty(idx.size)
    for j, (wi, wo) in enumerate(zip(light, eye)):
        si.wi = mi.Vector3f(*wi)
        ref[j] = bsdf.eval(ctx, si, mi.Vector3f(*wo))[which[m.channel[idx[j]]]] / wo[2]
    v = m.value[idx]
    big = v > 0.01 * m.value.max()
    rel = np.abs(v - ref) / np.abs(ref)
    assert big.sum() >= 20
    assert np.median(rel[big]) <= 0.02 and np.percentile(rel[big], 95) <= 0.05


@real
def test_malformed_tensor_files(tmp_path):
    raw = RGL[0].read_bytes()
    with pytest.raises(brdffit.MeasurementError, match="truncated"):
        brdffit.load(_write(tmp_path, "cut.bsdf", raw[:5000]))
    with pytest.raises(brdffit.MeasurementError, match="none of the formats"):
        brdffit.load(_write(tmp_path, "magic.bsdf", b"tensor_fiLE\x00" + raw[12:]))
    bad = bytearray(raw)
    struct.pack_into("<I", bad, 14, 200)  # more fields than the file holds
    with pytest.raises(brdffit.MeasurementError, match="field table ends early|truncated|no field"):
        brdffit.load(_write(tmp_path, "count.bsdf", bytes(bad)))


def _pbrt_text(m) -> str:
    """A pbrt-v2 .brdf written from a spectral file: wavelengths, then theta_i phi_i theta_o phi_o (radians) and values."""
    labels = list(m.channels)
    lines = ["# written by the test from an ASTM file", str(len(labels)), " ".join(labels)]
    first = m.of_channel(labels[0])
    values = np.stack([m.of_channel(c).brdf for c in labels], axis=1)
    for i in range(len(first)):
        angles = np.radians([first.theta_i[i], first.phi_i[i], first.theta_o[i], first.phi_o[i]])
        lines.append(" ".join(repr(float(x)) for x in angles) + " " + " ".join(repr(float(x)) for x in values[i]))
    return "\n".join(lines) + "\n"


@real
def test_pbrt_v2_brdf_loads_1439_geometries_by_31_wavelengths_equal_to_the_file(tmp_path):
    garnet = brdffit.load(GARNET)
    path = _write(tmp_path, "garnet.brdf", _pbrt_text(garnet))
    m = brdffit.load(path)
    assert len(m) == 1439 * 31 and len(m.channels) == 31
    for c in ("400", "550", "700"):
        np.testing.assert_array_equal(m.of_channel(c).brdf, garnet.of_channel(c).brdf)
    cut = path.read_text().rsplit(" ", 3)[0]
    with pytest.raises(brdffit.MeasurementError, match="whole records"):
        brdffit.load(_write(tmp_path, "cut.brdf", cut))


def test_a_foreign_csv_loads_with_columns_and_a_signed_angle_means_the_other_side(tmp_path):
    # another lab's white diffuser with a forward lobe: thetai signed (negative: the light on the phi = 180 side)
    rng = np.random.default_rng(1)
    thetar = np.arange(-80.0, 81.0, 2.5)
    rows = ["lambda,thetai,phi,thetar,phir,f_r11,f_r12,f_r22"]
    for t in thetar:
        ti = -40.0
        # the mirror of a light at (40, 180) is (40, 0): thetar = +40 at phir = 0
        lobe = 0.8 * math.exp(-((t - 40.0) / 8.0) ** 2)
        f = 0.9 / math.pi + lobe + 0.001 * rng.standard_normal()
        rows.append(f"0.55,{ti},0,{t},0,{f},0.01,0.3")
    path = _write(tmp_path, "lab.csv", "\n".join(rows) + "\n")
    mapping = "theta_i=thetai,phi_i=phi,theta_o=thetar,phi_o=phir,brdf=f_r11,channel=lambda*1000"
    m = brdffit.load(path, columns=mapping)
    assert set(m.channels) == {"550"} and np.all(m.theta_i == 40.0) and np.all(m.phi_i == 180.0)
    assert "f_r12" in m.metadata["reader_notes"]
    peak = int(np.argmax(m.brdf))
    assert m.theta_o[peak] == 40.0 and abs(np.mod(m.phi_o[peak] - m.phi_i[peak], 360) - 180) < 1e-9  # mirror side
    r = brdffit.fit(m, "blinn", check_energy=False)
    assert r.converged
    assert main(["convert", str(path), str(tmp_path / "out.csv"), "--columns", mapping]) == 0
    assert main(["fit", str(path), "--model", "blinn", "--columns", "theta_i=thetai", "--quiet"]) == 2


def test_convert_round_trips_every_value(tmp_path):
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=200, channels="rgb", seed=2)
    src = brdffit.save(m, tmp_path / "m.csv")
    assert main(["convert", str(src), str(tmp_path / "again.csv")]) == 0
    back = brdffit.load(tmp_path / "again.csv")
    for k in ("theta_i", "phi_i", "theta_o", "phi_o", "value", "sigma"):
        np.testing.assert_array_equal(getattr(back, k), getattr(m, k))
    assert list(back.channel) == list(m.channel) and back.metadata == m.metadata


@real
@pytest.mark.parametrize("path", [ZEMAX, ALTA, RGL[0]], ids=lambda p: p.name)
def test_convert_of_real_files_changes_no_value(path, tmp_path):
    m = brdffit.load(path)
    out = tmp_path / "x.csv"
    assert main(["convert", str(path), str(out)]) == 0
    back = brdffit.load(out)
    for k in ("theta_i", "phi_i", "theta_o", "phi_o", "value"):
        np.testing.assert_array_equal(getattr(back, k), getattr(m, k))


def test_a_file_no_reader_recognises_gets_one_line_and_exit_2(tmp_path, capsys):
    p = _write(tmp_path, "thing.bsdf", "hello world\n1 2 3\n")
    assert main(["fit", str(p), "--model", "blinn", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Zemax" in err and "RGL" in err and "ALTA" in err and "pbrt-v2" in err
