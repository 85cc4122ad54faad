"""Stress propagation: the base's response to a point force on the pile's surface.

  diskpile point-load RUN.h5 --out DIR [--positions 4] [--force 5] [--force-x 0]
                      [--tensor DIR/elastic.json] [--slice-dmax 1.5] [--margin-dmax M]
                      [--threads N] [--quiet] [--backend lammps [--np N]]

From RUN.h5's "before" state, a force of ``force`` mean disk weights (downward; and
``force-x`` along x) on the surface disk at each of ``positions`` places across the period
(runs in DIR/x_<point_x>/, resumable and reused like ``diskpile run``); writes
DIR/point_load.json (for "dem", "frozen_network", "isotropic_elastic",
"anisotropic_elastic": ``fwhm_over_height``, ``peak``, ``profile``) and the profile figure
DIR/point_load.png. The anisotropic layer needs the pile's tensor (``diskpile elastic``'s
elastic.json, by --tensor). Exit status 0, or 1 when the response is not elastic (more
than 2 % of the contacts changed; flagged in the file). With --backend lammps (RUN.h5 made
by ``diskpile run --backend lammps``) the cases run on LAMMPS from the run's own restart
file (``fix addforce`` on the loaded disk), contact history included.

Room: the ``diskpile point-load`` subcommand (arguments and one library call). Imports
``cli.analyse``, ``cli.elastic``, ``cli.main``, ``cli.run``, ``pointload``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.analyse import add_options, options
from diskpile.cli.elastic import add_engine_options
from diskpile.cli.run import backend_options

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN.h5, --out, --positions, --force, --force-x, --tensor, the analysis options."""
    add_options(parser)
    parser.add_argument("--out", required=True, help="folder of the cases and point_load.json")
    parser.add_argument("--positions", type=int, default=4,
                        help="force positions across the period (default 4)")
    parser.add_argument("--force", type=float, default=None,
                        help="downward force in mean disk weights (default: the config's "
                             "perturb.point_force, 5)")
    parser.add_argument("--force-x", type=float, default=None,
                        help="horizontal force in mean disk weights (default 0)")
    parser.add_argument("--tensor", default=None,
                        help="the pile's elastic.json (diskpile elastic) for the "
                             "anisotropic layer")
    add_engine_options(parser)


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile point-load``."""
    import json
    from pathlib import Path

    from diskpile import pointload
    from diskpile.cli.main import CLIError

    tensor = None
    if args.tensor is not None:
        try:
            tensor = json.loads(Path(args.tensor).read_text())
        except (OSError, ValueError) as e:
            raise CLIError(f"{args.tensor}: cannot read the tensor: {e}") from None
    r = pointload.pile(args.run_file, args.out, options(args), args.positions,
                       force=args.force, force_x=args.force_x, tensor=tensor,
                       threads=args.threads, quiet=args.quiet,
                       lammps=backend_options(args))
    for m in pointload.MODELS:
        d = r[m]
        what = d.get("error") or (f"FWHM / h {d['fwhm_over_height']:.3g}, peak "
                                  f"{d['peak']:.3g}")
        print(f"  {m:<20} {what}")
    for w in r["warnings"]:
        print(f"  warning: {w}")
    print(f"wrote {args.out}/point_load.json and {args.out}/point_load.png")
    return 0 if r["elastic_response"] else 1
