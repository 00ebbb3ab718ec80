"""The notebooks run (quickly) and the main job writes its reports."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the quick loop: pytest -m "not slow"

ROOT = Path(__file__).resolve().parents[1]


NOTEBOOKS = sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))


def test_every_notebook_is_built_by_build_py_and_stored_with_outputs():
    pytest.importorskip("nbclient")
    sys.path.insert(0, str(ROOT / "notebooks"))
    try:
        import build
    finally:
        sys.path.remove(str(ROOT / "notebooks"))
    assert sorted(build.NOTEBOOKS) == NOTEBOOKS
    for name in NOTEBOOKS:
        cells = json.loads((ROOT / "notebooks" / name).read_text())["cells"]
        assert any(c.get("outputs") for c in cells if c["cell_type"] == "code"), name


@pytest.mark.parametrize("name", NOTEBOOKS)  # one test each: the workers share them out
def test_notebook_executes_in_quick_mode(name):
    pytest.importorskip("nbclient")
    env = dict(os.environ, BRDFFIT_QUICK="1")
    out = subprocess.run([sys.executable, str(ROOT / "notebooks" / "build.py"), "--check", "--only", name], cwd=ROOT,
                         env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split() == ["checked", name]


def test_demo_writes_every_report(tmp_path):
    from brdffit._demo import run_demo

    lines = []
    index = run_demo(ROOT / "data_synthetic", tmp_path, quick=True, say=lines.append)
    text = index.read_text()
    for folder in ("aluminium_lsq", "aluminium_mcmc", "mgo_lsq", "mgo_mcmc", "mgo_spectral", "compare_mgo"):
        assert f"{folder}/report.html" in text and (tmp_path / folder / "report.html").exists()
    selection = json.loads((tmp_path / "select_aluminium.json").read_text())
    assert selection["selected"] in text  # (which model wins is tested with fixed costs in test_compare)
    assert [c["status"] for c in selection["candidates"]].count("selected") == 1
    assert any("all reports" in line for line in lines)
    assert (tmp_path / "mgo_spectral" / "colours.json").exists()
