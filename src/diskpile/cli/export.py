"""Export a run: VTK files for ParaView, CSV tables of the disks.

  diskpile export RUN.h5 --vtk DIR [--ovito] [--csv] [--stage NAME ...]

Writes DIR/disks_<stage>.vtk (disks as points with radius, velocity, and the per-disk stress
and strain increments when the run has "before" and "after"), DIR/contacts_<stage>.vtk
(contacts as lines with fn, ft and the force vector), with --ovito DIR/disks.dump (the
stages as the frames of one LAMMPS dump that OVITO opens: id, type, positions, radius,
mass, velocities and the per-disk fields as columns) and, with --csv, DIR/disks_<stage>.csv.
Stages default to "before" and "after".

Room: the ``diskpile export`` subcommand (arguments and one library call). Imports
``export``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --vtk DIR, --csv, --stage."""
    parser.add_argument("run_file", metavar="RUN.h5", help="a diskpile run file")
    parser.add_argument("--vtk", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--csv", action="store_true", help="also write per-disk CSV tables")
    parser.add_argument("--ovito", action="store_true",
                        help="also write DIR/disks.dump (a LAMMPS dump, for OVITO)")
    parser.add_argument("--stage", action="append", default=None,
                        help="stage(s) to export (default: before and after)")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile export``."""
    from diskpile.export import export

    paths = export(args.run_file, args.vtk, stages=args.stage or ("before", "after"),
                   csv_tables=args.csv, ovito=args.ovito)
    for p in paths:
        print(f"wrote {p}")
    return 0
