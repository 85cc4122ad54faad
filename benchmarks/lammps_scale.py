"""Scale benchmark of the LAMMPS backend: the paper's protocol on a wide pile of N disks
on MPI ranks, then the diskpile analysis of the result.

Run from the repository root; the issue's 100,000-disk pile on 2 ranks as measured in
docs/lammps.md (42 minutes on this 2-core machine), and a small one::

    .venv/bin/python benchmarks/lammps_scale.py --n 100000 --np 2 --dt 1.3e-5 \
        --fast-fraction 1e-3 --max-layer-time 0.15 --out runs/scale100k
    .venv/bin/python benchmarks/lammps_scale.py --n 2000 --np 1 --out /tmp/scale2k   # minutes

With the paper's rules (the defaults: fast fraction 0, layers up to 0.3 s) a pile this
wide takes hours: some disk of 10^5 always moves, so every layer waits its longest time
and the relaxation waits on the fastest carrying disk.

The pile keeps the paper's height (about 20 layers): the box is ``25 * N / 495`` largest
diameters wide and each layer holds as many disks as the box is wide in D_max, so the
layers are as dense as the paper's. The time step defaults to 1e-5 s (the configuration
allows up to 1/20 of the shortest contact, 1.37e-5 s) and the rest checks come every
``round(6.32e-4 s / dt)`` steps, the paper's check interval in time. Everything else is
``configs/paper.toml``. The run is resumable in the sense of ``diskpile run``: a finished
run in ``--out`` is reused and only analysed again.

Printed: wall and simulated time per stage, LAMMPS steps per second, atom-steps per second
of the relaxations, the largest resident memory of a LAMMPS rank, and the analysis time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time
from pathlib import Path

from diskpile import config
from diskpile.analysis import Options, analyse
from diskpile.runfile import atomic_write_text
from diskpile.lammps import LammpsExperiment

HERE = Path(__file__).resolve().parent
PAPER = HERE.parent / "configs" / "paper.toml"
PAPER_CHECK_TIME = 2000 * 3.16e-7   # s, the paper's check interval


def scale_config(n: int, dt: float, check_every: int | None = None,
                 fast_fraction: float = 0.0,
                 max_layer_time: float | None = None) -> config.RunConfig:
    """``configs/paper.toml`` widened to ``n`` disks at the paper's height, at ``dt`` [s],
    with ``relax.fast_fraction`` (the paper's rule bounds the fastest disk: 0) and
    ``deposition.max_layer_time`` [s] (None: the paper config's)."""
    cfg = config.load(PAPER)
    layer_time = cfg.deposition.max_layer_time if max_layer_time is None else max_layer_time
    width = 25.0 * n / 495
    every = check_every or max(1, round(PAPER_CHECK_TIME / dt))
    return dataclasses.replace(
        cfg, particles=dataclasses.replace(cfg.particles, n=n),
        box=dataclasses.replace(cfg.box, width_dmax=width),
        deposition=dataclasses.replace(cfg.deposition, per_layer=max(1, round(width)),
                                       max_layer_time=layer_time),
        integration=dataclasses.replace(cfg.integration, dt=dt),
        relax=dataclasses.replace(cfg.relax, check_every=every, fast_fraction=fast_fraction))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="disks (default 100,000)")
    ap.add_argument("--np", type=int, default=2, help="MPI ranks (default 2)")
    ap.add_argument("--dt", type=float, default=1e-5, help="time step [s] (default 1e-5)")
    ap.add_argument("--check-every", type=int, default=None,
                    help="steps between rest checks (default: the paper's interval in time)")
    ap.add_argument("--fast-fraction", type=float, default=0.0,
                    help="relax.fast_fraction: the fraction of force-carrying disks allowed "
                         "at or above relax.max_speed (default 0; 1e-4 for 10^5 disks)")
    ap.add_argument("--max-layer-time", type=float, default=None,
                    help="deposition.max_layer_time [s]: the next layer is released after "
                         "this long even if a disk of the wide pile still moves faster "
                         "than settle_speed (default: the paper config's 0.3 s)")
    ap.add_argument("--lammps-command", default=None, help="LAMMPS launcher (see docs)")
    ap.add_argument("--out", type=Path, required=True, help="run folder")
    ap.add_argument("--no-analysis", action="store_true", help="skip diskpile's analysis")
    args = ap.parse_args(argv)
    cfg = scale_config(args.n, args.dt, args.check_every, args.fast_fraction,
                       args.max_layer_time)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "config.toml", config.dumps(cfg))
    t0 = time.perf_counter()
    run = LammpsExperiment(cfg, args.out, np_=args.np, command=args.lammps_command).run()
    wall = time.perf_counter() - t0
    res = run.progress["results"]
    rest = ("relax", "relax_after")
    steps = sum(r["steps"] for r in res.values())
    lammps_wall = sum(r["wall_time"] for r in res.values())
    # the largest child (a LAMMPS rank); 0 when a finished run was only read back
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024   # MiB (Linux: KiB)
    out = {"n": args.n, "np": args.np, "dt": args.dt, "status": run.status,
           "check_every": cfg.relax.check_every, "width_dmax": cfg.box.width_dmax,
           "steps": steps, "wall_s": wall, "lammps_wall_s": lammps_wall,
           "steps_per_s": steps / lammps_wall if lammps_wall else None,
           # the relaxations move all n disks (deposition has fewer on average)
           "relax_atom_steps_per_s": args.n * sum(res[k]["steps"] for k in rest if k in res)
           / max(sum(res[k]["wall_time"] for k in rest if k in res), 1e-9),
           "max_rank_rss_mib": rss or None,
           "stages": {k: {"sim_time_s": r["sim_time"], "wall_s": r["wall_time"],
                          "steps": r["steps"], "status": r["status"]}
                      for k, r in res.items()}}
    if not args.no_analysis and run.status == "complete":
        t1 = time.perf_counter()
        results, _ = analyse(run, Options())
        out["analysis_s"] = time.perf_counter() - t1
        out["poisson_ratio"] = results["poisson_ratio"]
        out["youngs_modulus"] = results["youngs_modulus"]
    text = json.dumps(out, indent=2)
    atomic_write_text(args.out / "scale.json", text + "\n")
    print(text)


if __name__ == "__main__":
    main()
