"""LAMMPS stepping speed of a large pile at rest, on 1 or more MPI ranks, in a minute.

The rest state of a finished run, tiled k times along x (``lammps_analysis.tile``: still
at rest), has its springs dropped and is relaxed on LAMMPS for ``--time`` seconds of
simulated time with rest bounds that cannot be met, so every rank count runs the same
number of steps. Run from the repository root::

    .venv/bin/python benchmarks/lammps_throughput.py RUN.h5 --tiles 10 --np 1 2

Printed per rank count: disks, steps, wall time, steps/s and atom-steps/s.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time

from lammps_analysis import tile

from diskpile import config
from diskpile.runfile import load_run
from diskpile.lammps import LammpsExperiment


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a complete run file")
    ap.add_argument("--tiles", type=int, default=10)
    ap.add_argument("--np", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--time", type=float, default=0.05, help="simulated time [s]")
    args = ap.parse_args(argv)
    run = load_run(args.run)
    cfg = config.loads(run.config)
    start = tile(run.stages["before"].state, args.tiles)
    cfg = dataclasses.replace(
        cfg, particles=dataclasses.replace(cfg.particles, n=start.n),
        box=dataclasses.replace(cfg.box, width_dmax=cfg.box.width_dmax * args.tiles),
        relax=dataclasses.replace(cfg.relax, unbalanced=1e-300, max_time=args.time))
    print("| disks | ranks | steps | wall [s] | steps/s | M atom-steps/s |")
    print("|---|---|---|---|---|---|")
    for np_ in args.np:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            out = LammpsExperiment(cfg, tmp, ("relax",), start=start, np_=np_,
                                   quiet=True).run()
            wall = time.perf_counter() - t0
            r = out.progress["results"]["relax"]
            rate = r["steps"] / r["wall_time"]
            print(f"| {start.n:,} | {np_} | {r['steps']:,} | {wall:.1f} | {rate:.0f} | "
                  f"{rate * start.n / 1e6:.2f} |", flush=True)


if __name__ == "__main__":
    main()
