"""Plot results keys of a sweep against a swept key, with error bars (mean +- sem).

  diskpile sweep-plot DIR --x KEY --y KEY1[,KEY2,...] [--out FIGDIR] [--name NAME]

One line per combination of the other swept keys; written as FIGDIR/NAME.png and .pdf
(default DIR/figures/sweep_<KEY1+KEY2>_vs_<KEY>).

Room: the ``diskpile sweep-plot`` subcommand (arguments and one library call). Imports
``sweep``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """DIR, --x, --y, --out, --name."""
    parser.add_argument("folder", help="the sweep's folder (holding sweep.json)")
    parser.add_argument("--x", required=True, help="the swept key on the abscissa")
    parser.add_argument("--y", required=True, help="results keys, comma separated")
    parser.add_argument("--out", default=None, help="figure folder (default DIR/figures)")
    parser.add_argument("--name", default=None, help="figure name (without extension)")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile sweep-plot``."""
    from pathlib import Path

    from diskpile import sweep

    doc = sweep.load(args.folder)
    ys = [y.strip() for y in args.y.split(",") if y.strip()]
    out = Path(args.folder) / "figures" if args.out is None else Path(args.out)
    for path in sweep.plot(doc, args.x, ys, out, args.name):
        print(f"wrote {path}")
    return 0
