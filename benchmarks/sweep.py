"""Benchmark of `diskpile sweep`: piles per hour on local workers, and the overhead of a
Dask cluster per pile against the local process pool on the same sweep.

Run from the repository root::

    .venv/bin/python benchmarks/sweep.py                          # print the table
    .venv/bin/python benchmarks/sweep.py --write BENCHMARKS.md    # and record it
    .venv/bin/python benchmarks/sweep.py --paper results/friction  # and the study's rate

Each repetition runs the same sweep (``--piles`` piles of ``--config``, 2 points) into a
fresh temporary folder, alternately on ``--workers`` local processes and on a local Dask
cluster of as many single-threaded worker processes (``distributed.LocalCluster``, started
once before the repetitions and timed apart); the overhead per pile is the difference of
the medians over the piles. With ``--paper DIR`` the rate of a finished study's sweep (its
friction.json: piles and wall time) is quoted beside it.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shlex
import statistics
import sys
import tempfile
import time
from pathlib import Path

from engine import emit, machine

from diskpile.analysis import Options
from diskpile.config import load
from diskpile.sweep import parse_set, run_sweep

HERE = Path(__file__).resolve().parent
SMALL = HERE.parent / "configs" / "small.toml"
START, END = "<!-- bench:sweep:start -->", "<!-- bench:sweep:end -->"
OPTS = Options(0.75, 0.75, 0.75)


def once(cfg, piles: int, workers: int, scheduler: str | None) -> float:
    """Wall seconds of one sweep of ``piles`` piles (2 points) in a fresh folder."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_sweep(cfg, tmp, [parse_set("contact.mu=0.2,0.4")], range(1, piles // 2 + 1),
                  workers=workers, scheduler=scheduler, options=OPTS)
        return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=SMALL)
    ap.add_argument("--piles", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--paper", type=Path, default=None,
                    help="a finished friction study's folder (friction.json)")
    ap.add_argument("--write", type=Path, help="record the table in this Markdown file")
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    cfg = load(args.config)
    once(cfg, 2, 1, None)                                  # numba's cache warm
    t0 = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        start = time.perf_counter() - t0
        local, dask = [], []
        for rep in range(args.reps):
            local.append(once(cfg, args.piles, args.workers, None))
            dask.append(once(cfg, args.piles, args.workers, cluster.scheduler_address))
            print(f"rep {rep}: local {local[-1]:.1f} s, dask {dask[-1]:.1f} s", file=sys.stderr)
    ml, md = statistics.median(local), statistics.median(dask)
    lines = [START, "## Sweeps (`benchmarks/sweep.py`)", "",
             f"- command: `{shlex.join(['python', 'benchmarks/sweep.py', *sys.argv[1:]])}`",
             f"- date: {datetime.date.today().isoformat()}; machine: {machine()}",
             f"- {args.piles} piles of `{args.config.name}` (2 points), {args.reps} "
             f"alternating repetitions, medians; {args.workers} workers each way; the Dask "
             f"cluster (LocalCluster, {args.workers} single-threaded worker processes) "
             f"started in {start:.1f} s before the repetitions", "",
             "| executor | sweep wall [s] (median) | min - max | piles per hour | s per pile |",
             "|---|---|---|---|---|"]
    for name, ts, m in (("local process pool", local, ml), ("Dask LocalCluster", dask, md)):
        lines.append(f"| {name} | {m:.1f} | {min(ts):.1f} - {max(ts):.1f} | "
                     f"{3600 * args.piles / m:.0f} | {m / args.piles:.2f} |")
    lines += ["", f"Dask - local: {(md - ml) / args.piles:+.2f} s per pile "
              f"({100 * (md / ml - 1):+.0f} % of the local pool's wall time on these "
              f"{ml / args.piles * args.workers:.1f} s piles). The local pool spawns its "
              "workers in every sweep (each imports diskpile and loads numba's cache); the "
              "Dask workers were started once with the cluster, so a negative difference is "
              "that start-up, and Dask's own cost per task (submit, schedule, return the "
              "results) is below it."]
    if args.paper is not None:
        meta = json.loads((args.paper / "friction.json").read_text())["meta"]
        lines += ["", f"The paper's pile (495 disks, dt 3.16e-6 s, analysis with the theory "
                  f"ladder included): `{meta['command']}` ran {meta['piles']} piles in "
                  f"{meta['wall_s'] / 60:.1f} min on {meta['workers']}: "
                  f"{3600 * meta['piles'] / meta['wall_s']:.0f} piles per hour "
                  f"({meta['date'][:10]})."]
    emit("\n".join(lines + [END]), args.write, START, END)


if __name__ == "__main__":
    main()
