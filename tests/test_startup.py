"""Start-up: importing brdffit and asking the command line for help import nothing heavy; JAX, once
imported, runs in float64."""

import subprocess
import sys

import pytest

HEAVY = ("jax", "colour", "arviz", "matplotlib", "emcee", "h5py", "corner", "scipy")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_import_brdffit_loads_no_heavy_module():
    loaded = _modules_after("import brdffit")
    assert not {m for m in loaded if m.split(".")[0] in HEAVY}


def test_help_and_argument_errors_answer_without_jax():
    for argv in (["--help"], ["fit", "--help"], ["fit"], ["fit", "x.csv", "--model", "blinn", "--residual", "nope"]):
        code = ("from brdffit._cli import main\ntry:\n    main(" + repr(argv) + ")\nexcept SystemExit as e:\n"
                "    assert e.code in (0, 2), e.code")
        loaded = _modules_after(code)
        assert "jax" not in loaded, argv


def test_float64_whichever_is_imported_first():
    for code in ("import brdffit, jax.numpy as jnp; print(jnp.ones(1).dtype, brdffit.fresnel(0.5, 1.5).dtype)",
                 "import jax.numpy as jnp, brdffit; print(jnp.ones(1).dtype, brdffit.fresnel(0.5, 1.5).dtype)"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
        assert out == ["float64", "float64"], code


def test_public_names_resolve_and_unknown_ones_fail():
    import brdffit

    for name in brdffit._EXPORTS:
        assert getattr(brdffit, name) is not None
    assert "fit" in dir(brdffit)
    with pytest.raises(AttributeError, match="no attribute 'fitt'"):
        brdffit.fitt  # noqa: B018


def test_the_command_line_offers_every_residual_kind():
    from brdffit._cli import RESIDUAL_KINDS
    from brdffit._fit._residuals import KINDS

    assert tuple(RESIDUAL_KINDS) == tuple(KINDS)


def test_the_collector_runs_rarely_for_the_process_s_own_command_line_only():
    """``brdffit`` as a process collects cycles every 100 000 allocations (JAX's import and tracing made the default
    700 cost 0.2 s a warm fit); a caller that runs ``main([...])`` in its own process keeps its own thresholds."""
    code = ("import gc, sys\nfrom brdffit._cli import main\ndefault = gc.get_threshold()\n"
            "assert main(['fit', 'missing.csv', '--model', 'blinn']) == 2\nassert gc.get_threshold() == default\n"
            "sys.argv = ['brdffit', 'fit', 'missing.csv', '--model', 'blinn']\nassert main() == 2\n"
            "print(gc.get_threshold()[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "100000"
