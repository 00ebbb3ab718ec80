"""Write the notebooks from the cell sources below and execute them, so they are stored with outputs.

python notebooks/build.py            # full run (a few minutes), outputs saved into the .ipynb files
BRDFFIT_QUICK=1 python notebooks/build.py --check [--only NAME.ipynb]   # what the test does: execute, quick, save nothing
"""

import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent

SETUP = """import os
from pathlib import Path
import numpy as np
import brdffit
QUICK = os.environ.get("BRDFFIT_QUICK") == "1"   # the test suite runs every notebook quickly
ROOT = Path.cwd() if (Path.cwd() / "data_synthetic").exists() else Path.cwd().parent
DATA = ROOT / "data_synthetic"
OUT = ROOT / "out" / "notebooks"
"""

NOTEBOOKS = {
    "01_aluminium_and_mgo.ipynb": [
        ("md", "# Aluminium and MgO, end to end\n\nLeast squares, then the posterior, on the shipped synthetic "
               "measurements (`data_synthetic/`, made from the source page's material cards). The truth is in each "
               "file's metadata, so we can see how well each method recovers it."),
        ("code", SETUP),
        ("code", "al = brdffit.load(DATA / 'aluminium_blinn_in-plane.csv')\nmgo = brdffit.load(DATA / 'mgo_blinn_in-plane.csv')\n"
                 "print(len(al), 'samples; truth:', {k: v for k, v in al.metadata.items() if k.startswith('true_')})"),
        ("md", "## Least squares\n\nThe fit solves kd and ks exactly for each trial roughness and n (variable projection), "
               "starts from a grid, and reports standard errors from the Jacobian. For aluminium, n is flagged: "
               "F is nearly 1 for a metal, so the data barely see n."),
        ("code", "lsq_al = brdffit.fit(al, 'blinn')\nprint(lsq_al.summary())\nlsq_mgo = brdffit.fit(mgo, 'blinn')\nprint(lsq_mgo.summary())"),
        ("md", "## The posterior\n\nemcee with a jitted, vectorised log-probability; the chain runs until it is 50 "
               "autocorrelation times long. The prior on n is flat in the normal-incidence reflectance F0, so for "
               "the metal the posterior piles up against F0 = 1 and reads as a lower bound on n."),
        ("code", "steps = 1500 if QUICK else 20000\npost_al = brdffit.fit_mcmc(al, 'blinn', lsq=lsq_al, max_steps=steps, seed=1)\n"
                 "print(post_al.summary())\nprint(post_al.posterior.summary['n'])"),
        ("code", "post_mgo = brdffit.fit_mcmc(mgo, 'blinn', lsq=lsq_mgo, max_steps=steps, seed=2)\nprint(post_mgo.summary())"),
        ("md", "## The uncertainty report\n\nOne folder per fit: Markdown, a self-contained HTML page, the JSON, a corner "
               "plot, traces, and the fit with its posterior predictive band."),
        ("code", "from brdffit._report._pages import write_fit_report\nfrom IPython.display import Image, display\n"
                 "page = write_fit_report(al, post_al, OUT / 'aluminium_mcmc')\nprint(page)\n"
                 "display(Image(filename=str(OUT / 'aluminium_mcmc' / 'figures' / 'corner.png'), width=520))"),
        ("code", "import json\nprint(json.dumps({k: post_al.to_json()['params'][k] for k in ('c3', 'n')}, indent=1))"),
    ],
    "02_phong_vs_torrance_sparrow.ipynb": [
        ("md", "# Phong vs Torrance–Sparrow residuals at 30° and 70° incidence\n\nThe source page: the two models are "
               "almost identical at 30°; at 70° the Torrance–Sparrow (Blinn) highlight is brighter and not aligned with H."),
        ("code", SETUP),
        ("code", "m = brdffit.load(DATA / 'mgo_blinn_in-plane.csv')\nc = brdffit.compare(m, ['phong', 'blinn-phong', 'torrance-sparrow', 'blinn'])\nprint(c.summary())"),
        ("md", "Relative RMS residual per incidence angle, and where each model puts the peak (signed viewing angle; "
               "the mirror direction is +θi):"),
        ("code", "for row in c.to_json()['models']:\n    inc = row['residuals_by_incidence']\n"
                 "    print(f\"{row['model']:18s}\", {a: (round(inc[a]['rmse_rel'], 3), inc[a].get('peak_model_deg')) for a in ('30', '70')},\n"
                 "          'data peaks at', {a: inc[a].get('peak_data_deg') for a in ('30', '70')})"),
        ("code", "from brdffit._report import _plots\nfrom IPython.display import Image, display\nsub = m.select(np.isin(m.theta_i, [30.0, 70.0]))\n"
                 "paths = _plots.residuals_by_incidence(sub, list(c.results), OUT / 'residuals_30_70')\n"
                 "display(Image(filename=str(paths[0])))\npaths = _plots.fit_curves(sub, list(c.results), OUT / 'models_30_70')\n"
                 "display(Image(filename=str(paths[0])))"),
        ("md", "Identifiability, in words:"),
        ("code", "print('\\n'.join(c.identifiability_lines()))"),
    ],
    "03_speed_vs_accuracy.ipynb": [
        ("md", "# Speed against accuracy\n\nThe numbers of `brdffit bench` (stored in `out/bench.json` by `make bench`; "
               "in quick mode the notebook runs the quick benchmark itself). Timings are after compilation, medians "
               "of repeats, on the machine named in the first line."),
        ("code", SETUP),
        ("code", "import json, sys\nsys.path.insert(0, str(ROOT / 'bench'))\nimport brdffit_bench as _bench\nstored = ROOT / 'bench' / 'results.json'\n"
                 "results = json.loads(stored.read_text()) if stored.exists() and not QUICK else _bench.run(quick=True)\n"
                 "print(results['machine'])"),
        ("code", "from IPython.display import Markdown, display\ndisplay(Markdown(_bench.to_markdown(results)))"),
        ("code", "from IPython.display import Image\npaths = _bench.pareto_plot(results, OUT / 'pareto')\ndisplay(Image(filename=str(paths[0])))"),
    ],
}


def build(name: str, cells) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(src) if kind == "md" else nbformat.v4.new_code_cell(src)
                for kind, src in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


def main(check: bool, only: str | None = None) -> None:
    for name, cells in NOTEBOOKS.items():
        if only and name != only:
            continue
        nb = build(name, cells)
        NotebookClient(nb, timeout=1200, kernel_name="python3", resources={"metadata": {"path": str(HERE.parent)}}).execute()
        if not check:
            nbformat.write(nb, HERE / name)
        print(("checked " if check else "wrote ") + name)


if __name__ == "__main__":
    main("--check" in sys.argv, sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else None)
