"""Write a report of a run: the paper's figures, results.json, report.md and report.html.

  diskpile report RUN.h5 [--out DIR] [--slice-dmax 1.5]

DIR defaults to the run file's folder / "report"; figures go to DIR/figures/ (PNG and PDF),
the analysis to DIR/results.json and DIR/slices.csv. Run again on the same run file with the
same options, it reuses the analysis in DIR/results.json (no second analysis).

Room: the ``diskpile report`` subcommand (arguments and one library call). Imports
``cli.analyse``, ``report``.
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
    figures = len(paths) - 4
    print(f"wrote {paths['markdown']}, {paths['html']}, {paths['results']}, "
          f"{paths['slices']} and {figures} figure files in {out / 'figures'}")
    print(f"report: {paths['html']}")
    return 0
