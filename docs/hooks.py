"""mkdocs hook: the API and command-line references, generated at build time so that they cannot drift.

``<!-- api-reference -->`` becomes one mkdocstrings block per name of ``brdffit.__all__`` (from the module that
defines it); ``<!-- cli-reference -->`` the ``--help`` of every subcommand, from brdffit's own argument parser.
"""

from __future__ import annotations

import os

GROUPS = (("Data: reading, writing, synthesizing", "_data"), ("Fitting and judging", ("_judge", "_fit")),
          ("Comparing and selecting models", "_analysis"), ("Models", "_models"), ("Terms", "_terms"),
          ("Reports and renderer export", "_report"))


def _api() -> str:
    import inspect

    import brdffit

    out = []
    for title, layer in GROUPS:
        names = [n for n in brdffit.__all__ if brdffit._EXPORTS[n].lstrip(".").startswith(layer)]
        # functions first, then classes, then constants: what a newcomer calls before what they read
        names.sort(key=lambda n: (not inspect.isfunction(getattr(brdffit, n)), not inspect.isclass(getattr(brdffit, n))))
        out.append(f"# {title}\n")
        out += [f"::: brdffit.{brdffit._EXPORTS[n].lstrip('.')}.{n}\n" for n in names]
    missing = set(brdffit.__all__) - {n for _, layer in GROUPS for n in brdffit.__all__
                                      if brdffit._EXPORTS[n].lstrip(".").startswith(layer)}
    assert not missing, f"public names in no group of docs/hooks.py: {sorted(missing)}"
    return "\n".join(out)


def _cli() -> str:
    os.environ["COLUMNS"] = "84"  # argparse wraps at the terminal's width: fixed, so the page does not vary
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
