"""mkdocs hook: the API and command-line references, generated at build time so that they cannot drift.

``<!-- api-reference -->`` becomes one mkdocstrings block per name of ``brdffit.__all__`` (from the module that
defines it); ``<!-- cli-reference -->`` the ``--help`` of every subcommand, from brdffit's own argument parser.
"""

from __future__ import annotations

import os


def _api() -> str:
    import brdffit

    out = []
    for name in brdffit.__all__:
        module = brdffit._EXPORTS[name].lstrip(".")
        out.append(f"::: brdffit.{module}.{name}\n")
    return "\n".join(out)


def _cli() -> str:
    os.environ["COLUMNS"] = "110"  # argparse wraps at the terminal's width: fixed, so the page does not vary
    from brdffit._cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    parts = ["## brdffit\n", "```text\n" + parser.format_help() + "```\n"]
    for name, p in sub.choices.items():
        parts += [f"## brdffit {name}\n", "```text\n" + p.format_help() + "```\n"]
    return "\n".join(parts)


def on_page_markdown(markdown, page, config, files):
    if "<!-- api-reference -->" in markdown:
        markdown = markdown.replace("<!-- api-reference -->", _api())
    if "<!-- cli-reference -->" in markdown:
        markdown = markdown.replace("<!-- cli-reference -->", _cli())
    return markdown
