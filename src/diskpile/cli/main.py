"""The ``diskpile`` command line.

Subcommands are registered in :data:`COMMANDS` as ``(name, module)``. Each module is imported
only when the parser is built and provides ``add_arguments(parser)`` and ``run(args)``; the
first line of its docstring is the subcommand's help. ``run`` may return an exit status.

Errors of the library (:class:`diskpile.errors.DiskpileError`, :class:`CLIError`, and any
``ValueError`` or ``OSError``) end the command with one line ``diskpile: error: <message>``
on stderr and exit status 2; ``--traceback`` also prints the traceback. Ctrl-C ends it with
status 130.

Room: the CLI's registry of subcommands, argument parsing and the one-line error exit.
Imports ``errors``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence

from diskpile import __version__
from diskpile.errors import DiskpileError, Interrupted

__all__ = ["COMMANDS", "CLIError", "build_parser", "main"]

COMMANDS = [
    ("config", "diskpile.cli.config"),
    ("run", "diskpile.cli.run"),
    ("deposit", "diskpile.cli.deposit"),
    ("relax", "diskpile.cli.relax"),
    ("perturb", "diskpile.cli.perturb"),
    ("analyse", "diskpile.cli.analyse"),
    ("theory", "diskpile.cli.theory"),
    ("elastic", "diskpile.cli.elastic"),
    ("point-load", "diskpile.cli.point_load"),
    ("unload", "diskpile.cli.unload"),
    ("report", "diskpile.cli.report"),
    ("export", "diskpile.cli.export"),
    ("reproduce", "diskpile.cli.reproduce"),
    ("sweep", "diskpile.cli.sweep"),
    ("import", "diskpile.cli.import_"),
    ("sweep-plot", "diskpile.cli.sweep_plot"),
]


class CLIError(Exception):
    """A usage error detected by a subcommand; reported as one line, exit status 2."""


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="diskpile", description="DEM experiments on 2D piles of frictional disks.")
    parser.add_argument("-T", "--traceback", action="store_true",
                        help="print the full traceback of an error")
    parser.add_argument("--version", action="version", version=f"diskpile {__version__}")
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND",
                                       required=True)
    for name, module_name in COMMANDS:
        module = importlib.import_module(module_name)
        doc = user_doc(module.__doc__)
        summary = doc.strip().splitlines()[0]
        sub = subparsers.add_parser(name, help=summary, description=doc,
                                    formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(sub)
        sub.set_defaults(run=module.run)
    return parser


def user_doc(doc: str | None) -> str:
    """A command module's docstring as its ``--help`` shows it: without the paragraph
    "Room: ..." that tells developers the module's place (ARCHITECTURE.md)."""
    paras = (doc or "").split("\n\n")
    return "\n\n".join(p for p in paras if not p.lstrip().startswith("Room:")).rstrip() + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args) or 0
    except Interrupted as stopped:
        print(f"diskpile: {stopped}", file=sys.stderr)
        return 128 + stopped.signum
    except KeyboardInterrupt:
        print("diskpile: interrupted", file=sys.stderr)
        return 130
    except (CLIError, DiskpileError, ValueError, OSError) as err:
        if args.traceback:
            traceback.print_exc()
        message = " ".join(str(err).split()) or type(err).__name__
        print(f"diskpile: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
