"""Analyse a run: increments, profiles, elastic constants and predictions.

  diskpile analyse RUN.h5 [--out DIR] [--slice-dmax 1.5]

Writes DIR/analysis.json (every number, with units) and DIR/slices.csv (per-slice
profiles); DIR defaults to the run file's folder. Prints the headline numbers.

Room: the ``diskpile analyse`` subcommand (arguments and one library call). Imports
``analysis``, ``cli.main``, ``report.page``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["add_arguments", "add_options", "options", "run"]

HEADLINE = ("n_disks", "area_fraction", "contacts_per_disk", "slope_dsigma11",
            "slope_dsigma22", "slope_dsigma22_continuum", "slope_dE22",
            "slope_dE22_paper_formula", "poisson_ratio", "C22", "C12", "youngs_modulus",
            "youngs_modulus_fig4_slope", "strain_fluctuation", "strain_fluctuation_robust",
            "youngs_modulus_voigt", "youngs_modulus_voigt_paper_formula",
            "youngs_modulus_uniform_stress", "youngs_modulus_frozen_network",
            "ratio_voigt_to_measured", "ratio_measured_to_frozen_network",
            "ratio_measured_to_frozen_network_unilateral", "opened", "closed", "sliding_after")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --out, slice and margin options."""
    add_options(parser)
    parser.add_argument("--out", default=None, help="output folder (default: the run's)")


def add_options(parser: argparse.ArgumentParser) -> None:
    """RUN.h5 and the slice and margin options (shared with ``diskpile theory``)."""
    parser.add_argument("run_file", metavar="RUN.h5", help="a complete diskpile run file")
    parser.add_argument("--slice-dmax", type=float, default=1.5,
                        help="slice width in largest diameters (default 1.5, the paper's)")
    parser.add_argument("--margin-dmax", type=float, default=None,
                        help="interior-fit margin from base and top (default: one slice)")


def options(args: argparse.Namespace):
    """The :class:`~diskpile.analysis.Options` of the command line (checked)."""
    from diskpile.analysis import Options
    from diskpile.cli.main import CLIError

    if not args.slice_dmax > 0:
        raise CLIError(f"--slice-dmax must be positive, got {args.slice_dmax}")
    margin = args.slice_dmax if args.margin_dmax is None else args.margin_dmax
    if not margin >= 0:
        raise CLIError(f"--margin-dmax must be >= 0, got {margin}")
    return Options(args.slice_dmax, margin, margin)


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile analyse``."""
    from diskpile.analysis import analyse, write
    from diskpile.report.page import value_error

    results, rows = analyse(args.run_file, options(args))
    out = Path(args.out) if args.out else Path(args.run_file).parent
    js, csv_path = write(results, rows, out)
    for key in HEADLINE:
        v = results[key]
        if isinstance(v, float) and f"{key}_err" in results:
            print(f"  {key:<44} {value_error(v, results[f'{key}_err'])}")
        else:
            print(f"  {key:<44} {v:.5g}" if isinstance(v, float) else f"  {key:<44} {v}")
    for w in results["warnings"]:
        print(f"warning: {w}")
    print(f"wrote {js} and {csv_path}")
    return 0
