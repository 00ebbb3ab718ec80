"""colour-science's tables kept between processes, and brdffit's colour arithmetic on them, against colour-science."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from brdffit._data import _colour_tables as tables

colour = pytest.importorskip("colour")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    """A fresh cache directory, the in-process tables forgotten before and after."""
    monkeypatch.setattr(tables, "_folder", lambda: tmp_path / tables.FOLDER)
    tables.constants.cache_clear()
    tables.xyz_weights.cache_clear()
    yield tmp_path / tables.FOLDER
    tables.constants.cache_clear()
    tables.xyz_weights.cache_clear()


def test_kept_tables_are_colour_sciences_own_and_read_back_exactly(cache_dir):
    wavelengths = tuple(float(w) for w in range(400, 701, 10))
    first = tables.xyz_weights(wavelengths)
    const = tables.constants()
    assert len(list(cache_dir.glob("*.json"))) == 2
    np.testing.assert_array_equal(const["bt2020_xyz_to_rgb"], colour.RGB_COLOURSPACES["ITU-R BT.2020"].matrix_XYZ_to_RGB)
    tables.constants.cache_clear()
    tables.xyz_weights.cache_clear()
    np.testing.assert_array_equal(tables.xyz_weights(wavelengths), first)  # from the file, bit for bit
    np.testing.assert_array_equal(tables.constants()["pq"], const["pq"])
    # a perfect white reflects Y = 1 under D65
    assert first.sum(axis=0)[1] == pytest.approx(1.0, rel=1e-6)


def test_the_packaged_constants_are_colour_sciences_own_and_a_cold_run_reads_them(cache_dir, monkeypatch):
    """The constants shipped with brdffit are the named colour-science's, bit for bit; with that version installed an
    empty cache is filled from them without importing colour-science, with another it asks colour-science."""
    stored = json.loads(tables.PACKAGED.read_text())
    own = tables._constants_from_colour()
    if stored["colour-science"] == tables._colour_version():
        assert set(stored["tables"]) == set(own)
        for name, value in own.items():
            np.testing.assert_array_equal(np.asarray(stored["tables"][name]), np.asarray(value, dtype=float), name)
    calls = []
    monkeypatch.setattr(tables, "_constants_from_colour", lambda: calls.append(1) or own)
    tables.constants()
    assert calls == ([] if stored["colour-science"] == tables._colour_version() else [1])
    tables.constants.cache_clear()
    monkeypatch.setattr(tables, "_colour_version", lambda: "0.0.0")  # another colour-science: asked, not the file
    for path in cache_dir.glob("*.json"):
        path.unlink()
    tables.constants()
    assert calls[-1:] == [1]


def test_an_unreadable_table_is_asked_of_colour_science_again(cache_dir):
    tables.constants()
    (path,) = cache_dir.glob("*.json")
    path.write_text("{not json")
    tables.constants.cache_clear()
    assert tables.constants()["ictcp_rgb_to_lms"].shape == (3, 3)
    assert json.loads(path.read_text())["what"] == "constants"


def test_ictcp_and_delta_e_equal_colour_sciences_from_black_to_the_pq_peak():
    rng = np.random.default_rng(3)
    xyz = np.concatenate([rng.uniform(0, 1, (200, 3)) * 10 ** rng.uniform(-4, 4, (200, 1)),
                          [[0.0, 0.0, 0.0], [9500.0, 10000.0, 10890.0], [1e-9, 2e-9, 1e-9]]])
    rgb = colour.XYZ_to_RGB(xyz, colour.RGB_COLOURSPACES["ITU-R BT.2020"])
    expected = colour.RGB_to_ICtCp(np.maximum(rgb, 0.0), L_p=tables.PEAK)
    got = tables.xyz_ictcp(xyz)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-13)  # Ct, Cp cancel: 1e-13 is 1e-10 JND
    other = expected[::-1]
    np.testing.assert_allclose(tables.delta_e_itp(got, other), colour.delta_E(expected, other, method="ITP"),
                               rtol=1e-12, atol=1e-12)
    from colour.utilities import domain_range_scale

    with domain_range_scale("ignore"):
        pq = colour.models.eotf_inverse_ST2084(xyz[:, 1], L_p=tables.PEAK)
    np.testing.assert_allclose(tables.pq_encode(xyz[:, 1]), pq, rtol=1e-12, atol=1e-15)


def test_srgb_encoding_equals_colour_sciences():
    x = np.concatenate([np.linspace(-0.1, 1.2, 301), [0.0031308, 0.0031307]])
    np.testing.assert_allclose(tables.srgb_encode(x), colour.cctf_encoding(np.clip(x, 0, 1), function="sRGB"),
                               rtol=1e-13, atol=1e-15)


def test_the_jax_arithmetic_equals_numpy_and_has_finite_gradients_at_black():
    rng = np.random.default_rng(5)
    xyz = rng.uniform(0, 300, (50, 3))
    got = np.asarray(tables.xyz_ictcp(jnp.asarray(xyz), xp=jnp))  # float64: the suite runs in JAX's x64 mode
    np.testing.assert_allclose(got, tables.xyz_ictcp(xyz), rtol=1e-12, atol=1e-13)  # XLA's pow, not libm's
    grad = jax.grad(lambda y: tables.pq_encode(y, xp=jnp).sum())(jnp.array([0.0, 1e-30, 100.0]))
    assert np.all(np.isfinite(np.asarray(grad))) and float(grad[2]) > 0


def test_a_warm_fit_and_its_visual_verdict_import_neither_colour_science_nor_matplotlib(tmp_path):
    """The tables in the cache, a later process judges colour without colour-science (2 s of import)."""
    data = ROOT / "data_synthetic" / "mgo_blinn_hemisphere.csv"
    script = (
        "import sys\n"
        "import jax\n"
        f"jax.config.update('jax_compilation_cache_dir', {str(tmp_path)!r})\n"
        "import brdffit\n"
        f"m = brdffit.load({str(data)!r})\n"
        "import numpy as np\n"
        "from brdffit._data._colour import to_linear_srgb\n"
        "to_linear_srgb(np.ones(31) * 0.5, tuple(str(w) for w in range(400, 710, 10)))\n"
        "r = brdffit.fit(m, 'blinn')\n"
        "assert r.visual is not None\n"
        "print(sorted(k for k in ('colour', 'matplotlib') if k in sys.modules))\n")
    run = lambda: subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert "colour" in run()  # cold: the tables are asked of colour-science and kept
    assert run().strip().splitlines()[-1] == "[]"
