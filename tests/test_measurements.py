"""Measurement files: strict validation with file/line/column messages, round trips, synthesis."""

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import brdffit
from brdffit import MeasurementError

ROOT = Path(__file__).resolve().parents[1]
GOOD = "# material: test\n# units: 1/sr\ntheta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,0.5\n30,0,40,180,0.25\n"


def _write(tmp_path, text, name="m.csv", binary=False):
    p = tmp_path / name
    p.write_bytes(text if binary else text.encode("utf-8"))
    return p


def test_good_csv_with_bom_comments_metadata(tmp_path):
    p = _write(tmp_path, "\ufeff" + GOOD.replace("30,0,40", "# a comment\n30,0,40"))
    m = brdffit.load(p)
    assert len(m) == 2 and m.quantity == "brdf"
    assert dict(m.metadata) == {"material": "test", "units": "1/sr"}
    np.testing.assert_array_equal(m.brdf, [0.5, 0.25])
    np.testing.assert_allclose(m.intensity, m.brdf * np.cos(np.radians(30.0)), rtol=1e-15)


@pytest.mark.parametrize("text,line,needle", [
    ("", None, "empty file"),
    ("# only a comment\n", None, "empty file"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n", None, "no data rows"),
    ("theta_i,phi_i,theta_o,brdf\n30,0,30,0.5\n", 1, "missing column(s) phi_o"),
    ("theta_i,phi_i,theta_o,phi_o,brdf,theta_i\n", 1, "column 6: duplicate column 'theta_i'"),
    ("theta_i,phi_i,theta_o,phi_o,brdf,colour\n", 1, "column 6: unknown column 'colour'"),
    ("theta_i,phi_i,theta_o,phi_o,brdf,intensity\n", 1, "both of 'brdf' and 'intensity'"),
    ("theta_i,phi_i,theta_o,phi_o\n", 1, "neither of 'brdf' and 'intensity'"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,abc\n", 2, "column 5 (brdf): 'abc' is not a number"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,nan\n", 2, "column 5 (brdf): 'nan' is not a finite number"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,-inf\n", 2, "is not a finite number"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n#c\n30,0,30,180,-x\n", 3, "column 5 (brdf): '-x' is not a number"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n90,0,30,180,0.1\n", 2, "column 1 (theta_i): 90 is outside [0, 90)"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,-1,180,0.1\n", 2, "column 3 (theta_o): -1 is outside [0, 90)"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,400,30,180,0.1\n", 2, "column 2 (phi_i): 400 is outside [-360, 360]"),
    ("theta_i,phi_i,theta_o,phi_o,brdf,sigma\n30,0,30,180,0.1,0\n", 2, "column 6 (sigma): 0 must be > 0"),
    ("theta_i;phi_i;theta_o;phi_o;brdf\n30;0;30;180;0.1\n", 1, "semicolon-separated"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,0,5\n", 2, "decimal commas"),
    ('theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,"0,5"\n', 2, "uses a decimal comma; write '0.5'"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180\n", 2, "4 cells, the header has 5"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,\n", 2, "empty cell"),
    ("theta_i,phi_i,theta_o,phi_o,brdf\n30,0,30,180,1_0\n", 2, "'1_0' is not a number"),
])
def test_malformed_csv_is_rejected_with_file_line_and_column(tmp_path, text, line, needle):
    p = _write(tmp_path, text)
    with pytest.raises(MeasurementError) as err:
        brdffit.load(p)
    msg = str(err.value)
    assert "\n" not in msg and str(p) in msg and needle in msg
    if line is not None:
        assert f"line {line}" in msg


def test_binary_garbage_and_bad_utf8_are_rejected(tmp_path):
    with pytest.raises(MeasurementError, match="binary data"):
        brdffit.load(_write(tmp_path, b"\x89PNG\r\n\x1a\n\x00\x00", binary=True))
    with pytest.raises(MeasurementError, match=r"line 2: not UTF-8"):
        brdffit.load(_write(tmp_path, b"theta_i,phi_i,theta_o,phi_o,brdf\n\xff\xfe,0,0,0,1\n", binary=True))
    with pytest.raises(MeasurementError, match="unknown extension '.txt'"):
        brdffit.load(_write(tmp_path, GOOD, name="m.txt"))
    with pytest.raises(MeasurementError, match="no such file"):
        brdffit.load(tmp_path / "missing.csv")


def test_warnings_for_repeated_geometries(tmp_path):
    p = _write(tmp_path, GOOD + "30,0,30,180,0.51\n")
    with pytest.warns(brdffit.MeasurementWarning, match="1 samples repeat"):
        m = brdffit.load(p)
    assert len(m) == 3


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400)
       | st.text(alphabet="theta_iphosbrdf,0123456789.-e#:;\n\r \"nai", max_size=300).map(str.encode))
def test_arbitrary_bytes_raise_only_measurement_error(tmp_path, data):
    for suffix in (".csv", ".astm", ".binary"):
        p = tmp_path / f"fuzz{suffix}"
        p.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", brdffit.MeasurementWarning)
            try:
                m = brdffit.load(p)
            except MeasurementError as err:
                assert "\n" not in str(err)
            else:
                assert len(m) > 0 and np.all(np.isfinite(m.value)) and np.all(m.value >= 0)


def _sample(**kw):
    return brdffit.synthesize("mgo", pattern="hemisphere", samples=60, seed=11, **kw)


@pytest.mark.parametrize("kw", [{}, {"quantity": "intensity"}, {"channels": True}])
def test_csv_round_trip_loses_nothing(tmp_path, kw):
    m = _sample(**kw)
    back = brdffit.load(brdffit.save(m, tmp_path / "r.csv"))
    for k in ("theta_i", "phi_i", "theta_o", "phi_o", "value", "sigma"):
        np.testing.assert_array_equal(getattr(back, k), getattr(m, k))
    assert back.quantity == m.quantity and dict(back.metadata) == dict(m.metadata)
    if m.channel is not None:
        assert list(back.channel) == list(m.channel)


def test_astm_round_trip(tmp_path):
    m = _sample(channels=True).replace(sigma=None)
    p = brdffit.save(m, tmp_path / "r.astm")
    assert "VARS theta_i,phi_i,theta_s,phi_s,R,G,B" in p.read_text()
    back = brdffit.load(p)
    np.testing.assert_array_equal(back.value, m.value)
    for k in ("theta_i", "phi_i", "theta_o", "phi_o"):  # through radians and back: within an ulp or two
        np.testing.assert_allclose(getattr(back, k), getattr(m, k), rtol=0, atol=1e-12)
    assert back.channels == ("R", "G", "B") and back.metadata["material"] == "mgo"
    with pytest.warns(brdffit.MeasurementWarning, match="cannot hold sigma"):
        brdffit.save(_sample(), tmp_path / "s.astm")


def test_astm_truncated_is_rejected(tmp_path):
    text = "SOURCE test\nNUM_POINTS 3\nVARS theta_i,phi_i,theta_s,phi_s,BRDF\n0.5,0,0.5,3.14,0.2\n0.5,0,0.6,3.14,0.1\n"
    with pytest.raises(MeasurementError, match="NUM_POINTS says 3 but the file has 2 rows"):
        brdffit.load(_write(tmp_path, text, name="t.astm"))


def _merl_file(tmp_path, rng):
    from brdffit._data._io._merl import DIMS

    n = int(np.prod(DIMS))
    tables = rng.random((3, n)) * 10
    tables[:, rng.random(n) < 0.1] = -1.0
    p = tmp_path / "x.binary"
    p.write_bytes(np.array(DIMS, "<i4").tobytes() + tables.astype("<f8").tobytes())
    return p


def test_merl_round_trip_is_byte_exact_and_scaled(tmp_path):
    p = _merl_file(tmp_path, np.random.default_rng(0))
    m = brdffit.load(p)
    assert m.channels == ("R", "G", "B")
    raw = np.frombuffer(p.read_bytes(), "<f8", offset=12).reshape(3, -1)
    back = brdffit.save(m, tmp_path / "y.binary")
    rewritten = np.frombuffer(back.read_bytes(), "<f8", offset=12).reshape(3, -1)
    covered = rewritten[0] >= 0
    np.testing.assert_allclose(rewritten[:, covered], raw[:, covered], rtol=3e-16)
    again = brdffit.load(back)
    np.testing.assert_array_equal(again.value, m.value)
    np.testing.assert_array_equal(again.theta_o, m.theta_o)
    np.testing.assert_allclose(np.sort(m.of_channel("G").value), np.sort(raw[1][covered] * 1.15 / 1500), rtol=1e-15)
    sub = brdffit.load(p, max_samples=500, seed=3)
    assert len(sub) == 1500 and np.array_equal(sub.value, brdffit.load(p, max_samples=500, seed=3).value)


def test_merl_wrong_dims_and_truncation_are_rejected(tmp_path):
    p = _merl_file(tmp_path, np.random.default_rng(1))
    data = p.read_bytes()
    (tmp_path / "t.binary").write_bytes(data[:-8])
    with pytest.raises(MeasurementError, match="truncated"):
        brdffit.load(tmp_path / "t.binary")
    (tmp_path / "d.binary").write_bytes(np.array([90, 90, 90], "<i4").tobytes() + data[12:])
    with pytest.raises(MeasurementError, match=r"dimensions \(90, 90, 90\)"):
        brdffit.load(tmp_path / "d.binary")


def test_selections_and_immutability():
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=1)
    assert len(m) == 4 * 171
    assert set(m.incidence_angles) == {10.0, 30.0, 50.0, 70.0}
    at70 = m.at_incidence(70.0)
    assert len(at70) == 171 and np.all(at70.theta_i == 70.0)
    assert len(m.in_plane()) == len(m)
    assert np.all((m.within(45.0).theta_o <= 45) & (m.within(45.0).theta_i <= 45))
    with pytest.raises(ValueError):
        m.value[0] = 1.0
    assert sorted(set(at70.signed_theta_o)) == list(np.arange(-85.0, 86.0))
    h = brdffit.synthesize("mgo", pattern="hemisphere", samples=300, seed=1)
    assert len(h.in_plane()) < 30


def test_synthesis_is_reproducible_and_noise_is_as_documented():
    a = brdffit.synthesize("aluminium", pattern="hemisphere", samples=4000, noise=0.05, floor=1e-4, seed=7)
    b = brdffit.synthesize("aluminium", pattern="hemisphere", samples=4000, noise=0.05, floor=1e-4, seed=7)
    np.testing.assert_array_equal(a.value, b.value)
    exact = brdffit.synthesize("aluminium", pattern="hemisphere", samples=4000, noise=0.0, floor=0.0, seed=7)
    np.testing.assert_array_equal(exact.theta_i, a.theta_i)
    z = (a.value - exact.value) / a.sigma
    assert abs(z.mean()) < 0.05 and abs(z.std() - 1.0) < 0.05  # standardized residuals ~ N(0, 1)
    np.testing.assert_allclose(a.sigma, np.sqrt((0.05 * exact.value) ** 2 + 1e-8), rtol=1e-9)
    assert a.metadata["true_c3"] == "0.35" and a.metadata["true_n"] == "200"
    # stratified: each of 10 bins of cos(theta_i) holds 10 % of the samples exactly
    u = (1 - np.cos(np.radians(a.theta_i))) / (1 - np.cos(np.radians(85.0)))
    np.testing.assert_array_equal(np.histogram(u, bins=10, range=(0, 1))[0], 400)


def test_shipped_data_regenerate_bit_for_bit(tmp_path):
    subprocess.run([sys.executable, str(ROOT / "data_synthetic" / "generate.py"), str(tmp_path)], check=True)
    shipped = sorted(p.name for p in (ROOT / "data_synthetic").glob("*.csv"))
    assert shipped == sorted(p.name for p in tmp_path.glob("*.csv")) and len(shipped) >= 5
    for name in shipped:
        assert (tmp_path / name).read_bytes() == (ROOT / "data_synthetic" / name).read_bytes(), name


def test_cli_synth_and_bad_input(tmp_path):
    from brdffit._cli import main

    assert main(["synth", "glass", "-o", str(tmp_path / "g.csv"), "--seed", "2"]) == 0
    assert brdffit.load(tmp_path / "g.csv").metadata["true_n"] == "1.5"
    assert main(["synth", "unobtainium", "-o", str(tmp_path / "u.csv")]) == 2
    assert not (tmp_path / "u.csv").exists()


def test_a_copy_with_another_sigma_checks_it_and_keeps_what_the_directions_give():
    m = brdffit.synthesize("mgo", pattern="in-plane", seed=0)
    calls = []

    def count(x):
        calls.append(1)
        return np.asarray(x.theta_o) * 2

    first = m.by_direction(count)
    copy = m.replace(sigma=np.full(len(m), 0.1))
    assert copy.by_direction(count) is first and len(calls) == 1  # kept: the directions are the same
    assert m.sigma is not copy.sigma and np.all(copy.sigma == 0.1)
    moved = m.replace(theta_o=np.asarray(m.theta_o) * 0.5)
    assert moved.by_direction(count) is not first and len(calls) == 2  # other directions: computed again
    bad = np.full(len(m), 0.1)
    bad[3] = -1.0
    with pytest.raises(brdffit.MeasurementError, match=r"sample 3: sigma is not a positive number"):
        m.replace(sigma=bad)
    with pytest.raises(brdffit.MeasurementError, match="sigma has 2 entries"):
        m.replace(sigma=[1.0, 2.0])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(*[st.sampled_from([0.0, -0.0, 1.5, 2.0, 30.0, 89.99, 1e-300]) for _ in range(4)]),
                min_size=1, max_size=40))
def test_unique_rows_is_numpy_s_unique_over_rows(rows):
    """The directions' distinct rows and each sample's index, by one lexsort: numpy's np.unique(axis=0) exactly
    (repeated rows, signed zeros, tiny values)."""
    from brdffit._data._measurements import unique_rows

    a = np.asarray(rows, dtype=float)
    distinct, inverse = unique_rows(a)
    want, want_inverse = np.unique(a, axis=0, return_inverse=True)
    np.testing.assert_array_equal(distinct, want)
    np.testing.assert_array_equal(inverse, want_inverse.reshape(-1))
    np.testing.assert_array_equal(distinct[inverse], a)
