"""Scale benchmark of the native engine: the paper's protocol on a wide pile of N disks on
T threads, with the preparation of the LAMMPS scale run (``benchmarks/lammps_scale.py``:
the same widened config, time step, check interval, layer time and fast fraction), then the
diskpile analysis of the result.

Run from the repository root; the issue's 100,000-disk pile on 2 threads, as the LAMMPS
run of BENCHMARKS.md, and a small one::

    .venv/bin/python benchmarks/native_scale.py --n 100000 --threads 2 --dt 1.3e-5 \\
        --fast-fraction 1e-3 --max-layer-time 0.15 --out runs/native100k
    .venv/bin/python benchmarks/native_scale.py --n 2000 --out /tmp/native2k   # a minute

and the scaling law of the step itself (particle-steps per second of a rest state tiled k
times in x, so 10^4 ... 10^6 disks stand in the same local structure)::

    .venv/bin/python benchmarks/native_scale.py --steps-only runs/native100k/run.h5 \\
        --tiles 1 2 5 10 --threads 2

Each layer's disks are numbered by x at release (``deposition.numbering = "x"``; the pile
is the same as in the release order, only its labels differ) unless ``--numbering
release``. The run is resumable (``diskpile run``'s checkpoints): a finished run in
``--out`` is reused and only analysed again. Printed (and written to ``OUT/scale.json``):
wall and simulated time and steps per stage, particle-steps per second of the relaxations,
the peak resident memory of the process per disk, and the analysis time.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from lammps_scale import scale_config  # noqa: E402  (the LAMMPS run's preparation)

from diskpile import config  # noqa: E402
from diskpile.analysis import Options, analyse  # noqa: E402
from diskpile.protocol import Experiment  # noqa: E402
from diskpile.runfile import atomic_write_text, load_run  # noqa: E402


def peak_rss_bytes() -> int:
    """The process's peak resident memory [B] (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def protocol(args) -> dict:
    cfg = scale_config(args.n, args.dt, args.check_every, args.fast_fraction,
                       args.max_layer_time)
    cfg = config.override(cfg, {"integration.threads": args.threads,
                                "deposition.numbering": args.numbering})
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "config.toml", config.dumps(cfg))
    t0 = time.perf_counter()
    run = Experiment(cfg, args.out, quiet=args.quiet).run()
    wall = time.perf_counter() - t0
    res = run.progress["results"]
    rest = [k for k in ("relax", "relax_after") if k in res]
    out = {"n": args.n, "threads": args.threads, "dt": args.dt, "status": run.status,
           "numbering": args.numbering,
           "check_every": cfg.relax.check_every, "width_dmax": cfg.box.width_dmax,
           "steps": sum(r["steps"] for r in res.values()), "wall_s": wall,
           "protocol_wall_s": sum(r["wall_time"] for r in res.values()),
           "relax_particle_steps_per_s": args.n * sum(res[k]["steps"] for k in rest)
           / max(sum(res[k]["wall_time"] for k in rest), 1e-9),
           "stages": {k: {"sim_time_s": r["sim_time"], "wall_s": r["wall_time"],
                          "steps": r["steps"], "status": r["status"]}
                      for k, r in res.items()}}
    out["peak_rss_bytes_run"] = peak_rss_bytes()
    if not args.no_analysis and run.status == "complete":
        t1 = time.perf_counter()
        results, _ = analyse(run, Options())
        out["analysis_s"] = time.perf_counter() - t1
        for key in ("poisson_ratio", "poisson_ratio_err", "youngs_modulus",
                    "youngs_modulus_err", "area_fraction", "contacts_per_disk"):
            out[key] = results.get(key)
    out["peak_rss_bytes"] = peak_rss_bytes()
    out["peak_rss_bytes_per_disk"] = out["peak_rss_bytes"] / args.n
    return out


def tiled_step(run_path, k: int, threads: int, steps: int, reps: int = 3) -> dict:
    """The rest state "before" of the run file ``run_path`` tiled ``k`` times in x and
    stepped on ``threads`` threads: its disks, listed pairs, and the median wall time [s]
    of ``reps`` calls of ``steps`` steps (after 50 steps of warm-up)."""
    from lammps_analysis import tile

    from diskpile.native import Engine

    src = load_run(run_path)
    cfg = config.loads(src.config)
    st = tile(src.stages["before"].state, k)
    eng = Engine(st, cfg.contact_law(), dt=cfg.integration.dt, gravity=cfg.gravity.g,
                 threads=threads)
    eng.advance(50)
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        eng.advance(steps)
        times.append(time.perf_counter() - t0)
    return {"n": st.n, "pairs": len(eng.state(copy=False).neighbors.pairs),
            "wall_s": sorted(times)[len(times) // 2]}


def steps_only(args) -> dict:
    """Particle-steps per second of the rest state "before" of ``args.steps_only``, tiled
    k times in x, for each k of ``args.tiles`` (median of three timed calls)."""
    rows = []
    for k in args.tiles:
        t = tiled_step(args.steps_only, k, args.threads, args.steps)
        rows.append({"n": t["n"], "tiles": k, "steps": args.steps, "wall_s": t["wall_s"],
                     "particle_steps_per_s": t["n"] * args.steps / t["wall_s"],
                     "pairs": t["pairs"], "peak_rss_bytes": peak_rss_bytes()})
        print(json.dumps(rows[-1]))
    return {"threads": args.threads, "source": str(args.steps_only), "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=100_000, help="disks (default 100,000)")
    ap.add_argument("--threads", type=int, default=2, help="engine threads (default 2)")
    ap.add_argument("--dt", type=float, default=1e-5, help="time step [s] (default 1e-5)")
    ap.add_argument("--check-every", type=int, default=None,
                    help="steps between rest checks (default: the paper's interval in time)")
    ap.add_argument("--fast-fraction", type=float, default=0.0,
                    help="relax.fast_fraction (default 0; the LAMMPS run used 1e-3)")
    ap.add_argument("--max-layer-time", type=float, default=None,
                    help="deposition.max_layer_time [s] (default: the paper config's)")
    ap.add_argument("--numbering", choices=("release", "x"), default="x",
                    help="deposition.numbering (default x: each layer's disks numbered by "
                         "x, 1.8x faster steps at this size; release: the paper's order)")
    ap.add_argument("--out", type=Path, help="run folder (the protocol)")
    ap.add_argument("--no-analysis", action="store_true", help="skip diskpile's analysis")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    ap.add_argument("--steps-only", type=Path, metavar="RUN_H5",
                    help="time the step on this run's rest state tiled --tiles times")
    ap.add_argument("--tiles", type=int, nargs="+", default=[1, 2, 5, 10])
    ap.add_argument("--steps", type=int, default=2000, help="timed steps (--steps-only)")
    args = ap.parse_args(argv)
    if args.steps_only is not None:
        out = steps_only(args)
        path = args.steps_only.parent / "steps.json"
    else:
        if args.out is None:
            ap.error("--out is needed for the protocol")
        out = protocol(args)
        path = args.out / "scale.json"
    text = json.dumps(out, indent=2)
    atomic_write_text(path, text + "\n")
    print(text)


if __name__ == "__main__":
    main()
