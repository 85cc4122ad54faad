"""Cross-validation of the LAMMPS backend on a paper-size pile: a native pile at rest,
springs dropped, relaxed, gravity-reduced and relaxed again on both engines.

Run from the repository root::

    .venv/bin/python benchmarks/lammps_xval.py --out /tmp/xval            # paper, dt 3.16e-6
    .venv/bin/python benchmarks/lammps_xval.py --config configs/small.toml --out /tmp/xs

The native pile is deposited by ``diskpile run`` into ``OUT/pile`` (reused when present);
the agreement figures of :func:`diskpile.lammps.xval.compare` are printed as JSON and
written to ``OUT/xval.json``. docs/lammps.md quotes them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from diskpile import config
from diskpile.analysis import Options
from diskpile.runfile import atomic_write_text
from diskpile.lammps.xval import compare, run_both
from diskpile.protocol import Experiment

PAPER = Path(__file__).resolve().parent.parent / "configs" / "paper.toml"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=PAPER)
    ap.add_argument("--dt", type=float, default=3.16e-6, help="time step [s]")
    ap.add_argument("--slice-dmax", type=float, default=1.5)
    ap.add_argument("--np", type=int, default=1)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    cfg = config.load(args.config)
    cfg = dataclasses.replace(cfg, integration=dataclasses.replace(cfg.integration,
                                                                   dt=args.dt))
    pile = Experiment(cfg, args.out / "pile", quiet=True).run()
    t0 = time.perf_counter()
    native, lammps = run_both(cfg, pile.stages["before"].state, args.out, np_=args.np)
    wall = time.perf_counter() - t0
    w = args.slice_dmax
    figures = compare(native, lammps, Options(w, w, w))
    figures.update(config=str(args.config), dt=args.dt, n=cfg.particles.n, np=args.np,
                   wall_s=wall)
    text = json.dumps(figures, indent=2)
    atomic_write_text(args.out / "xval.json", text + "\n")
    print(text)


if __name__ == "__main__":
    main()
