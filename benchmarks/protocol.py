"""Benchmark of the whole paper experiment: wall time of ``diskpile run`` on the paper's
configuration at the paper's dt (3.16e-7 s) and at 10x that dt.

Run from the repository root::

    .venv/bin/python benchmarks/protocol.py                       # print the table
    .venv/bin/python benchmarks/protocol.py --write BENCHMARKS.md   # and record it
    .venv/bin/python benchmarks/protocol.py --dt 3.16e-6            # one dt only

Each run goes to a fresh temporary folder; the per-stage wall and simulated times are taken
from the run file.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import shlex
import sys
import tempfile
import time
from pathlib import Path

from engine import emit, machine

from diskpile import config
from diskpile.protocol import Experiment

HERE = Path(__file__).resolve().parent
PAPER = HERE.parent / "configs" / "paper.toml"
START, END = "<!-- bench:protocol:start -->", "<!-- bench:protocol:end -->"


def run_once(dt: float, threads: int):
    """Run the paper protocol at ``dt``; returns (wall seconds, Run)."""
    cfg = config.load(PAPER)
    cfg = dataclasses.replace(cfg, integration=dataclasses.replace(
        cfg.integration, dt=dt, threads=threads))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run = Experiment(cfg, tmp, quiet=True).run()
        return time.perf_counter() - t0, run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dt", type=float, action="append", help="time step(s) [s]")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--write", type=Path, help="record the table in this Markdown file")
    args = ap.parse_args(argv)
    dts = args.dt or [3.16e-7, 3.16e-6]
    rows = []
    for dt in dts:
        wall, run = run_once(dt, args.threads)
        res = run.progress["results"]
        steps = sum(r["steps"] for r in res.values())
        stages = ", ".join(f"{k} {r['sim_time']:.3g} s / {r['wall_time']:.0f} s"
                           for k, r in res.items())
        rows.append(f"| {dt:g} | {args.threads} | {run.status} | {steps:,} | **{wall:.0f}** "
                    f"| {stages} |")
        print(rows[-1], flush=True)
    command = "python benchmarks/protocol.py " + shlex.join(sys.argv[1:])
    text = "\n".join([START, "## The paper experiment end to end (`benchmarks/protocol.py`)", "",
                      f"- command: `{command}`", f"- date: {datetime.date.today().isoformat()}",
                      f"- machine: {machine()}", "- config: `configs/paper.toml` (495 disks)",
                      "", "| dt [s] | threads | status | steps | wall [s] | per stage: "
                      "simulated / wall |", "|---|---|---|---|---|---|", *rows, END])
    emit(text, args.write, START, END)


if __name__ == "__main__":
    main()
