"""Compiled programs kept between processes (brdffit._programs): a warm process runs the stored program
without tracing, the key separates what must not share a program, and a broken file is replaced."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import numpy as np
import pytest

from brdffit import _programs as programs
from brdffit._programs import FOLDER, Program, stable_text

DATA = Path(__file__).resolve().parents[1] / "data_synthetic"


SCALED = Program(lambda k, x: {"a": x["a"] * k}, lambda k, x: {"a": 0}, name="tests.scaled")


def test_exported_programs_are_kept_replaced_and_checked_in_a_process_of_their_own():
    """tests/programs_in_process.py: a program is written once and equals the plain jit, an unreadable file is
    replaced, a wrong structure is an error — run by pytest in a fresh process with programs on."""
    env = dict(os.environ, BRDFFIT_PROGRAMS="1")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          str(Path(__file__).with_name("programs_in_process.py"))],
                         capture_output=True, text=True, env=env, cwd=Path(__file__).parents[1])
    assert run.returncode == 0, run.stdout[-3000:]
    assert "3 passed" in run.stdout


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


def test_stable_text_names_default_fields_that_a_repr_leaves_out():
    import dataclasses

    from brdffit._data._synth import synthesize
    from brdffit._fit._objective import _make_spec, channels_of
    from brdffit._models._model import model

    m = synthesize("aluminium", model="blinn", pattern="in-plane", samples=200, seed=0)
    spec = _make_spec(model("blinn"), "absolute", "brdf", {}, {}, 200, 1e-10, 3, channels_of([m]))
    other = dataclasses.replace(spec, refine=4)
    assert "refine" not in repr(spec)  # equinox's repr omits a field at its default...
    assert stable_text(spec) != stable_text(other)  # ...the key's text does not
    assert "refine=3" in stable_text(spec) and "GaussNewton" in stable_text(spec)


@pytest.mark.slow
def test_a_warm_process_fits_without_tracing_the_solver(tmp_path):
    """The second process replaces the solver's Python function by one that raises: it still fits, with the same
    numbers as the first process, so the stored program ran and nothing was traced."""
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
