import os
import shutil
import sys
import tempfile
from pathlib import Path

# the benchmark runner and its NumPy reference live in bench/, outside the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

# One persistent compilation cache for the whole run, shared by the xdist workers and the notebook kernels
# they start (they inherit the environment): each solver program is compiled once per run, not once per
# process. Set before JAX is imported, which reads these variables then. A fresh folder per run.
_OWN_CACHE = "JAX_COMPILATION_CACHE_DIR" not in os.environ
if _OWN_CACHE:
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="brdffit-tests-jax-cache-")
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.2"

# brdffit's stored programs (brdffit._programs) off for the run, except where tests/test_programs.py turns them on:
# the other tests check the plain-jit path that a library user without a cache directory gets
os.environ.setdefault("BRDFFIT_PROGRAMS", "0")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_cpu_enable_async_dispatch", False)  # as the command line runs (brdffit._cli)


def pytest_unconfigure(config):
    if _OWN_CACHE and not hasattr(config, "workerinput"):  # the controller made it; workers inherited it
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
