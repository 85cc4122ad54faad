"""Does dt = 3.16e-6 s give the paper-dt increments? Runs the paper pile at the large dt for
several seeds (the scatter between piles) and compares with the same seed(s) at the
paper's dt.

    .venv/bin/python benchmarks/dt_check.py --seeds 4 [--paper-run RUN.h5 ...]
        [--write BENCHMARKS.md]

Without --paper-run the paper-dt runs of the first seed are made too (~3.5 min each).
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import tempfile
from pathlib import Path

import numpy as np
from engine import emit

from diskpile import config
from diskpile.analysis import analyse
from diskpile.runfile import load_run
from diskpile.protocol import Experiment
from diskpile.results import MEASURED, field

PAPER = Path(__file__).resolve().parent.parent / "configs" / "paper.toml"
#: the paper's measured numbers (diskpile.results.MEASURED), the pile's structure last
KEYS = tuple(sorted(MEASURED, key=lambda k: field(k).group == "pile"))
START, END = "<!-- bench:dt:start -->", "<!-- bench:dt:end -->"


def run(seed: int, dt: float) -> dict:
    """Analysis of the paper pile of ``seed`` at ``dt``."""
    cfg = config.load(PAPER)
    cfg = dataclasses.replace(cfg, seed=seed,
                              integration=dataclasses.replace(cfg.integration, dt=dt))
    with tempfile.TemporaryDirectory() as tmp:
        return analyse(Experiment(cfg, tmp, quiet=True).run())[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--paper-run", type=Path, action="append", default=[])
    ap.add_argument("--write", type=Path)
    args = ap.parse_args(argv)
    big = {s: run(s, 3.16e-6) for s in range(1, args.seeds + 1)}
    small = {}
    for p in args.paper_run or [None]:
        if p is None:
            small[1] = run(1, 3.16e-7)
        else:
            r = load_run(p)
            small[int(r.provenance["seed"])] = analyse(r)[0]
    lines = [START, "## Time step: 3.16e-6 s against the paper's 3.16e-7 s "
             "(`benchmarks/dt_check.py`)",
             "", f"- command: `python benchmarks/dt_check.py {shlex.join(sys.argv[1:])}`",
             f"- {args.seeds} seeds at dt = 3.16e-6 s; paper-dt seeds: {sorted(small)}", "",
             "| quantity | dt 3.16e-6: mean +- std over seeds | " +
             " | ".join(f"seed {s}: dt 3.16e-6 / 3.16e-7" for s in small) +
             " | |difference| / std |", "|---|---|" + "---|" * len(small) + "---|"]
    for k in KEYS:
        vals = np.array([big[s][k] for s in big])
        m, sd = vals.mean(), vals.std(ddof=1)
        pairs = " | ".join(f"{big[s][k]:.4g} / {small[s][k]:.4g}" for s in small if s in big)
        diff = max(abs(big[s][k] - small[s][k]) for s in small if s in big) / sd
        lines.append(f"| {k} | {m:.4g} +- {sd:.2g} | {pairs} | {diff:.2f} |")
    lines.append(END)
    emit("\n".join(lines), args.write, START, END)


if __name__ == "__main__":
    main()
