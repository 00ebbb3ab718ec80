"""The ``brdffit`` command line (DESIGN.md section 5)."""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args) -> int:
    from ._plots import seed_comparison

    for path in seed_comparison(f"{args.out}/seed_comparison", args.material):
        print(f"wrote {path}")
    return 0


def _cmd_synth(args) -> int:
    from ._io import save
    from ._synth import synthesize

    m = synthesize(args.material, model=args.model, pattern=args.pattern, samples=args.samples, noise=args.noise,
                   floor=args.floor, seed=args.seed, quantity=args.quantity, channels=args.channels)
    path = save(m, args.output)
    print(f"wrote {len(m)} samples of {args.material} ({m.metadata['model']}, {args.pattern}) to {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="brdffit", description="Fit reflectance models to goniometric measurements.")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="evaluate the four presets at 30 and 70 degrees and save the seed's comparison plot",
                          epilog="example: brdffit demo --out out/demo")
    demo.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    demo.add_argument("--material", default="mgo", help="material card: aluminium, mgo or glass")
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
    synth.add_argument("--channels", action="store_true", help="R, G, B variants")
    synth.set_defaults(func=_cmd_synth)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:  # every input error of brdffit is a ValueError subclass
        print(f"brdffit: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
