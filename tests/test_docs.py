"""The documentation site: it builds without a warning and names every public name and every subcommand.

Needs the `docs` extra (`make docs` installs it and runs this file); skipped without it."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_site_builds_strictly_and_names_every_public_name_and_subcommand(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    import brdffit
    from brdffit._cli import build_parser

    site = tmp_path / "site"
    p = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)], cwd=ROOT,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-3000:]
    api = (site / "reference" / "api" / "index.html").read_text()
    missing = [n for n in brdffit.__all__ if f"brdffit.{brdffit._EXPORTS[n].lstrip('.')}.{n}" not in api]
    assert not missing, missing
    cli = (site / "reference" / "cli" / "index.html").read_text()
    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    assert set(sub.choices) >= {"fit", "compare", "select", "synth", "demo", "bench", "convert"}
    assert all(f"brdffit {name}" in cli for name in sub.choices)
    assert not (site / "hooks.py").exists()
