"""Import two rest states of another engine into a run file that every command analyses.

  diskpile import arrays CONFIG --before A.npz --after B.npz --out DIR
  diskpile import lammps CONFIG --before ATOMS CONTACTS --after ATOMS CONTACTS --out DIR
                         [--columns KEY=NAME,...]

arrays: NumPy .npz files in the array schema of docs/file-format.md ("Imported states":
width, pos, radius, i, j, normal, fn, ft, optional mass and gravity; SI). lammps: for each
state a ``dump custom`` of the atoms (its last snapshot) and a ``dump local`` of the
contacts, as the snippet of docs/file-format.md writes them; --columns maps the keys (id,
x, y, radius, mass, base_fx, base_fy; i, j, fn, ft_x, ft_y, branch_x, branch_y) to other
column names. CONFIG gives the contact law (frozen network, theory ladder), thickness and
density (masses where the files have none), the gravity before (gravity.g) and after
(perturb.factor) where the files carry none, and the diameters (the largest must be the
states'). Writes DIR/run.h5 (stages "before" and "after", status complete, the sources'
names and SHA-256); then ``diskpile analyse DIR/run.h5``, ``theory``, ``report``,
``export``. A bad file is one line naming it, exit 2, nothing written; an existing
DIR/run.h5 is never overwritten.

Room: the ``diskpile import`` subcommand (arguments and one library call). Imports
``cli.main``, ``config``, ``imports``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The source kind, CONFIG, --before, --after, --out."""
    parser.add_argument("kind", choices=("arrays", "lammps"), help="the states' format")
    parser.add_argument("config", help="TOML run configuration (law, disks, gravity)")
    parser.add_argument("--before", required=True, nargs="+", metavar="FILE",
                        help="the rest state before the change (arrays: A.npz; lammps: "
                             "ATOMS CONTACTS)")
    parser.add_argument("--after", required=True, nargs="+", metavar="FILE",
                        help="the rest state after the change (as --before)")
    parser.add_argument("--out", required=True, help="run folder (created)")
    parser.add_argument("--columns", default=None, metavar="KEY=NAME,...",
                        help="lammps: dump column names other than the snippet's")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile import``."""
    from pathlib import Path

    from diskpile import imports
    from diskpile.cli.main import CLIError
    from diskpile.config import load

    files = 1 if args.kind == "arrays" else 2
    for flag, got in (("--before", args.before), ("--after", args.after)):
        if len(got) != files:
            raise CLIError(f"{flag}: import {args.kind} takes "
                           f"{'one .npz file' if files == 1 else 'ATOMS CONTACTS'}, got "
                           f"{len(got)} files")
    if args.columns is not None and args.kind != "lammps":
        raise CLIError("--columns is for import lammps")
    cfg = load(args.config)
    target = Path(args.out) / "run.h5"
    if target.exists():
        raise CLIError(f"{target} exists; import into another --out folder")
    g = cfg.gravity.g
    if args.kind == "arrays":
        before = imports.read_arrays(args.before[0], cfg, g)
        after = imports.read_arrays(args.after[0], cfg, g * cfg.perturb.factor)
    else:
        cols = imports.columns(args.columns)
        # mypy takes the unpacked paths (argparse's, nargs=2) for all the parameters
        before = imports.read_lammps(*args.before, cfg, g, cols)  # type: ignore[call-arg]
        after = imports.read_lammps(*args.after, cfg, g * cfg.perturb.factor, cols)  # type: ignore[call-arg]
    path = imports.write(cfg, before, after, args.out,
                         {"before": args.before, "after": args.after}, args.kind)
    print(f"wrote {path}: {before.n} disks, g {before.gravity:g} -> {after.gravity:g} m/s^2")
    return 0
