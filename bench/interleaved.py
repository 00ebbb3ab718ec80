"""Ratios as medians of interleaved repeats: brdffit and its peer run in turn (A, B, A, B, A, B), in the same process
or in fresh processes side by side, so that a load that comes and goes on a shared machine hits both alike. Each
ratio is the median over the rounds of that round's ratio, with its range (the spread) beside it.

Sections: ``peers`` (one default fit and ``fit_many`` without sigma against scipy's trf), ``cli`` (fresh
processes against JAX's own start-up), ``realdata`` (the real spectral files: fit, select, MCMC, cold and warm).
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REALDATA = ROOT.parent / "shared" / "realdata"
SPECTRAL_FILES = ("cornell_garnet_red.astm", "cornell_krylon_blue.astm", "rgl_golden_paper_pgII.txt")


def interleaved(cases: Mapping[str, Callable[[], object]], repeats: int = 3) -> dict[str, list[float]]:
    """Each case's wall times over ``repeats`` rounds, every round running every case once, in turn."""
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(repeats):
        for k, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return times


def ratio(numerator: list[float], denominator: list[float]) -> dict[str, float]:
    """The median over rounds of numerator / denominator, and the smallest and largest of those ratios."""
    per_round = [a / b for a, b in zip(numerator, denominator)]
    return {"median": statistics.median(per_round), "low": min(per_round), "high": max(per_round)}


def _row(case: str, times: list[float], **ratios: dict[str, float]) -> dict:
    row = {"case": case, "seconds": statistics.median(times), "repeats": len(times)}
    for name, r in ratios.items():
        row[name] = r["median"]
        row[f"{name}_range"] = f"{r['low']:.3g}-{r['high']:.3g}"
    return row


def bench_peers(quick: bool = False, repeats: int = 3) -> list[dict]:
    """One default fit (no sigma), read bare and with its judgments read, the same without its judgments' extras
    (and from one start), and fit_many without sigma by default and with the trades a user may ask for (one start,
    two threads), each against scipy's trf on the same data, interleaved."""
    import numpy as np
    from brdffit_bench import _problems, _scipy_fit

    from brdffit import fit, fit_many, synthesize

    m = synthesize("mgo", pattern="hemisphere", samples=500 if quick else 2000, seed=100)
    bare = m.replace(sigma=None)
    def read(r):  # what the command line and the JSON read: the judgments fit() leaves until then
        return r.visual, r.energy

    cases = {"default": lambda: fit(bare, "blinn"), "read": lambda: read(fit(bare, "blinn")),
             "no_visual": lambda: fit(bare, "blinn", visual=False),
             "solve": lambda: fit(bare, "blinn", visual=False, check_energy=False, uncertainty="model"),
             "solve_quick": lambda: fit(bare, "blinn", visual=False, check_energy=False, uncertainty="model",
                                        search="quick"),
             "scipy": lambda: _scipy_fit(m, "trf")}
    for fn in cases.values():
        fn()  # compiled first
    t = interleaved(cases, repeats)
    rows = [_row(f"brdffit fit, no sigma, default: the result's judgments not read ({len(m)} samples)", t["default"],
                 x_scipy_trf_time=ratio(t["default"], t["scipy"])),
            _row(f"brdffit fit, no sigma, default, its visual verdict and energy read ({len(m)} samples)", t["read"],
                 x_scipy_trf_time=ratio(t["read"], t["scipy"])),
            _row(f"brdffit fit, no sigma, visual=False ({len(m)} samples)", t["no_visual"],
                 x_scipy_trf_time=ratio(t["no_visual"], t["scipy"])),
            _row(f"brdffit fit, no sigma, the solve alone (textbook errors, no visual verdict, no energy; "
                 f"{len(m)} samples)", t["solve"], x_scipy_trf_time=ratio(t["solve"], t["scipy"])),
            _row(f"brdffit fit, no sigma, the solve alone from one start (search=\"quick\"; {len(m)} samples)",
                 t["solve_quick"], x_scipy_trf_time=ratio(t["solve_quick"], t["scipy"])),
            _row(f"scipy least_squares trf ({len(m)} samples, one start)", t["scipy"])]
    count, scipy_count = (64, 16) if quick else (2000, 200)
    problems = [x.replace(sigma=None) for x in _problems(count)]
    sub = _problems(scipy_count)
    # compiled first, on the whole batch: its later passes' subsets meet programs a first chunk does not (a subset of
    # one problem is the single-problem program)
    # the default, and the trades a user may ask for: one start (search="quick"), two threads (workers=2), both
    variants = {"fit_many": ({}, "default"), "quick": ({"search": "quick"}, 'search="quick" (one start)'),
                "workers": ({"workers": 2}, "workers=2"),
                "quick_workers": ({"search": "quick", "workers": 2}, 'search="quick", workers=2')}
    for options, _ in variants.values():
        fit_many(problems, "blinn", **options)
    cases = {k: (lambda o=options: fit_many(problems, "blinn", **o)) for k, (options, _) in variants.items()}
    t = interleaved({**cases, "scipy": lambda: [_scipy_fit(x, "trf") for x in sub]}, repeats)
    scipy_per = [b / scipy_count for b in t["scipy"]]
    for k, (_, label) in variants.items():
        per_problem = [a / count for a in t[k]]
        rows.append(_row(f"brdffit fit_many, no sigma, {label}, {count} problems x 200 samples", t[k],
                         x_scipy_loop=ratio(scipy_per, per_problem)))
        rows[-1]["per_problem_ms"] = float(np.median(per_problem)) * 1e3
    rows.append(_row(f"scipy trf loop, {scipy_count} problems x 200 samples", t["scipy"]))
    rows[-1]["per_problem_ms"] = float(np.median(scipy_per)) * 1e3
    return rows


def _process(argv: list[str], env: Mapping[str, str]) -> Callable[[], None]:
    return lambda: subprocess.run(argv, check=True, env=dict(env), capture_output=True)


def without_sigma(source: Path, folder: str | Path) -> Path:
    """A copy of the CSV ``source`` without its sigma column, in ``folder``: the default path a user's file takes
    (the noise model estimated, its passes continuing the fit), not the easy one that states its noise."""
    from brdffit import load, save

    m = load(source)
    return save(m.replace(sigma=None), Path(folder) / f"{source.stem}_no_sigma.csv")


def compile_bytecode() -> None:
    """brdffit's modules compiled to bytecode, as ``pip install`` compiles an installed package's and Python writes
    a source tree's on first import: a warm run reads them back. Where bytecode is not written (PYTHONDONTWRITEBYTECODE,
    as on some CI machines) every process would compile brdffit's source again, a cost no user's warm run pays."""
    import compileall

    compileall.compile_dir(str(ROOT / "brdffit"), quiet=1)


def bench_cli(repeats: int = 3) -> list[dict]:
    """Fresh processes, in turn: JAX's start-up (import jax and one tiny computation), warm ``brdffit fit`` and
    ``brdffit select`` of the 2000-sample file without sigma; and cold (empty caches) once each, after the rounds."""
    py = sys.executable
    jax_floor = [py, "-c", "import jax, jax.numpy as jnp; jnp.ones(3).sum().block_until_ready()"]
    with tempfile.TemporaryDirectory() as cache:
        data = without_sigma(ROOT / "data_synthetic" / "mgo_blinn_hemisphere.csv", cache)
        fit_cmd = [py, "-m", "brdffit._cli", "fit", str(data), "--model", "blinn", "--quiet"]
        select_cmd = [py, "-m", "brdffit._cli", "select", str(data)]
        env = dict(os.environ, BRDFFIT_CACHE_DIR=cache)
        compile_bytecode()
        for cmd in (fit_cmd, select_cmd):
            _process(cmd, env)()  # the warm rounds' caches filled
        t = interleaved({"jax": _process(jax_floor, env), "fit": _process(fit_cmd, env),
                         "select": _process(select_cmd, env)}, repeats)
        cold = {}
        for name, cmd in (("fit", fit_cmd), ("select", select_cmd)):
            with tempfile.TemporaryDirectory() as empty:
                t0 = time.perf_counter()
                _process(cmd, dict(os.environ, BRDFFIT_CACHE_DIR=empty))()
                cold[name] = time.perf_counter() - t0
    floor = statistics.median(t["jax"])
    return [_row("JAX start-up (import jax + one tiny computation)", t["jax"]),
            _row(f"brdffit fit {data.name} --model blinn, warm", t["fit"], x_jax_startup=ratio(t["fit"], t["jax"])),
            _row(f"brdffit select {data.name}, warm", t["select"], x_jax_startup=ratio(t["select"], t["jax"])),
            {"case": f"brdffit fit {data.name} --model blinn, cold (empty caches, once)", "seconds": cold["fit"],
             "x_jax_startup": cold["fit"] / floor},
            {"case": f"brdffit select {data.name}, cold (empty caches, once)", "seconds": cold["select"],
             "x_jax_startup": cold["select"] / floor}]


def bench_realdata(repeats: int = 3, select=("cornell_garnet_red.astm",), files=SPECTRAL_FILES) -> list[dict]:
    """The real spectral files in fresh processes: ``fit --model blinn`` cold (empty caches) once and warm in rounds
    beside JAX's start-up; MCMC (``--method mcmc``) and, for the files in ``select``, ``select --criterion visual``
    warm, once each (a select of a 31-channel file takes minutes)."""
    py = sys.executable
    jax_floor = [py, "-c", "import jax, jax.numpy as jnp; jnp.ones(3).sum().block_until_ready()"]
    rows = []
    compile_bytecode()
    for name in files:
        path = REALDATA / name
        if not path.exists():
            rows.append({"case": f"{name}: not found in {REALDATA}"})
            continue
        fit_cmd = [py, "-m", "brdffit._cli", "fit", str(path), "--model", "blinn", "--quiet"]
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, BRDFFIT_CACHE_DIR=cache)
            t0 = time.perf_counter()
            _process(fit_cmd, env)()
            cold = time.perf_counter() - t0
            t = interleaved({"jax": _process(jax_floor, env), "fit": _process(fit_cmd, env)}, repeats)
            floor = statistics.median(t["jax"])
            rows += [{"case": f"{name}: fit --model blinn, cold (once)", "seconds": cold, "x_jax_startup": cold / floor},
                     _row(f"{name}: fit --model blinn, warm", t["fit"], x_jax_startup=ratio(t["fit"], t["jax"]))]
            extra = [("mcmc", fit_cmd[:-1] + ["--method", "mcmc", "--quiet"])]
            if name in select:
                extra.append(("select --criterion visual", [py, "-m", "brdffit._cli", "select", str(path),
                                                            "--criterion", "visual"]))
            for label, cmd in extra:
                _process(cmd, env)()  # its programs compiled and kept
                t0 = time.perf_counter()
                _process(cmd, env)()
                dt = time.perf_counter() - t0
                rows.append({"case": f"{name}: {label}, warm (once)", "seconds": dt, "x_jax_startup": dt / floor})
    return rows
