"""Measure a pile's full elastic tensor from three load cases.

  diskpile elastic RUN.h5 --out DIR [--shear 0.02] [--strain -1e-4] [--slice-dmax 1.5]
                   [--margin-dmax M] [--threads N] [--quiet] [--backend lammps [--np N]]

RUN.h5 is a finished gravity-change run (case a). From its "before" state, runs case b (a
horizontal gravity ``shear`` g: C66) in DIR/shear/ and case c (the period and every x
scaled by 1 + ``strain``: C11, C21) in DIR/lateral/, each resumable and reused like
``diskpile run``; then writes DIR/elastic.json ({"dem", "frozen_network", "voigt", ...}:
C11, C22, C12, C21, C66 with ``<key>_err``, the Maxwell-Betti ratio, the isotropy ratios)
and DIR/elastic.md, and prints the table. Exit status 0, or 1 when a case's response is
not elastic (more than 2 % of the contacts changed; flagged in the files).

With --backend lammps (RUN.h5 made by ``diskpile run --backend lammps``) case b runs on
LAMMPS from the run's own restart file, contact history included; case c has no LAMMPS
form (change_box remaps positions, not the springs' history) and runs natively from the
stored "before" state (its springs rebuilt from the law, docs/lammps.md).

Room: the ``diskpile elastic`` subcommand (arguments and one library call). Imports
``anisotropy``, ``cli.analyse``, ``cli.run``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.analyse import add_options, options
from diskpile.cli.run import add_backend, backend_options

__all__ = ["add_arguments", "add_engine_options", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --out, the case magnitudes, the analysis options, --threads, --quiet."""
    add_options(parser)
    parser.add_argument("--out", required=True, help="folder of the cases and elastic.json")
    parser.add_argument("--shear", type=float, default=None,
                        help="case b: added horizontal gravity g_x / g (default: the "
                             "config's perturb.shear, 0.02)")
    parser.add_argument("--strain", type=float, default=None,
                        help="case c: relative change of the width (default: the config's "
                             "perturb.strain, -1e-4)")
    add_engine_options(parser)


def add_engine_options(parser: argparse.ArgumentParser) -> None:
    """--threads, --quiet and the backend of the load-case commands."""
    parser.add_argument("--threads", type=int, default=None, help="engine threads")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    add_backend(parser)


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile elastic``."""
    from diskpile import anisotropy

    result = anisotropy.pile(args.run_file, args.out, options(args), shear=args.shear,
                             strain=args.strain, threads=args.threads, quiet=args.quiet,
                             lammps=backend_options(args))
    print(anisotropy.markdown(result), end="")
    print(f"wrote {args.out}/elastic.json and {args.out}/elastic.md")
    return 0 if result["elastic_response"] else 1
