"""Write a report of a run: the paper's figures, results.json, report.md and report.html.

  diskpile report RUN.h5 [--out DIR] [--slice-dmax 1.5]

DIR defaults to the run file's folder / "report"; figures go to DIR/figures/ (PNG and PDF).
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --out and the slice and margin options of ``diskpile analyse``."""
    from diskpile.cli.analyse import add_options

    add_options(parser)
    parser.add_argument("--out", default=None,
                        help="output folder (default: the run's folder / report)")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile report``."""
    from diskpile.cli.analyse import options
    from diskpile.report import write_report

    out = Path(args.out) if args.out else Path(args.run_file).parent / "report"
    paths = write_report(args.run_file, out, options(args))
    print(f"wrote {paths['markdown']}, {paths['html']}, {paths['results']} and "
          f"{len(paths) - 3} figure files in {out / 'figures'}")
    return 0
