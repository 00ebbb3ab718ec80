"""Report folders: Markdown and a self-contained HTML page linking every figure, plus the JSON."""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._data._io import write_atomic
from .._fit._results import json_default


def _fmt(x) -> str:
    return "—" if x is None else f"{x:.5g}"


def _params_table(result) -> list[list[str]]:
    rows = [["parameter", "value", "stderr", "95 % interval", "note"]]
    for k, e in result.estimates.items():
        ci = "fixed" if e.fixed else ("—" if e.ci95 is None else f"[{_fmt(e.ci95[0])}, {_fmt(e.ci95[1])}]")
        rows.append([k, _fmt(e.value), _fmt(e.stderr), ci, e.note or ""])
    return rows


def _lsq_vs_mcmc_table(result) -> list[list[str]]:
    lsq = result.posterior.start.to_json()["params"]
    rows = [["parameter", "least squares (value ± stderr, 95 %)", "posterior (median ± std, 95 %)"]]
    for k, e in result.estimates.items():
        if e.fixed:
            continue
        start = lsq[k]
        lci = "—" if start["ci95"] is None else f"[{_fmt(start['ci95'][0])}, {_fmt(start['ci95'][1])}]"
        rows.append([k, f"{_fmt(start['value'])} ± {_fmt(start['stderr'])} {lci}",
                     f"{_fmt(e.value)} ± {_fmt(e.stderr)} [{_fmt(e.ci95[0])}, {_fmt(e.ci95[1])}]"])
    return rows


def _md_table(rows) -> str:
    out = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
    out += ["| " + " | ".join(r) + " |" for r in rows[1:]]
    return "\n".join(out)


def _html_table(rows) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in rows[0])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows[1:])
    return f"<table><tr>{head}</tr>{body}</table>"


class Page:
    """Sections of text, tables and figures rendered to both Markdown and self-contained HTML."""

    def __init__(self, title: str, folder: Path):
        self.title, self.folder = title, folder
        self.md: list[str] = [f"# {title}", ""]
        self.html: list[str] = [f"<h1>{html.escape(title)}</h1>"]

    def heading(self, text: str):
        self.md += [f"## {text}", ""]
        self.html.append(f"<h2>{html.escape(text)}</h2>")

    def text(self, text: str):
        self.md += [text, ""]
        self.html.append(f"<p>{html.escape(text)}</p>")

    def table(self, rows):
        self.md += [_md_table(rows), ""]
        self.html.append(_html_table(rows))

    def link(self, href: str, text: str):
        self.md += [f"[{text}]({href})", ""]
        self.html.append(f"<p><a href='{html.escape(href)}'>{html.escape(text)}</a></p>")

    def figure(self, paths: Sequence[Path], caption: str):
        png = next(p for p in paths if p.suffix == ".png")
        rel = png.relative_to(self.folder)
        self.md += [f"![{caption}]({rel})", "", f"*{caption}* ([SVG]({rel.with_suffix('.svg')}))", ""]
        data = base64.b64encode(png.read_bytes()).decode()
        self.html.append(f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
                         f'<figcaption>{html.escape(caption)} — <a href="{rel}">PNG</a>, '
                         f'<a href="{rel.with_suffix(".svg")}">SVG</a></figcaption></figure>')

    def write(self) -> Path:
        write_atomic(self.folder / "report.md", "\n".join(self.md) + "\n")
        style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
                 "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px;font-size:90%}"
                 "img{max-width:100%}figure{margin:1em 0}")
        doc = (f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>"
               f"<style>{style}</style></head><body>{''.join(self.html)}</body></html>")
        return write_atomic(self.folder / "report.html", doc)


MAX_CORNER = 8  # a corner plot of a 31-channel fit's 64 parameters would be 4096 panels


def _corner_names(names: list[str], n_sampled: int) -> list[str]:
    """The sampled parameters, then drawn ones spread over the rest, MAX_CORNER at most."""
    if len(names) <= MAX_CORNER:
        return names
    first = names[:min(n_sampled, MAX_CORNER)]
    rest = names[len(first):]
    room = MAX_CORNER - len(first)
    picks = [rest[int(i)] for i in np.unique(np.linspace(0, len(rest) - 1, room).round())] if room > 0 else []
    return first + picks


def _uncertainty_section(page, m, result) -> None:
    """What the stated error bars are, how much the misfit inflated them, and how far the answer moves with the
    model's form (brdffit._analysis._spread)."""
    from .._analysis._spread import model_form_spread
    from .._data._channels import base_name
    from .._models._parameters import lobe_base

    u = result.uncertainty
    page.heading("How sure: the error bars")
    said = u.describe(tuple(k for k in result.estimates if lobe_base(base_name(k)) not in ("kd", "ks")))
    page.text(said[0].upper() + said[1:] + ".")
    rows = [["parameter", "textbook stderr", "robust stderr", "robust / textbook", "stated stderr"]]
    infl = u.inflation
    for k, t in u.textbook.items():
        rows.append([k, _fmt(t), _fmt(u.robust.get(k)), "—" if infl.get(k) is None else f"{infl[k]:.3g}",
                     _fmt(result.estimates[k].stderr)])
    page.table(rows)
    if result.method != "lsq":
        return
    if result.adequate is not False:
        page.text("The model describes the data, so no refit with another residual or model form is shown: the "
                  "stated errors are the whole uncertainty.")
        return
    spread = model_form_spread(m, result)
    if not spread.keys:
        return
    page.heading("How far the answer moves with the model's form")
    page.text("The same data refitted with other residuals and with the shadowing or Fresnel term swapped: the part "
              "of the uncertainty that no likelihood captures. " + spread.describe(result)[0].upper()
              + spread.describe(result)[1:] + ".")
    page.table([["variant", *spread.keys, "unexplained", "converged"]] + [
        [name, *[_fmt(p.get(k)) for k in spread.keys], f"{100 * unexplained:.3g} %", "yes" if ok else "no"]
        for name, ok, p, unexplained in spread.rows])


def write_fit_report(m, result, folder) -> Path:
    """One folder per fit: report.md, report.html (figures embedded), fit.json and figures/."""
    from . import _plots

    folder = Path(folder)
    figs = folder / "figures"
    page = Page(f"brdffit: {result.model} fit to {Path(m.source).name}", folder)
    page.text(f"{'Converged' if result.converged else 'NOT converged'} ({result.method}, residual "
              f"{result.residual}): {result.message}")
    if result.adequate is not None:
        verdict = ("The model describes the data within their noise." if result.adequate else
                   next((w for w in result.warnings if w.startswith("the model does not describe the data")),
                        "The model does not describe the data."))
        page.text(f"Verdict, statistically: {verdict[0].upper() + verdict[1:]} Unexplained: "
                  f"{100 * result.unexplained:.3g} % of the signal (predicting zero: 100 %).")
    if result.visual is not None:
        page.text(f"Verdict, visually: {result.visual.describe()[len('visually: '):]} (ΔE_ITP, ITU-R BT.2124; the "
                  "section 'Does the misfit show' below).")
    if result.noise is not None:
        page.text(f"Noise model ({result.noise.to_json()['model']}): {result.noise.describe()}.")
    if m.metadata:
        page.heading("Measurement")
        page.table([["key", "value"]] + [[k, str(v)] for k, v in m.metadata.items()])
    page.heading("Parameters")
    page.table(_params_table(result))
    if result.uncertainty is not None:
        _uncertainty_section(page, m, result)
    relative = f", relative {result.rmse_rel:.4g}" if result.relative_meaningful else ""
    page.text(f"RMSE {result.rmse:.4g} ({result.quantity}){relative}; "
              f"AIC {result.aic:.6g}, BIC {result.bic:.6g}; {result.n_samples} samples.")
    for w in result.warnings:
        page.text(f"Note: {w}")
    samples = (result.posterior.samples if result.posterior is not None else None)
    names = (result.posterior.sample_names if result.posterior is not None else ())
    page.heading("Fit over the data")
    page.figure(_plots.fit_curves(m, [result], figs / "fit", samples=samples, sample_names=names),
                "data and fitted model" + (" with the 95 % posterior predictive band of the mean" if samples is not None else ""))
    polar = _plots.fit_polar(m, [result], figs / "polar")
    if polar:
        page.figure(polar, "the seed's polar view: intensity in the plane of incidence, data and fit")
    if len(m.in_plane()) < len(m):
        page.figure(_plots.residual_map(m, result, figs / "residual_map"), "relative residuals over (θi, θo)")
        page.figure(_plots.hemisphere_map(m, figs / "hemisphere"), "the data over the viewing hemisphere")
    if result.visual is not None:
        _visual_section(page, result.visual, figs)
    if result.channels:
        _channels_section(page, result, figs)
    _exports_section(page, m, result)
    page.heading("Rendered")
    page.figure(_plots.render_spheres({result.model: result}, figs / "spheres"),
                "a sphere of the fitted material lit from the camera (0°) and from the side (80°), as in Blinn's "
                "metal vs ceramic comparison")
    rendered = _rendered_section(page, m, result, figs)
    if result.method == "mcmc":
        page.heading("Least squares and posterior side by side")
        page.table(_lsq_vs_mcmc_table(result))
        d = result.posterior.diagnostics
        page.text(f"{d.n_walkers} walkers x {d.n_steps} steps; burn-in {d.burn}, thin {d.thin}; "
                  f"tau_max {d.tau_max:.1f}; acceptance {d.acceptance:.2f}; smallest ESS {d.ess_min:.0f}. "
                  "Priors: " + "; ".join(f"{k}: {v}" for k, v in result.posterior.priors.items()))
        post = result.posterior.summary
        page.table([["parameter", "mean", "median", "std", "2.5 %", "16 %", "84 %", "97.5 %", "ESS", "tau"]] + [
            [k] + [_fmt(s[c]) for c in ("mean", "median", "std", "q2.5", "q16", "q84", "q97.5", "ess", "tau")]
            for k, s in post.items()])
        sampled = names[:result.posterior.chain.shape[-1]]  # kd, ks of several channels are drawn, not sampled
        shown = _corner_names(list(names), len(sampled))
        caption = "posterior (corner plot)" + ("" if len(shown) == len(names) else
                                               f"; {len(shown)} of {len(names)} parameters, every one in the table")
        page.figure(_plots.corner_plot(samples[:, [list(names).index(k) for k in shown]], shown, figs / "corner"), caption)
        page.figure(_plots.trace_plot(result.posterior.chain, sampled, figs / "trace"), "walker traces (sampling space)")
    write_atomic(folder / "fit.json", _with_rendered(result.to_json_text(), rendered))
    _explorer(page, m, [result], {result.model: rendered})
    return page.write()


def _with_rendered(text: str, rendered) -> str:
    """The fit's JSON with the rendered verdict's ``"rendered"`` (its p95 and mean per scene, or why none)."""
    return json.dumps({**json.loads(text), "rendered": rendered.to_json()}, indent=2, default=json_default)


def _rendered_section(page: Page, m, result, figs: Path):
    """The rendered verdict (brdffit._judge._rendered): the measured and fitted spheres and their ΔE image."""
    from .._judge._rendered import rendered_verdict
    from ._visual_plots import rendered_figure

    rendered = rendered_verdict(m, result)
    if not rendered.renders:
        page.text(f"Rendered verdict: {rendered.describe()}.")
        return rendered
    page.text(f"Rendered verdict, the measured material beside the fit on a sphere: {rendered.describe()}.")
    page.figure(rendered_figure(rendered, figs / "rendered"),
                "the measured material (left) and the fit (middle) on a sphere under a point light 45° from the view "
                "and under a sky; right: ΔE_ITP per pixel")
    return rendered


EXPORT_TARGETS = (("gltf", ".gltf"), ("materialx", ".mtlx"), ("openpbr", ".mtlx --export-as openpbr"),
                  ("principled", ".py (Blender), or .xml for Mitsuba's principled"))


def _exports_section(page: Page, m, result) -> None:
    """For your renderer: each target's export of this fit, what it cannot hold, and whether the difference shows."""
    from ._targets import ROUGHNESS_MAP, ExportRefused, deviation, to_target

    if not all(math.isfinite(v) for v in result.params.values()):
        return
    rows = [["target", "write with", "roughness", "what the target cannot hold", "p95 relative difference from the fit",
             "p95 ΔE_ITP against the data"]]
    for renderer, how in EXPORT_TARGETS:
        try:
            dev = deviation(result, to_target(result, renderer), m)
        except (ExportRefused, ValueError) as err:
            rows.append([renderer, how, ROUGHNESS_MAP[renderer], f"refused: {err}", "—", "—"])
            continue
        shown = "—" if dev.visual is None else (f"{dev.visual.delta_e['p95']:.3g} "
                                                f"({'not visible' if dev.visual.adequate else 'visible'})")
        rows.append([renderer, how, ROUGHNESS_MAP[renderer], "; ".join(dev.losses) or "nothing (exact)",
                     f"{100 * dev.p95:.3g} %", shown])
    page.heading("For your renderer: the exports and what they lose")
    own = "" if result.visual is None else f" The fit's own p95 ΔE_ITP is {result.visual.delta_e['p95']:.3g}."
    page.text("Each target's own BRDF evaluated at the data's directions against the fit, and its ΔE_ITP against the "
              f"data on the fit's bar (`brdffit fit FILE --export OUT` writes one; docs/guide/export.md).{own}")
    page.table(rows)


def _explorer(page: Page, m, results, rendered: dict | None = None) -> None:
    """explorer.html beside the report, linked from it (brdffit._report._explorer), with the rendered verdicts' figures
    where the report made them."""
    from ._explorer import write_explorer

    figures = {name: page.folder / "figures" / "rendered.png" for name, v in (rendered or {}).items() if v.renders}
    write_explorer(m, results, page.folder / "explorer.html", figures)
    page.link("explorer.html", "Explore the data and the fit interactively: explorer.html (one offline page: "
              "the incidence control drives the 3-D hemisphere, the in-plane curve, the residuals and the ΔE map)")


def _visual_section(page: Page, visual, figs: Path) -> None:
    """Does the misfit show: the ΔE_ITP statistics, the noise floor, the scene, and where over the hemisphere."""
    from ._visual_plots import delta_e_map

    page.heading("Does the misfit show: the visual verdict")
    d, f = visual.delta_e, visual.noise_floor
    page.text(f"ΔE_ITP between the measured and the fitted radiance at each of {visual.n_directions} measured "
              f"directions ({visual.colour}; a white Lambertian lit at normal incidence is 203 cd/m²), weighted by "
              f"the solid angle each stands for in the scene ({visual.domain['name']}). 1 is about one "
              "just-noticeable difference.")
    page.table([["", "mean", "p50", "p95", "max"], ["fit against the data"] + [f"{d[k]:.3g}" for k in
                                                                            ("mean", "p50", "p95", "max")],
                ["noise floor"] + ["—", f"{f['p50']:.3g}", f"{f['p95']:.3g}", "—"]]
               + ([] if visual.resolution_floor is None else [["the data's own reference"] + [
                   f"{visual.resolution_floor[k]:.3g}" for k in ("mean", "p50", "p95", "max")]]))
    page.text(f"Noise floor: the ΔE that the measurement's own noise makes between the fit and noisy copies of it "
              f"({f['sigma']}). Resolution floor: the ΔE of a model-free reference through the data (each direction "
              "predicted from its nearest measured neighbours, not from itself): what the data can tell. Each region "
              "is judged on its own, against the largest of one JND, its noise floor and its resolution floor; the fit "
              f"is visually adequate when every region passes: {'it is' if visual.adequate else 'it is not'}"
              + ("." if visual.adequate else f"; the misfit shows {visual.where}."))
    if visual.regions:
        page.table([["region", "share of the scene", "p95", "noise floor", "resolution floor", "bar", "verdict"]] + [
            [k, f"{100 * v['weight']:.0f} %", f"{v['p95']:.3g}", f"{v['noise_floor']:.3g}",
             f"{v['resolution_floor']:.3g}", f"{v['threshold']:.3g}",
             "passes" if v["adequate"] else f"fails by {v['p95'] - v['threshold']:.3g} JND"]
            for k, v in visual.regions.items()])
    if not visual.scale["calibrated"]:
        page.text(f"Scale: {visual.scale['why']}.")
    page.figure(delta_e_map(visual, figs / "delta_e"), "ΔE_ITP per measured direction over the outgoing hemisphere "
                "(radius θo, angle φo − φi), per incidence; the colour bar's red line is the threshold")


def _channels_section(page: Page, result, figs: Path) -> None:
    """Per-channel parameters and, for R, G, B or spectral channels, the colours (colour-science)."""
    from .._analysis._colour import fit_colours
    from . import _plots

    page.heading("Channels")
    page.text(f"{len(result.channels)} channels ({', '.join(result.channels)}) fitted jointly: the parameters "
              "named 'name[channel]' take one value per channel, the others are shared.")
    page.figure(_plots.channel_parameters(result, figs / "channel_parameters"), "per-channel parameters, 95 % intervals")
    colours = fit_colours(result)
    if colours is None:
        page.text("These channel labels have no colour (label them R, G, B or by wavelength in nm for swatches).")
        return
    kinds = [k for k in colours if isinstance(colours[k], dict)]
    page.text(f"Colours under {colours['illuminant']} for the {colours['observer']}, in {colours['space']} "
              "(IEC 61966-2-1); R, G, B channels are taken as linear sRGB.")
    page.table([["", "X, Y, Z", "linear sRGB", "hex", "in gamut"]] + [
        [k, ", ".join(f"{v:.4f}" for v in colours[k]["xyz"]), ", ".join(f"{v:.4f}" for v in colours[k]["srgb_linear"]),
         colours[k]["hex"], str(colours[k]["in_gamut"])] for k in kinds])
    page.figure(_plots.swatches([(k, [("", colours[k]["hex"])]) for k in kinds], figs / "swatches"), "colour swatches")
    write_atomic(page.folder / "colours.json", json.dumps(colours, indent=2, default=json_default))


def write_comparison_report(m, comparison, folder) -> Path:
    """One folder per comparison: every model over the data, residuals per incidence angle, the table."""
    from . import _plots

    folder = Path(folder)
    figs = folder / "figures"
    page = Page(f"brdffit: model comparison on {Path(m.source).name}", folder)
    page.heading("Models")
    page.table(comparison.table_rows())
    page.heading("Data and every model in the plane of incidence")
    page.figure(_plots.fit_curves(m, comparison.results, figs / "models"), "data and models")
    polar = _plots.fit_polar(m, comparison.results, figs / "polar")
    if polar:
        page.figure(polar, "the seed's polar view: intensity in the plane of incidence, data and every model")
    if len(m.in_plane()):
        page.figure(_plots.residuals_by_incidence(m, comparison.results, figs / "residuals"),
                    "relative residuals against viewing angle, per incidence angle")
    if len(m.in_plane()) < len(m):
        for r in comparison.results:
            page.figure(_plots.residual_map(m, r, figs / f"residual_map_{r.model}"), f"{r.model}: residual map")
    page.heading("Identifiability")
    for line in comparison.identifiability_lines():
        page.text(line)
    write_atomic(folder / "compare.json", json.dumps(comparison.to_json(), indent=2, default=json_default))
    _explorer(page, m, comparison.results)
    return page.write()
