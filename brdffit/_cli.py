"""The ``brdffit`` command line (docs/conventions.md section 5)."""

from __future__ import annotations

import argparse
import gc
import sys
from pathlib import Path

# brdffit._fit._residuals.KINDS, spelled out so that parsing the arguments imports nothing (a test checks they agree)
RESIDUAL_KINDS = ("floor-proportional", "absolute", "relative", "log", "e1", "e2", "ngan")
UNCERTAINTY_METHODS = ("sandwich", "jackknife", "bootstrap", "model")  # brdffit._fit._sandwich.METHODS


def _cmd_demo(args) -> int:
    from ._demo import run_demo

    _enable_compilation_cache()
    run_demo(args.data, args.out, quick=args.quick)
    return 0


def _cmd_synth(args) -> int:
    from ._data._io import save
    from ._data._synth import synthesize

    m = synthesize(args.material, model=args.model, pattern=args.pattern, samples=args.samples, noise=args.noise,
                   floor=args.floor, seed=args.seed, quantity=args.quantity, channels=args.channels)
    path = save(m, args.output)
    print(f"wrote {len(m)} samples of {args.material} ({m.metadata['model']}, {args.pattern}) to {path}")
    return 0


def _enable_compilation_cache() -> None:
    """JAX's persistent compilation cache, so a second ``brdffit fit`` does not compile again."""
    import os
    from pathlib import Path

    import jax

    path = os.environ.get("BRDFFIT_CACHE_DIR") or str(Path.home() / ".cache" / "brdffit" / "jax")
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def _scene_of(args):
    """The scene of ``--scene FILE.json`` or ``--max-theta DEG`` (None: the whole measured hemisphere)."""
    from ._data._scene import Scene

    if args.scene:
        return Scene.read(args.scene)
    return None if args.max_theta is None else Scene.within(args.max_theta)


def _parse_fix(items: list[str]) -> dict[str, float]:
    fixed = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            fixed[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--fix {item!r}: expected NAME=VALUE with a number, e.g. --fix n=1.8") from None
    return fixed


def _write_json(path: str, payload) -> None:
    import json

    from ._data._io import write_atomic
    from ._fit._results import json_default

    write_atomic(path, json.dumps(payload, indent=2, default=json_default))
    print(f"wrote {path}")


def _cmd_fit(args) -> int:
    if args.export:  # before the fit: a wrong extension should not cost one
        from ._report._export_renderers import check_export_path

        check_export_path(args.export, args.export_as)
    from ._data._io import load
    from ._judge._api import fit, with_energy, with_visual
    from ._judge._lsq import fit_many

    _enable_compilation_cache()
    fixed = _parse_fix(args.fix)
    if args.export and len(args.files) != 1:
        raise ValueError("--export takes one file's fit; give one measurement file")
    scene = _scene_of(args)
    if args.objective == "visual" and (args.method != "lsq" or len(args.files) != 1):
        raise ValueError("--objective visual refits one file's least-squares fit: give one file and --method lsq")
    ms = [load(f, columns=args.columns) for f in args.files]
    if args.channel is not None:
        ms = [m.of_channel(args.channel) for m in ms]
    if scene is not None:
        from ._judge._api import in_scene

        ms = [in_scene(m, scene) for m in ms]
    per_channel = tuple(x.strip() for x in args.per_channel.split(",") if x.strip())
    options = dict(residual=args.residual, fixed=fixed, cosine_weight=args.cosine_weight, per_channel=per_channel)
    if args.method == "mcmc":
        from ._judge._mcmc import fit_mcmc

        if args.uncertainty != "sandwich":
            raise ValueError("--uncertainty applies to --method lsq; an MCMC posterior is widened to the sandwich "
                             "when the model does not describe the data")

        results = [fit_mcmc(m, args.model, seed=args.seed, resume=args.resume,
                            checkpoint=(f"{args.report}/chain_{i}.h5" if args.report else None),
                            progress=not args.quiet, **options) for i, m in enumerate(ms)]
    elif len(ms) == 1:
        results = [fit(ms[0], args.model, uncertainty=args.uncertainty, n_boot=args.n_boot, seed=args.seed,
                       scene=scene, search=args.search, objective=args.objective, **options)]
    else:
        from tqdm import tqdm

        with tqdm(total=len(ms), desc="fitting", unit="problem", disable=args.quiet) as bar:
            results = fit_many(ms, args.model, progress=bar.update, uncertainty=args.uncertainty, n_boot=args.n_boot,
                               seed=args.seed, search=args.search, **options)
    results = [r if r.energy is not None else with_energy(r) for r in results]  # every fit's albedo over theta_i
    results = [r if r.visual is not None else with_visual(m, r, scene) for m, r in zip(ms, results)]  # and its look
    for r in results:
        print(f"{r.source}:\n{r.summary()}")
    payload = results[0].to_json() if len(results) == 1 else {"fits": [r.to_json() for r in results]}
    if args.json:
        _write_json(args.json, payload)
    if args.export:
        from ._report._export_renderers import export

        dev = export(results[0], args.export, ms[0], scene, renderer=args.export_as)
        print(f"wrote {args.export}" + (f": {dev.text}" if dev is not None else ""))
        if dev is not None and args.json:
            _write_json(args.json, {**payload, "export": dev.to_json()})
    if args.report:
        from ._report._pages import write_fit_report

        for m, r in zip(ms, results):
            print(f"report: {write_fit_report(m, r, args.report if len(ms) == 1 else f'{args.report}/{Path(m.source).stem}')}")
    return 0 if all(r.converged for r in results) else 1


def _cmd_compare(args) -> int:
    from ._analysis._compare import compare
    from ._data._io import load

    _enable_compilation_cache()
    m = load(args.file, columns=args.columns)
    comparison = compare(m, [x for x in args.models.split(",") if x.strip()], residual=args.residual,
                         scene=_scene_of(args))
    print(comparison.summary())
    if args.json:
        _write_json(args.json, comparison.to_json())
    if args.report:
        from ._report._pages import write_comparison_report

        print(f"report: {write_comparison_report(m, comparison, args.report)}")
    return 0


def _cmd_select(args) -> int:
    from ._analysis._select import select
    from ._data._io import load

    _enable_compilation_cache()
    presets = tuple(x.strip() for x in args.presets.split(",") if x.strip())
    data = load(args.file, columns=args.columns)
    diffuse = tuple(x.strip() for x in args.diffuse.split(",") if x.strip())
    selection = select(data, tolerance=args.tolerance, scene=_scene_of(args),
                       criterion=args.criterion, presets=presets, diffuse=diffuse)
    print(selection.summary())
    if args.json:
        _write_json(args.json, selection.to_json())
    if args.report:
        from ._analysis._compare import compare
        from ._report._pages import write_comparison_report

        evaluated = [row["model"] for row in selection.rows if row["status"] != "not evaluated"]
        comparison = compare(data, evaluated, fits=selection.fits, scene=selection.scene)
        print(f"report: {write_comparison_report(data, comparison, args.report)}")
    return 0


def _cmd_export(args) -> int:
    import json

    from ._data._io import load
    from ._report._export_renderers import export, fit_from_json

    try:
        with open(args.fit, encoding="utf-8") as f:
            payload = json.load(f)
    except json.JSONDecodeError as err:
        raise ValueError(f"{args.fit}: line {err.lineno}, column {err.colno}: not JSON ({err.msg})") from None
    result = fit_from_json(payload)
    data = args.data or (result.source if result.source and Path(result.source).is_file() else None)
    m = load(data, columns=args.columns) if data else None
    if m is not None and result.channels and m.channels and set(result.channels) != set(m.channels):
        raise ValueError(f"{data}: its channels are not the fit's ({', '.join(result.channels)}); give the fitted file")
    floor = (payload.get("visual") or {}).get("noise_floor")  # the fit's own bar
    dev = export(result, args.out, m, floor=floor, renderer=args.export_as)
    print(f"wrote {args.out}" + (f": {dev.text}" if dev is not None else ""))
    if args.json and dev is not None:
        _write_json(args.json, dev.to_json())
    return 0


def _cmd_convert(args) -> int:
    from ._data._io import load, save

    m = load(args.input, columns=args.columns)
    path = save(m, args.output)
    print(f"wrote {len(m)} samples ({', '.join(m.channels) or 'one channel'}) from {args.input} to {path}")
    return 0


def _load_bench():
    """The benchmark runner lives in the source tree's bench/ (it needs the peers: scipy, lmfit), not in the
    installed package; found beside the package in a checkout or an editable install."""
    import importlib
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "bench"
    if not (folder / "brdffit_bench.py").is_file():
        raise ValueError("brdffit bench runs from a source checkout (it needs bench/brdffit_bench.py and the 'peers' extra): "
                         "clone the repository, pip install -e '.[peers]', then brdffit bench")
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    return importlib.import_module("brdffit_bench")


def _cmd_bench(args) -> int:
    bench = _load_bench()
    SECTIONS, pareto_plot, run, to_markdown = bench.SECTIONS, bench.pareto_plot, bench.run, bench.to_markdown

    only = tuple(x.strip() for x in args.only.split(",")) if args.only else SECTIONS
    results = run(quick=args.quick, only=only)  # an unknown section is a ValueError: exit 2
    print(to_markdown(results))
    if args.json:
        _write_json(args.json, results)
    if args.plot:
        for p in pareto_plot(results, args.plot):
            print(f"wrote {p}")
    return 0


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("brdffit")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="brdffit", description="Fit reflectance models to goniometric measurements.")
    parser.add_argument("--version", action="version", version=f"brdffit {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="the main job on the shipped data: fits, posteriors, comparison, reports",
                          epilog="example: brdffit demo --data data_synthetic --out out/demo")
    demo.add_argument("--data", default="data_synthetic", help="folder of the shipped data (default data_synthetic)")
    demo.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    demo.add_argument("--quick", action="store_true", help="shorter chains (for tests)")
    demo.set_defaults(func=_cmd_demo)

    synth = sub.add_parser("synth", help="synthesize measurements of a material card",
                           epilog="example: brdffit synth mgo -o mgo.csv --pattern hemisphere --samples 2000 --seed 1")
    synth.add_argument("material", help="aluminium, mgo or glass")
    synth.add_argument("-o", "--output", required=True, help="output file (.csv, .astm or .binary)")
    synth.add_argument("--model", default="blinn", help="model that generates the data (default blinn)")
    synth.add_argument("--pattern", default="in-plane", choices=["in-plane", "hemisphere"])
    synth.add_argument("--samples", type=int, default=2000, help="samples for the hemisphere pattern")
    synth.add_argument("--noise", type=float, default=0.02, help="relative noise (default 0.02)")
    synth.add_argument("--floor", type=float, default=1e-4, help="absolute noise floor (default 1e-4)")
    synth.add_argument("--seed", type=int, default=0)
    synth.add_argument("--quantity", default="brdf", choices=["brdf", "intensity"])
    synth.add_argument("--channels", choices=["rgb", "spectral"], default=None,
                       help="R, G, B variants, or one channel per wavelength 400-700 nm (kd tinted, n dispersed)")
    synth.set_defaults(func=_cmd_synth)

    fitp = sub.add_parser("fit", help="fit a model to one or more measurement files",
                          epilog="example: brdffit fit data_synthetic/mgo_blinn_in-plane.csv --model blinn "
                                 "--json out/fit.json --report out/fit")
    fitp.add_argument("files", nargs="+", help="measurement files (CSV, ASTM, MERL, pbrt-v2, pgII, Zemax BSDF, RGL tensor, "
                      "ALTA); several are fitted as one batch")
    fitp.add_argument("--model", required=True, help="a preset (phong, blinn-phong, torrance-sparrow, blinn, cook-torrance, "
                      "ggx, ggx-conductor) or '+'-joined components (docs/conventions.md section 3)")
    fitp.add_argument("--method", default="lsq", choices=["lsq", "mcmc"])
    fitp.add_argument("--residual", choices=RESIDUAL_KINDS, default=None,
                      help="default: absolute (chi^2) when the file has sigma, else floor-proportional (README)")
    fitp.add_argument("--cosine-weight", action="store_true", help="weight residuals by cos(theta_i)")
    fitp.add_argument("--fix", action="append", metavar="NAME=VALUE", help="hold a parameter fixed (repeatable)")
    fitp.add_argument("--per-channel", default="kd,ks", metavar="NAMES",
                      help="with several channels in the file: the parameters fitted per channel, the rest shared "
                           "(default kd,ks; add n for spectral data; kd,n keeps a white, shared ks)")
    fitp.add_argument("--channel", help="fit only this channel of the file (a label from its channel column)")
    fitp.add_argument("--uncertainty", choices=UNCERTAINTY_METHODS, default="sandwich",
                      help="how the least-squares error bars are made: sandwich (default; cluster-robust over the "
                           "incidence directions, honest when the model is wrong), jackknife or bootstrap (refits of "
                           "the clusters, one batch), model (the textbook Jacobian errors alone)")
    fitp.add_argument("--objective", choices=["likelihood", "visual"], default="likelihood",
                      help="likelihood (default): the statistical fit; visual: refitted from it to minimise the "
                           "scene-weighted squared ΔE_ITP, what a renderer shows (one file, --method lsq)")
    fitp.add_argument("--search", choices=["grid", "quick", "thorough"], default="grid",
                      help="grid (default): the grid of starts and three short runs; quick: one start (the grid's "
                           "best point), for batches; thorough: every grid point continued to its optimum, listing "
                           "every basin within 5 %% of the best cost")
    fitp.add_argument("--n-boot", type=int, default=200, help="resamples for --uncertainty bootstrap (default 200)")
    fitp.add_argument("--seed", type=int, default=0, help="MCMC and bootstrap seed")
    fitp.add_argument("--resume", action="store_true", help="continue an interrupted MCMC run from its checkpoint")
    fitp.add_argument("--json", help="write the result as JSON here")
    fitp.add_argument("--report", help="write a report folder here")
    fitp.add_argument("--export", help="renderer export, by extension: .xml Mitsuba 3, .gltf glTF 2.0, .mtlx MaterialX, "
                                       ".py a Blender script, .json plain JSON (docs/guide/export.md)")
    fitp.add_argument("--export-as", choices=("openpbr",), help="write a .mtlx export as an OpenPBR open_pbr_surface "
                                                                 "(default: MaterialX's low-level pbrlib nodes)")
    fitp.add_argument("--quiet", action="store_true", help="no progress bar")
    _scene_options(fitp)
    _columns_option(fitp)
    fitp.set_defaults(func=_cmd_fit)

    comp = sub.add_parser("compare", help="fit several models to one file and compare them",
                          epilog="example: brdffit compare data_synthetic/mgo_blinn_in-plane.csv "
                                 "--models phong,blinn-phong,torrance-sparrow,blinn --report out/compare")
    comp.add_argument("file")
    comp.add_argument("--models", default="phong,blinn-phong,torrance-sparrow,blinn",
                      help="comma-separated presets or component forms")
    comp.add_argument("--residual", choices=RESIDUAL_KINDS, default=None)
    comp.add_argument("--json")
    comp.add_argument("--report")
    _scene_options(comp)
    _columns_option(comp)
    comp.set_defaults(func=_cmd_compare)

    sel = sub.add_parser("select", help="choose the cheapest model whose misfit the scene would not show",
                         epilog="example: brdffit select data_synthetic/aluminium_blinn_in-plane.csv --max-theta 60 "
                                "--report out/select")
    sel.add_argument("file")
    sel.add_argument("--criterion", choices=["visual", "statistical"], default="visual",
                     help="visual (default): the cheapest whose misfit is not visible (p95 delta E ITP within one JND or "
                          "the noise floor); statistical: the cheapest whose unexplained fraction is within --tolerance "
                          "of the best candidate's")
    sel.add_argument("--tolerance", type=float, default=0.01,
                     help="for --criterion statistical: the unexplained fraction allowed above the best candidate's "
                          "(default 0.01)")
    _scene_options(sel)
    sel.add_argument("--report", help="write a report folder here: every candidate fitted, over the data, with both "
                                      "verdicts")
    sel.add_argument("--presets", default="phong,blinn-phong,torrance-sparrow,blinn", metavar="NAMES",
                     help="the families considered, each with its component subsets (default the source page's four; "
                          "add ggx for a renderer's GGX-Smith)")
    sel.add_argument("--diffuse", default="minnaert", metavar="NAMES",
                     help="the diffuse terms the visual criterion tries in place of Lambert when no preset is adequate "
                          "(default minnaert; add eon for OpenPBR's rough diffuse, burley for principled's)")
    sel.add_argument("--json")
    _columns_option(sel)
    sel.set_defaults(func=_cmd_select)

    conv = sub.add_parser("convert", help="write any file brdffit reads as brdffit's CSV (metadata as # lines)",
                          epilog="example: brdffit convert ../shared/realdata/zemax_radiant_imaging_sphere.bsdf out/zemax.csv")
    conv.add_argument("input")
    conv.add_argument("output", help="the output path: .csv (everything), .astm or .binary")
    _columns_option(conv)
    conv.set_defaults(func=_cmd_convert)

    exp = sub.add_parser("export", help="write a fit JSON's material for a renderer, with its deviation from the fit",
                         epilog="example: brdffit export out/fit.json out/material.gltf")
    exp.add_argument("fit", help="a fit JSON (brdffit fit FILE --json FIT.json)")
    exp.add_argument("out", help="by extension: .xml Mitsuba 3, .gltf glTF 2.0, .mtlx MaterialX, .py Blender, .json")
    exp.add_argument("--data", help="the measurement file to judge the export against (default: the fit's source)")
    exp.add_argument("--json", help="write the export's deviation and visual verdict as JSON")
    exp.add_argument("--as", dest="export_as", choices=("openpbr",),
                     help="write a .mtlx as an OpenPBR open_pbr_surface (default: MaterialX's low-level pbrlib nodes)")
    _columns_option(exp)
    exp.set_defaults(func=_cmd_export)

    bench = sub.add_parser("bench", help="measure speed against accuracy, brdffit against scipy, lmfit and NumPy",
                           epilog="example: brdffit bench --json out/bench.json --plot out/pareto")
    bench.add_argument("--quick", action="store_true", help="tiny sizes: a smoke test, not a measurement")
    bench.add_argument("--only", metavar="SECTIONS", help="comma-separated sections to run (default all): "
                       "single_fit, sizes, batched, model_choice, throughput, mcmc, chain_length, cli")
    bench.add_argument("--json")
    bench.add_argument("--plot", help="write the Pareto plot (time vs parameter error) here (PNG and SVG)")
    bench.set_defaults(func=_cmd_bench)
    return parser


def _scene_options(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--max-theta", type=float, default=None, metavar="DEG",
                   help="the scene: theta_i and theta_o within DEG degrees; only those directions are fitted and judged")
    g.add_argument("--scene", metavar="FILE.json",
                   help='the scene: {"regions": [{"theta_i": [lo, hi], "theta_o": [lo, hi], "weight": w}, ...]} '
                        "(docs/conventions.md section 5c); only its directions are fitted, its weights judge the look")


def _columns_option(p) -> None:
    p.add_argument("--columns", metavar="NAME=COLUMN[*FACTOR],...",
                   help="a CSV whose columns are named otherwise: map brdffit's names to the file's, e.g. "
                        "theta_i=thetai,phi_i=phi,theta_o=thetar,phi_o=phir,brdf=f_r11,channel=lambda*1000 (a negative "
                        "polar angle means phi + 180 degrees; other columns are ignored)")


def _run_inline_on_cpu() -> None:
    """Run JAX's CPU computations inline instead of dispatching them to another thread: for brdffit's many
    small computations (an MCMC step, a Levenberg-Marquardt iteration) the hand-off cost more than the work
    (bench: a 2048-sample evaluation 109 -> 51 us, a 32-walker log-probability 249 -> 174 us). It takes
    effect only before JAX's first computation in the process, which is why the command line sets it."""
    import jax

    jax.config.update("jax_cpu_enable_async_dispatch", False)


def _interrupted(args, err: KeyboardInterrupt) -> str:
    """The one line Ctrl-C prints: what was kept, and how to go on."""
    if args.command == "fit" and getattr(args, "method", None) == "mcmc":
        where = f"the chain is saved in {args.report}" if args.report else "the chain was not saved (give --report DIR)"
        step = getattr(err, "step", None)
        at = f" at step {step}" if step is not None else ""
        return f"brdffit: interrupted{at}; {where}; resume with --resume" if args.report else \
            f"brdffit: interrupted{at}; {where}"
    return f"brdffit: interrupted; nothing was written by this {args.command}"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)  # --help and argument errors answer before JAX is imported
    if argv is None:  # brdffit's own process, not a caller's: cycles collected every 100 000 allocations, not 700
        gc.set_threshold(100_000, 50, 100)  # (JAX's import and tracing: 0.2 s of a warm 2.6 s fit, by perf)
    _run_inline_on_cpu()
    try:
        return args.func(args)
    except ValueError as err:  # every input error of brdffit is a ValueError subclass
        print(f"brdffit: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # Ctrl-C: one line, no traceback, the shell's 128 + SIGINT
        print(f"\n{_interrupted(args, err)}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
