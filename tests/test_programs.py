"""Compiled programs kept between processes (brdffit._programs): a warm process runs the stored program
without tracing, the key separates what must not share a program, and a broken file is replaced."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from brdffit import _programs as programs
from brdffit._programs import FOLDER, Program, stable_text

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    """Programs kept in a fresh folder for one test (JAX's own cache directory left alone)."""
    monkeypatch.setattr(programs, "_directory", lambda: tmp_path / FOLDER)
    return tmp_path


def _scaled(k, x):
    return {"a": x["a"] * k, "b": jnp.sum(x["b"]) + k}


SCALED = Program(_scaled, lambda k, x: {"a": 0, "b": 0}, name="tests.scaled")


def test_a_program_is_written_once_and_its_result_equals_the_plain_jit(cache_dir):
    x = {"a": np.arange(4.0), "b": np.ones((2, 3))}
    out = SCALED(2.0, x)
    files = list((cache_dir / FOLDER).glob("*.jaxexport"))
    assert len(files) == 1
    np.testing.assert_array_equal(out["a"], np.arange(4.0) * 2)
    assert float(out["b"]) == 8.0
    again = SCALED(2.0, {"a": np.arange(4.0) + 1, "b": np.ones((2, 3))})  # same shapes: the same program
    np.testing.assert_array_equal(again["a"], (np.arange(4.0) + 1) * 2)
    assert len(list((cache_dir / FOLDER).glob("*.jaxexport"))) == 1


def test_an_unreadable_program_file_is_replaced(cache_dir):
    x = {"a": np.arange(3.0), "b": np.ones(2)}
    SCALED(5.0, x)
    (path,) = (cache_dir / FOLDER).glob("*.jaxexport")
    path.write_bytes(b"not a program")
    fresh = Program(_scaled, SCALED._structure, name="tests.scaled")  # a new process: nothing loaded yet
    out = fresh(5.0, x)
    np.testing.assert_array_equal(out["a"], np.arange(3.0) * 5)
    assert path.read_bytes() != b"not a program"


def test_a_structure_that_does_not_match_the_result_is_an_error(cache_dir):
    wrong = Program(_scaled, lambda k, x: {"a": 0}, name="tests.wrong")
    with pytest.raises(TypeError, match="structure"):
        wrong(1.0, {"a": np.zeros(2), "b": np.zeros(2)})


def _kernels(k, x):
    """Several loops, hence several XLA kernels (and memory maps) per executable; ``k`` makes each static value
    its own executable."""
    for i in range(4):
        x = jax.lax.while_loop(lambda c: c[0] < 3, lambda c: (c[0] + 1, jnp.tanh(c[1] * k + i) + jnp.sum(c[1])),
                               (0, x))[1]
    return x


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="counts Linux memory maps")
def test_a_program_keeps_a_bounded_number_of_executables_alive(monkeypatch):
    """jax.jit keeps every executable; each holds memory maps, and a process that reached vm.max_map_count
    crashed inside XLA (brdffit._programs). Past LIVE executables, the maps stop growing."""
    def maps():
        return len(Path("/proc/self/maps").read_text().splitlines())

    monkeypatch.setattr(programs, "LIVE", 4)
    chain = Program(_kernels, lambda k, x: 0, name="tests.kernels")
    x = np.linspace(0.0, 1.0, 350).reshape(50, 7)
    base = maps()
    for k in range(4):
        chain(float(k), x)
    kept = maps() - base
    assert kept > 40  # enough maps per executable to tell bounded from growing
    for k in range(4, 16):
        want = x
        for i in range(4):
            for _ in range(3):
                want = np.tanh(want * k + i) + want.sum()
        np.testing.assert_allclose(chain(float(k), x), want, rtol=1e-12)
    assert len(chain._live) == 4
    assert maps() - base < 1.5 * kept  # unbounded, it would be about 4 x kept


def test_the_switch_turns_programs_off(monkeypatch):
    root = jax.config.jax_compilation_cache_dir  # the suite's (tests/conftest.py) when JAX was imported after it
    monkeypatch.setenv("BRDFFIT_PROGRAMS", "1")
    assert programs._directory() == (Path(root) / FOLDER if root else None)
    monkeypatch.setenv("BRDFFIT_PROGRAMS", "0")
    assert programs._directory() is None


def test_the_key_changes_with_the_static_value_shapes_dtypes_and_structure():
    def key(k, x):
        leaves, tree = jax.tree_util.tree_flatten((x,))
        return SCALED.key(k, tree, [np.asarray(v) for v in leaves])

    base = {"a": np.zeros(4), "b": np.zeros((2, 3))}
    keys = {key(2.0, base), key(3.0, base), key(2.0, {**base, "a": np.zeros(5)}),
            key(2.0, {**base, "a": np.zeros(4, np.float32)}), key(2.0, {"a": np.zeros(4), "c": np.zeros((2, 3))})}
    assert len(keys) == 5
    assert key(2.0, base) == key(2.0, {"a": np.ones(4), "b": np.ones((2, 3))})  # values do not matter


def test_stable_text_names_every_field_and_tells_configurations_apart():
    import dataclasses

    from brdffit._data._synth import synthesize
    from brdffit._fit._objective import _make_spec, channels_of
    from brdffit._models._names import model

    m = synthesize("aluminium", model="blinn", pattern="in-plane", samples=200, seed=0)
    spec = _make_spec(model("blinn"), "absolute", "brdf", {}, {}, 200, 1e-10, 3, channels_of([m]))
    other = dataclasses.replace(spec, refine=4)
    assert stable_text(spec) != stable_text(other)  # a field at its default is named, so a change of it shows
    assert "refine=3" in stable_text(spec) and "GaussNewton" in stable_text(spec)


@pytest.mark.slow
def test_a_warm_process_fits_without_tracing_the_solver(tmp_path):
    """The second process replaces the solver's Python function by one that raises: it still fits, with the same
    numbers as the first process, so the stored program ran and nothing was traced; nor were optimistix and
    equinox imported (0.25 and 0.13 s of a warm run's start-up), which only tracing needs."""
    script = textwrap.dedent(f"""
        import json, sys
        import jax
        jax.config.update("jax_compilation_cache_dir", {str(tmp_path)!r})
        import brdffit
        from brdffit._fit import _solve
        if sys.argv[1] == "warm":
            def refuse(*a, **k):
                raise AssertionError("traced in a warm process")
            _solve._solve_one = refuse
            _solve._continue_one = refuse
        r = brdffit.fit(brdffit.load({str(DATA / "aluminium_blinn_in-plane.csv")!r}), "blinn")
        assert r.energy is not None  # made when read, as the command line reads it
        if sys.argv[1] == "warm":
            assert not {{"optimistix", "lineax", "equinox"}} & set(sys.modules)
        print(json.dumps({{k: v for k, v in r.params.items()}}))
    """)
    env = dict(os.environ, BRDFFIT_PROGRAMS="1")
    runs = [subprocess.run([sys.executable, "-c", script, mode], capture_output=True, text=True, env=env)
            for mode in ("cold", "warm")]
    for run in runs:
        assert run.returncode == 0, run.stderr[-2000:]
    cold, warm = (json.loads(run.stdout.strip().splitlines()[-1]) for run in runs)
    assert cold == warm
    assert len(list((tmp_path / FOLDER).glob("*.jaxexport"))) >= 2  # the solve and the energy check


def test_a_kept_measurement_is_measured_once_and_read_back(cache_dir):
    calls = []

    def measure():
        calls.append(1)
        return 3.25 + len(calls)

    assert programs.kept("tests.cost", measure) == 4.25
    assert programs.kept("tests.cost", measure) == 4.25  # read back from the file, not measured again
    assert programs.kept("tests.other", measure) == 5.25
    assert len(calls) == 2
    (cache_dir / FOLDER / programs.MEASUREMENTS).write_text("{not json")  # a broken file is measured anew
    assert programs.kept("tests.cost", measure) == 6.25
    assert list(json.loads((cache_dir / FOLDER / programs.MEASUREMENTS).read_text()).values()) == [6.25]


def test_without_a_programs_folder_a_measurement_is_taken_every_time(monkeypatch):
    monkeypatch.setenv("BRDFFIT_PROGRAMS", "0")
    values = iter([1.0, 2.0])
    assert programs.kept("tests.cost", lambda: next(values)) == 1.0
    assert programs.kept("tests.cost", lambda: next(values)) == 2.0


@pytest.mark.parametrize("kept", [True, False])
def test_cpu_options_reach_xlas_compile(kept, cache_dir, monkeypatch):
    """A Program's cpu_options are XLA's compile options on the CPU backend, kept or plain: an option XLA does not
    know is refused by its compile (the solve's and the energy check's QUICK_COMPILE depend on them arriving)."""
    if not kept:
        monkeypatch.setattr(programs, "_directory", lambda: None)
    x = {"a": np.arange(3.0), "b": np.ones(2)}
    quick = Program(_scaled, SCALED._structure, name="tests.quick", cpu_options=programs.QUICK_COMPILE)
    np.testing.assert_array_equal(quick(3.0, x)["a"], np.arange(3.0) * 3)
    bogus = Program(_scaled, SCALED._structure, name="tests.bogus", cpu_options={"xla_no_such_option": True})
    with pytest.raises(Exception, match="xla_no_such_option"):
        bogus(3.0, x)


def test_a_single_fit_searches_and_continues_in_one_program(monkeypatch):
    """One problem's search (the noise model's first pass) and its continuation (a later pass) run in one program,
    told apart by a flag: the solver is loaded once a process, not twice."""
    import brdffit
    from brdffit._fit import _batch, _solve

    real = _solve._solve_single
    flags = []

    def spy(spec, data, fixed, search, starts, groups, searching, *rest):
        flags.append(bool(searching))
        return real(spec, data, fixed, search, starts, groups, searching, *rest)

    monkeypatch.setattr(_batch, "_solve_single", spy)
    before = set(real._live)
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=333, seed=3).replace(sigma=None)  # a length of its own
    r = brdffit.fit(m, "blinn", visual=False, check_energy=False)
    assert flags[0] and False in flags  # a search, then a continuation
    assert len(set(real._live) - before) == 1  # ... in one compiled program
    assert r.converged and r.params["c3"] == pytest.approx(0.35, rel=0.1)
