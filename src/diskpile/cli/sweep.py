"""Run a parameter study: an ensemble of piles at every point of a grid of config overrides.

  diskpile sweep CONFIG --set KEY=V1,V2,... [--set KEY=...] [--zip] --out DIR
                 [--seeds 8] [--first-seed S] [--dt DT] [--workers N | --scheduler ADDR]
                 [--slice-dmax 1.5] [--quiet]

KEY is a section.key of the TOML configuration (contact.mu, contact.kt, particles.n, ...),
each value a TOML value. The points are the grid of the --set lists (with --zip: the lists
taken together, of equal length); every point's configuration is validated before anything
runs. Pile s of a point runs in DIR/<point>/seed_<s>/ (e.g. DIR/contact.mu=0.1/seed_1/),
resumable: started again, the sweep reuses every finished pile and resumes the others from
their last checkpoint. Piles run on N local worker processes (default 1), or on the Dask
cluster whose scheduler is at ADDR (dask.distributed; docs/sweeps.md), one task per pile.
Writes DIR/sweep.json and DIR/sweep.csv (one row per point: the swept keys, and mean, sem
and n of every results key); plot them with ``diskpile sweep-plot``. Exit status 0 when
every pile came to rest, 1 when one did not, 2 on bad input, 130 when interrupted.

Room: the ``diskpile sweep`` subcommand (arguments and one library call). Imports
``analysis``, ``cli.main``, ``cli.reproduce``, ``config``, ``sweep``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG, --set, --zip, --out, --seeds, --first-seed, --dt, --workers, --scheduler,
    --slice-dmax, --quiet."""
    parser.add_argument("config", help="TOML run configuration (the base of every point)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2,...",
                        help="a swept key and its values (repeat for a grid)")
    parser.add_argument("--zip", action="store_true",
                        help="take the --set lists together (a list of points), not their grid")
    parser.add_argument("--out", required=True, help="sweep folder (created)")
    parser.add_argument("--seeds", type=int, default=8, help="piles per point (default 8)")
    parser.add_argument("--first-seed", type=int, default=None,
                        help="first seed (default: the configuration's seed)")
    parser.add_argument("--dt", type=float, default=None,
                        help="time step [s] (overrides integration.dt)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=1,
                       help="local worker processes (default 1)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the piles on the Dask cluster of this scheduler "
                            "(e.g. tcp://10.0.0.1:8786)")
    parser.add_argument("--slice-dmax", type=float, default=1.5,
                        help="slice width and fit margins in largest diameters (default 1.5)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile sweep``."""
    from pathlib import Path

    from tqdm import tqdm

    from diskpile.analysis import Options
    from diskpile.cli.main import CLIError
    from diskpile.cli.reproduce import check_counts
    from diskpile.config import load
    from diskpile.sweep import FILE_CSV, FILE_JSON, parse_set, points, run_sweep

    if not args.set:
        raise CLIError("--set KEY=V1,V2,... is needed (at least one swept key)")
    check_counts(args, "--workers", args.workers)
    cfg = load(args.config)
    sets = [parse_set(s) for s in args.set]
    n_points = len(points(cfg, sets, args.zip))
    first = cfg.seed if args.first_seed is None else args.first_seed
    seeds = range(first, first + args.seeds)
    out = Path(args.out)
    bar = tqdm(total=n_points * args.seeds, unit="pile", disable=args.quiet,
               desc="sweep")

    def progress(key, status):
        bar.set_postfix_str(f"{key[0]} seed {key[1]}: {status}")
        bar.update()

    try:
        doc = run_sweep(cfg, out, sets, seeds, zip_=args.zip, workers=args.workers,
                        scheduler=args.scheduler, dt=args.dt,
                        options=Options(args.slice_dmax, args.slice_dmax, args.slice_dmax),
                        progress=progress)
    finally:
        bar.close()
    complete = all(st == "complete" for p in doc["points"] for st in p["status"].values())
    print(f"wrote {out / FILE_JSON} and {out / FILE_CSV} ({n_points} points x "
          f"{args.seeds} piles)")
    return 0 if complete else 1
