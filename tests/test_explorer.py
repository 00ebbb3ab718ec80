"""explorer.html as a person uses it: headless Chromium (Debian's chromium, driven by Playwright) loads the page,
nothing leaves the file, no console error, and moving the incidence control changes what the views show."""

import shutil
from pathlib import Path

import pytest

import brdffit

pytestmark = pytest.mark.slow
DATA = Path(__file__).resolve().parents[1] / "data_synthetic"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _browse(page_path: Path, channel: str | None = None) -> dict:
    sync_api = pytest.importorskip("playwright.sync_api")
    if CHROMIUM is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install chromium; .ci/run installs it)")
    errors, outside = [], []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        page = browser.new_page()
        page.on("console", lambda msg: errors.append(msg.text) if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(str(exc)))

        def route(r):
            if r.request.url.startswith(("file:", "data:", "blob:")):
                return r.continue_()
            outside.append(r.request.url)
            return r.abort()

        page.route("**/*", route)
        page.goto(page_path.as_uri())
        page.wait_for_function("document.querySelectorAll('.js-plotly-plot').length >= 4")
        views = page.evaluate("document.querySelectorAll('.js-plotly-plot').length")
        read = "JSON.stringify(document.getElementById('curve').data.map(t => t.y))"
        before = page.evaluate(read)
        n = page.evaluate("+document.getElementById('incidence').max")
        page.evaluate("(() => { const r = document.getElementById('incidence'); r.value = r.max;"
                      " r.dispatchEvent(new Event('input')); })()")
        after = page.evaluate(read)
        label = page.evaluate("document.getElementById('incidence-label').textContent")
        hemisphere = page.evaluate("document.getElementById('hemisphere').data.length")
        rendered = page.evaluate("Array.from(document.querySelectorAll('#rendered img')).map(i => [i.naturalWidth,"
                                 " i.getBoundingClientRect().width, i.closest('figure').dataset.fit])")
        page.screenshot(path=str(page_path.with_suffix(".png")))
        browser.close()
    return {"errors": errors, "outside": outside, "views": views, "changed": before != after, "n": n,
            "label": label, "hemisphere_traces": hemisphere, "rendered": rendered}


def test_the_fit_report_explorer_works_in_chromium(tmp_path):
    m = brdffit.load(DATA / "mgo_blinn_in-plane.csv")
    r = brdffit.fit(m, "blinn")
    folder = tmp_path / "fit"
    from brdffit._report._pages import write_fit_report

    report = write_fit_report(m, r, folder)
    assert "explorer.html" in report.read_text()
    explorer = folder / "explorer.html"
    assert explorer.stat().st_size < 15e6 and "cdn.plot.ly" not in explorer.read_text()[-2_000_000:]
    seen = _browse(explorer)
    assert seen["errors"] == [] and seen["outside"] == []
    assert seen["views"] >= 2 and seen["n"] == 3  # four incidences: 10, 30, 50, 70 degrees
    assert seen["changed"] and seen["label"].strip() == "70°"
    assert seen["hemisphere_traces"] == 2  # the samples and the fitted lobe


REAL = Path(__file__).resolve().parents[2] / "shared" / "realdata"


def test_the_explorer_of_an_rgl_file_shows_the_rendered_verdict(tmp_path):
    """The measured material and the fit on spheres with their ΔE image, in the explorer a person opens."""
    pytest.importorskip("mitsuba")
    path = REAL / "rgl_satin_rosaline_rgb.bsdf"
    if not path.exists():
        pytest.skip("no ../shared/realdata")
    from brdffit._judge._rendered import rendered_verdict
    from brdffit._report._explorer import write_explorer
    from brdffit._report._visual_plots import rendered_figure

    m = brdffit.load(path)
    r = brdffit.fit(m, "blinn")
    png = next(p for p in rendered_figure(rendered_verdict(m, r), tmp_path / "rendered") if p.suffix == ".png")
    seen = _browse(write_explorer(m, [r], tmp_path / "explorer.html", {"blinn": png}))
    assert seen["errors"] == [] and seen["outside"] == []
    assert len(seen["rendered"]) == 1
    natural, shown, fit = seen["rendered"][0]
    assert natural > 500 and shown > 300 and fit == "blinn"


def test_a_comparison_explorer_toggles_every_candidate(tmp_path):
    m = brdffit.synthesize("mgo", pattern="hemisphere", samples=600, seed=2, channels="rgb")
    c = brdffit.compare(m, ["phong", "blinn"])
    from brdffit._report._pages import write_comparison_report

    write_comparison_report(m, c, tmp_path / "cmp")
    seen = _browse(tmp_path / "cmp" / "explorer.html")
    assert seen["errors"] == [] and seen["outside"] == [] and seen["changed"]
    assert seen["hemisphere_traces"] == 3  # the samples and both candidates' lobes


def test_a_posterior_fit_gives_the_curve_a_band_of_draws():
    from brdffit._report._explorer import explorer_data

    m = brdffit.load(DATA / "mgo_blinn_in-plane.csv").at_incidence(30.0)
    r = brdffit.fit(m, "blinn", method="mcmc", max_steps=400, seed=1)
    data = explorer_data(m, [r])
    one = data["incidences"][0]["channels"][""]
    lo, hi = one["bands"]["blinn"]
    curve = one["curves"]["blinn"]["y"]
    assert len(lo) == len(hi) == len(curve)
    inside = sum(a <= c <= b for a, b, c in zip(lo, hi, curve))
    assert inside >= 0.9 * len(curve)  # the fitted curve lies within its posterior band
    assert max(b - a for a, b in zip(lo, hi)) > 0
