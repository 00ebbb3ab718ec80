"""The checks of tests/test_programs.py that export and run programs, collected only by that file, which runs
them in a process of their own (``pytest tests/programs_in_process.py``): in session 6 the suite's long-lived
workers crashed inside XLA in tests that ran after exported programs had run in the same worker."""

import jax.numpy as jnp
import numpy as np
import pytest

from brdffit import _programs as programs
from brdffit._programs import FOLDER, Program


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
