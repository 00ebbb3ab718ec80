"""The main job on the shipped data: aluminium and MgO fitted by least squares and MCMC, a spectral MgO
fitted jointly over its wavelengths (with its colour), Phong vs Torrance-Sparrow compared, the cheapest
adequate model chosen, every report linked from one page."""

from __future__ import annotations

import html
from pathlib import Path

from ._data._io import load, write_atomic


def run_demo(data_dir: str | Path, out: str | Path, quick: bool = False, say=print) -> Path:
    from ._analysis._compare import compare
    from ._analysis._select import select
    from ._judge._api import fit
    from ._judge._mcmc import fit_mcmc
    from ._report._pages import write_comparison_report, write_fit_report
    from ._report._plots import render_spheres, seed_comparison

    data_dir, out = Path(data_dir), Path(out)
    if not data_dir.is_dir():
        raise ValueError(f"{data_dir}: no such folder (the shipped data live in data_synthetic/)")
    links: list[tuple[str, Path]] = []
    figs = seed_comparison(out / "seed_comparison", "mgo")
    say(f"seed comparison plot: {figs[0]}")
    links.append(("the seed's comparison: four presets at 30° and 70° incidence (MgO card)", figs[0]))
    max_steps = 1500 if quick else 20000
    fits = {}
    for material in ("aluminium", "mgo"):
        m = load(data_dir / f"{material}_blinn_in-plane.csv")
        lsq = fits[material] = fit(m, "blinn")
        say(lsq.summary())
        links.append((f"{material}: least squares", write_fit_report(m, lsq, out / f"{material}_lsq")))
        post = fit_mcmc(m, "blinn", lsq=lsq, seed=0, max_steps=max_steps, progress=not quick,
                        checkpoint=str(out / f"{material}_mcmc" / "chain.h5"))
        say(post.summary())
        links.append((f"{material}: posterior (MCMC)", write_fit_report(m, post, out / f"{material}_mcmc")))
    spheres = render_spheres(fits, out / "spheres")
    say(f"rendered spheres: {spheres[0]}")
    links.append(("the fitted metal and ceramic as spheres, lit perpendicularly and tangentially", spheres[0]))
    spectral = load(data_dir / "mgo_blinn_hemisphere_spectral.csv")
    colour_fit = fit(spectral, "blinn", per_channel=("kd", "ks", "n"))
    say(colour_fit.summary())
    links.append(("a tinted ceramic measured at 7 wavelengths: shared roughness, kd, ks and n per wavelength, its "
                  "colour (CIE XYZ, sRGB) and coloured spheres", write_fit_report(spectral, colour_fit, out / "mgo_spectral")))
    mgo = load(data_dir / "mgo_blinn_in-plane.csv")
    comparison = compare(mgo, ["phong", "blinn-phong", "torrance-sparrow", "blinn"])
    say(comparison.summary())
    links.append(("MgO: Phong vs Torrance-Sparrow vs Blinn", write_comparison_report(mgo, comparison, out / "compare_mgo")))
    al = load(data_dir / "aluminium_blinn_in-plane.csv")
    selection = select(al)
    say(selection.summary())
    write_atomic(out / "select_aluminium.json", __import__("json").dumps(selection.to_json(), indent=2))
    items = "".join(f'<li><a href="{html.escape(str(p.relative_to(out)))}">{html.escape(t)}</a></li>' for t, p in links)
    index = write_atomic(out / "index.html", "<!doctype html><meta charset='utf-8'><title>brdffit demo</title>"
                         f"<h1>brdffit demo</h1><ul>{items}</ul><p>Selected for aluminium "
                         "(the cheapest whose misfit is not visible): "
                         f"<code>{html.escape(selection.selected)}</code></p>")
    say(f"all reports: {index}")
    return index
