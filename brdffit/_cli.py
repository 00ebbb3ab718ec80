"""The ``brdffit`` command line (DESIGN.md section 5)."""

from __future__ import annotations

import argparse
import sys


def _cmd_demo(args) -> int:
    from ._plots import seed_comparison

    for path in seed_comparison(f"{args.out}/seed_comparison", args.material):
        print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="brdffit", description="Fit reflectance models to goniometric measurements.")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="evaluate the four presets at 30 and 70 degrees and save the seed's comparison plot",
                          epilog="example: brdffit demo --out out/demo")
    demo.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    demo.add_argument("--material", default="mgo", help="material card: aluminium, mgo or glass")
    demo.set_defaults(func=_cmd_demo)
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
