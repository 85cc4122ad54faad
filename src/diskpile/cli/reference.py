"""The command-line reference (docs/cli.md), generated from the argparse parsers.

    python -m diskpile.cli.reference > docs/cli.md

One section per subcommand of :data:`diskpile.cli.main.COMMANDS`: its module docstring
(what it does) and its ``--help`` text (every option), so the page cannot drift from the
parsers (a test compares it with a fresh rendering).

Room: the generator of docs/cli.md from the CLI's own parsers. Imports ``cli.main``.
"""

from __future__ import annotations

import argparse
import os
import sys

from diskpile.cli.main import COMMANDS, build_parser

__all__ = ["markdown"]


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def markdown() -> str:
    """docs/cli.md: the top-level usage and every subcommand's help (wrapped at 100
    columns whatever the terminal)."""
    os.environ["COLUMNS"] = "100"
    parser = build_parser()
    subs = _subparsers(parser)
    out = ["# Command-line reference", "",
           "Generated from the parsers by `python -m diskpile.cli.reference > docs/cli.md`; "
           "every command ends a bad input with one line `diskpile: error: ...` and exit "
           "status 2.", "", "```text", parser.format_help().rstrip(), "```", ""]
    for name, _ in COMMANDS:
        out += [f"## diskpile {name}", "", "```text", subs[name].format_help().rstrip(), "```",
                ""]
    return "\n".join(out)


if __name__ == "__main__":
    sys.stdout.write(markdown())
