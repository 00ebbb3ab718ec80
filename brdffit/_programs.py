"""Compiled programs kept between processes, so that a warm ``brdffit fit`` neither traces nor lowers.

JAX's persistent compilation cache keeps XLA's work, but every new process still traces the Python
function to a jaxpr and lowers it to StableHLO before it can look the executable up: for one fit's solver
about 3 s of a 5 s warm run (measured, 2-vCPU Xeon). A :class:`Program` serializes the lowered
computation with ``jax.export`` the first time it meets a (static configuration, argument shapes and
dtypes) and, in later processes, deserializes it (milliseconds) and hands it to the compilation cache.

Where: a ``brdffit-programs`` folder inside JAX's compilation cache directory
(``jax.config.jax_compilation_cache_dir``; the command line sets ``~/.cache/brdffit/jax``), one file per
program, named by a SHA-256 of everything the trace depends on — the configuration's full text, the
argument structure, shapes and dtypes, the precision, the backend, the versions of jax, jaxlib, equinox,
lineax and optimistix, and a digest of brdffit's own source. A changed brdffit or JAX therefore never
meets a stale program; deleting the folder clears it. Without a cache directory, with several devices or
processes (sharded arguments), with ``BRDFFIT_PROGRAMS=0`` in the environment, or when a program cannot be
exported, a Program is a plain ``jax.jit``.

A Program keeps at most :data:`LIVE` compiled executables in a process, the least recently used dropped
first. ``jax.jit`` keeps every one for the life of the process, and on Linux each XLA CPU executable holds
its kernels' code in its own memory maps (about three per kernel, ~100-300 per solver program; measured):
a notebook that ran ``select`` five times, or a test worker after a few hundred fits, reached the kernel's
``vm.max_map_count`` (65 530) and XLA crashed in its next allocation (a segfault or an abort in a compile).

Files are written atomically (brdffit._files.write_atomic), so concurrent processes never read half a program;
an unreadable file is ignored and rewritten.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import threading
import types
from collections import OrderedDict
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import jax
import numpy as np

from ._files import write_atomic

FOLDER = "brdffit-programs"
# XLA's older CPU emitters, for the programs that run once or a few times a command (one problem's solve, the
# energy check): measured on the 2000-sample blinn fit, its compile 3.3 -> 2.1 s and the energy check's
# 0.23 -> 0.10 s, for 0.4 ms more a fit (5.5 against 5.1 ms with its energy check; three alternating runs): a
# process breaks even after ~2500 fits of one shape, and many fits go through fit_many. Not for the batches: there
# the fusion emitters' code is 15 % faster (fit_many of 200-sample problems, 1.47 against 1.68 ms a problem).
QUICK_COMPILE = {"xla_cpu_use_fusion_emitters": False}
# compiled executables a Program keeps alive (module docstring): select and compare use each candidate's
# programs once, a batch of files a few padded lengths; six Programs x 16 stay far below vm.max_map_count
LIVE = 16
# LAPACK kernels (lineax's QR and LU, the SVD): export refuses custom calls without a compatibility guarantee
# unless told; the key holds jaxlib's version, so a program is only ever run by the jaxlib that wrote it.
_LAPACK = tuple(f"lapack_{p}{op}_ffi" for p in "sdcz" for op in (
    "geqrf", "geqp3", "orgqr", "ungqr", "ormqr", "unmqr", "potrf", "getrf", "gesdd", "gesvd", "syevd", "heevd",
    "trsm", "gees", "geev", "gehrd", "sytrd", "hetrd", "gtsv"))


def stable_text(obj: Any) -> str:
    """A text of ``obj`` that is the same in every process and names every field (a repr may omit defaults,
    and Python's hash of a str changes between processes)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        inner = ", ".join(f"{f.name}={stable_text(getattr(obj, f.name))}" for f in dataclasses.fields(obj))
        return f"{type(obj).__module__}.{type(obj).__qualname__}({inner})"
    if isinstance(obj, (tuple, list)):
        return "(" + ", ".join(stable_text(x) for x in obj) + ")"
    if isinstance(obj, dict):
        return "{" + ", ".join(f"{stable_text(k)}: {stable_text(obj[k])}" for k in sorted(obj, key=repr)) + "}"
    if isinstance(obj, float):
        return repr(obj) if math.isfinite(obj) else str(obj)
    if isinstance(obj, (type, types.FunctionType)):
        return f"{obj.__module__}.{obj.__qualname__}"
    return repr(obj)


@functools.lru_cache(maxsize=1)
def _environment() -> str:
    """Versions of everything that shapes a trace, and a digest of brdffit's source."""
    from importlib.metadata import PackageNotFoundError, distribution

    def installed(name: str) -> str:
        # the METADATA header's Version line: importlib.metadata.version parses the whole file as e-mail
        # (jax's is long), 30 of a warm fit's milliseconds
        try:
            for line in (distribution(name).read_text("METADATA") or "").splitlines():
                if line.startswith("Version:"):
                    return line.partition(":")[2].strip()
                if not line:
                    break
        except PackageNotFoundError:
            pass
        return str(getattr(__import__(name), "__version__", "?"))  # e.g. a source checkout: its module says

    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.relative_to(Path(__file__).parent).as_posix().encode())
        digest.update(path.read_bytes())
    versions = [f"{name}={installed(name)}" for name in ("jax", "jaxlib", "equinox", "lineax", "optimistix")]
    return ";".join(versions + [f"brdffit-source={digest.hexdigest()}"])


def _directory() -> Path | None:
    root = jax.config.jax_compilation_cache_dir
    if not root or jax.process_count() > 1 or jax.device_count() > 1:
        return None
    if os.environ.get("BRDFFIT_PROGRAMS", "1") == "0":  # the switch (README, "What is cached where")
        return None
    return Path(root) / FOLDER


def _load(path: Path):
    """The program stored at ``path`` (a jax.export.Exported; None when absent or unreadable)."""
    try:
        return jax.export.deserialize(bytearray(path.read_bytes()))
    except Exception:  # absent, truncated by a full disk, or from another format: export it again
        return None


class Program:
    """``fun(static, *arrays)`` jitted with ``static`` (hashable) as a compile-time constant, kept on disk
    between processes when a compilation cache directory is set (module docstring).

    ``structure(static, *arrays)`` returns any pytree with the structure of ``fun``'s result (its leaves
    are ignored): the exported program returns flat leaves, and the result's container types (brdffit._pytrees
    dataclasses) are rebuilt around them on the host."""

    def __init__(self, fun: Callable, structure: Callable, name: str | None = None,
                 cpu_options: Mapping[str, Any] | None = None):
        self._fun = fun
        self._structure = structure
        self.name = name or f"{fun.__module__}.{fun.__qualname__}"
        self._cpu_options = dict(cpu_options or {})  # XLA's compile options, on the CPU backend only
        # this process's compiled calls by (static, argument structure, shapes and dtypes, cache, precision),
        # least recently used first: (call, out_tree), out_tree None for a plain jit that returns the pytree
        self._live: OrderedDict[tuple, tuple[Callable, Any]] = OrderedDict()
        self._lock = threading.Lock()  # fit_many's worker threads: one compilation of a signature, not one a thread
        functools.update_wrapper(self, fun)

    def __call__(self, static, *args):
        directory = _directory()
        leaves, in_tree = jax.tree_util.tree_flatten(args)
        leaves = [x if isinstance(x, jax.Array) else np.asarray(x) for x in leaves]
        signature = (static, in_tree, tuple((x.shape, x.dtype) for x in leaves), directory,
                     jax.dtypes.canonicalize_dtype(np.float64))
        with self._lock:
            found = self._live.pop(signature, None)
            if found is None:
                found = self._compile(static, args, in_tree, leaves, directory)
            self._live[signature] = found
            if len(self._live) > LIVE:
                self._live.popitem(last=False)  # its executable is freed with the last reference to its jit
        call, out_tree = found
        if out_tree is None:
            return call(*args)
        return jax.tree_util.tree_unflatten(out_tree, call(*leaves))

    def _jit(self, fun: Callable) -> Callable:
        options = self._cpu_options if self._cpu_options and jax.default_backend() == "cpu" else None
        return jax.jit(fun, compiler_options=options)

    def _compile(self, static, args, in_tree, leaves, directory):
        # a jit of its own per signature (not one jit with a static argument, whose cache only grows), over a
        # partial: JAX's trace caches are keyed weakly on the function, so they go with it
        plain = (self._jit(functools.partial(self._fun, static)), None)
        if directory is None:
            return plain
        out_tree = jax.tree_util.tree_structure(self._structure(static, *args))
        path = directory / f"{self.key(static, in_tree, leaves)}.jaxexport"
        exported = _load(path) or self._export(static, in_tree, leaves, out_tree, path)
        return plain if exported is None else (self._jit(exported.call), out_tree)

    def key(self, static, in_tree, leaves) -> str:
        """The program's file name: a SHA-256 of everything its trace depends on."""
        shapes = [(tuple(np.shape(x)), str(x.dtype)) for x in leaves]
        text = "\n".join([self.name, stable_text(static), str(in_tree), repr(shapes),
                          str(jax.dtypes.canonicalize_dtype(np.float64)), jax.default_backend(),
                          jax.devices()[0].device_kind, _environment()])
        return hashlib.sha256(text.encode()).hexdigest()[:40]

    def _export(self, static, in_tree, leaves, out_tree, path: Path):
        def flat(*xs):
            out = self._fun(static, *jax.tree_util.tree_unflatten(in_tree, xs))
            if jax.tree_util.tree_structure(out) != out_tree:  # a wrong structure() would mislabel the result
                raise TypeError(f"{self.name}: its structure() does not match its result")
            return jax.tree_util.tree_leaves(out)

        checks = [jax.export.DisabledSafetyCheck.custom_call(t) for t in _LAPACK]
        try:
            exported = jax.export.export(jax.jit(flat), disabled_checks=checks)(
                *[jax.ShapeDtypeStruct(np.shape(x), x.dtype) for x in leaves])
            payload = exported.serialize()
        except (ValueError, ImportError):  # a custom call not listed above; flatbuffers missing
            return None
        try:
            write_atomic(path, bytes(payload))
        except OSError:  # a read-only or full cache: the program still runs, only not kept
            pass
        return exported


def program(structure: Callable, name: str | None = None,
            cpu_options: Mapping[str, Any] | None = None) -> Callable[[Callable], Program]:
    """Decorator form of :class:`Program`."""
    return lambda fun: Program(fun, structure, name, cpu_options)


MEASUREMENTS = "measurements.json"


def kept(name: str, measure: Callable[[], float]) -> float:
    """``measure()``, measured once per (``name``, machine, versions and source) and kept beside the programs, so
    that later processes read it back (``select``'s evaluation costs: ~30 small programs to load and time).
    Without a programs folder (module docstring) it is measured every time."""
    directory = _directory()
    if directory is None:
        return measure()
    key = hashlib.sha256("\n".join([name, jax.default_backend(), jax.devices()[0].device_kind,
                                    _environment()]).encode()).hexdigest()[:40]
    path = directory / MEASUREMENTS
    try:
        known = json.loads(path.read_text())
    except (OSError, ValueError):  # absent or unreadable: measured again, and the file rewritten
        known = {}
    if not isinstance(known, dict):
        known = {}
    if not isinstance(known.get(key), float):
        known[key] = float(measure())
        try:
            write_atomic(path, json.dumps(known))
        except OSError:
            pass
    return known[key]
