"""diskpile against LAMMPS and YADE: the same static pile, stepped side by side.

Run from the repository root (``make bench-peers`` does the full run and writes
BENCHMARKS.md)::

    .venv/bin/python benchmarks/peers/run.py                            # print the table
    .venv/bin/python benchmarks/peers/run.py --write BENCHMARKS.md        # and record it
    .venv/bin/python benchmarks/peers/run.py --sizes 495 --steps 2000 --reps 2   # smoke
    .venv/bin/python benchmarks/peers/run.py --paper --write BENCHMARKS.md  # item 2

The settled 495- and 10,000-disk piles of ``benchmarks/engine.py`` (cached under
``benchmarks/.cache/``) are stepped at dt = 3.16e-7 s with the Table-1 law (kn 1.27e4 N/m,
kt 2.54e3 N/m, eta_n = eta_t = 1 kg/s, mu = mu_base = 0.4), masses of 6 mm disks of
density 1060, I = m r^2 / 2, g = 10, periodic in x, flat base at y = 0, on

* diskpile: ``Engine.step`` (``native.py``), 1 or 2 threads;
* LAMMPS: ``pair_style granular`` hooke / linear_history / damping velocity, ``fix
  wall/gran``, ``fix nve/sphere disc``, 2D (``lmp_peer.py``), 1 or 2 MPI ranks; and, as a
  user after speed would run it, ``pair_style gran/hooke/history`` (mass-scaled dashpot:
  the mapping in ``lmp_peer.py``), also with the ``/omp`` styles ("LAMMPS hooke",
  "LAMMPS hooke/omp");
* YADE: spheres with ``blockedDOFs='zXY'``, ``ViscElMat`` with explicit kn, ks, cn, cs,
  ``NewtonIntegrator(damping=0)``, a periodic cell (``yade_peer.py``, ``yade_script.py``),
  1 or 2 OpenMP threads.

Each run has a warm-up at the benchmark dt, then the at-rest check (vertical base reaction
= weight within 1e-3, the same touching contacts as diskpile's pile within 1 %), then the
timed steps (only those: LAMMPS's "Loop time" of the last ``run``, YADE's
``O.run(N, True)``, diskpile's ``Engine.advance(N)``). The engines alternate run by run
(A B C A B C ...); medians over the repetitions. Each engine's timed runs last about the
same wall time (``--seconds``, default 1.5 s): a first, uncounted run of ``--steps``
steps calibrates each engine's step count (never below ``--steps``), so that a fast
engine's runs are not a fraction of a slow one's and sample the host's moments alike
(with one count for all, diskpile's runs were 0.2 s beside LAMMPS's 1-2 s, and on a
loaded VM their spread was twice LAMMPS's). A peer that is missing, fails or fails
the check is reported with the reason, never left out.

``--paper`` times the whole protocol of a config (``diskpile run CONFIG`` against
``diskpile run CONFIG --backend lammps``) instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lmp_peer
import native
import numpy as np
import yade_peer
from common import DT, PeerError, config_for
from engine import emit, machine, pile, pile_facts

from diskpile import config
from diskpile.runfile import RunFileError, load_run
from diskpile.lammps import LammpsError, command_line

ROOT = Path(__file__).resolve().parents[2]
ENGINES = {"diskpile": native, "LAMMPS": lmp_peer.GRANULAR, "LAMMPS hooke": lmp_peer.HOOKE,
           "LAMMPS hooke/omp": lmp_peer.HOOKE_OMP, "YADE": yade_peer}
DEFAULT_STEPS = {495: 20_000, 10_000: 1_000}
#: at-rest check: |base reaction / weight - 1| and contacts relative to diskpile's pile
#: (a 2 % margin on the contacts: LAMMPS settles the positions back to rest with its own
#: dashpot, and the mass-scaled one of gran/hooke/history leaves ~1 % more contacts)
REST_BASE, REST_CONTACTS = 1e-3, 0.02
START, END = "<!-- bench:peers:start -->", "<!-- bench:peers:end -->"
PAPER_START, PAPER_END = "<!-- bench:peers-paper:start -->", "<!-- bench:peers-paper:end -->"


def log(msg):
    print(msg, file=sys.stderr, flush=True)


def load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def versions() -> dict:
    """Engine versions (a missing engine: its absence)."""
    out = {"diskpile": f"numba engine, Python {platform.python_version()}"}
    try:
        text = subprocess.run([command_line(1)[-1], "-h"], capture_output=True, text=True,
                              check=False, timeout=60).stdout
        m = re.search(r"Large-scale Atomic/Molecular Massively Parallel Simulator - (.+)",
                      text)
        out["LAMMPS"] = m.group(1).strip() if m else "version unknown"
    except (OSError, subprocess.SubprocessError, LammpsError) as err:
        out["LAMMPS"] = f"not available ({err})"
    for name in ENGINES:
        if name.startswith("LAMMPS "):
            out[name] = f"{out['LAMMPS']}, {ENGINES[name].name}"
    out["LAMMPS"] += ", granular"
    try:
        text = subprocess.run(["yade", "--version"], capture_output=True, text=True,
                              check=False, stdin=subprocess.DEVNULL, timeout=60).stdout
        m = re.search(r"Yade version:\s*(\S+)", text)
        out["YADE"] = m.group(1) if m else "version unknown"
    except (OSError, subprocess.SubprocessError) as err:
        out["YADE"] = f"not available ({err})"
    return out


def at_rest(r, contacts: int) -> str | None:
    """Why a run's check fails, or None."""
    rel = r.base / r.weight - 1.0
    if abs(rel) > REST_BASE or abs(r.contacts - contacts) > REST_CONTACTS * contacts:
        return (f"not the same pile at rest: base reaction / weight - 1 = {rel:.1e}, "
                f"{r.contacts} contacts (diskpile's pile: {contacts})")
    return None


def bench(n: int, steps: int, warmup: int, cores_list, reps: int, engines, work: Path,
          seconds: float):
    """The pile's contacts and {(engine, cores): {"runs": [Result], "steps": int, "error":
    str | None}}: ``reps`` timed runs of each engine of "steps" steps each, that count
    calibrated by a first run of ``steps`` steps to last ``seconds`` [s] (at least
    ``steps``)."""
    st = pile(n, log)
    contacts = pile_facts(st)["contacts"]
    preps, out = {}, {}
    for name in engines:
        t0 = time.perf_counter()
        error = None
        try:
            preps[name] = ENGINES[name].prepare(st, work / f"{name}_{n}")
            log(f"  {name}: {n}-disk pile prepared in {time.perf_counter() - t0:.1f} s")
        except (PeerError, OSError) as err:
            error = str(err)
            log(f"  {name}: {err}")
        for c in cores_list:
            out[name, c] = {"runs": [], "steps": steps, "error": error}
    for rep in range(reps + 1):        # rep 0: the calibration, not counted
        for c in cores_list:
            for name in engines:
                cell = out[name, c]
                if cell["error"]:
                    continue
                try:
                    r = ENGINES[name].run(preps[name], c, warmup, cell["steps"])
                except (PeerError, OSError) as err:
                    cell["error"] = str(err)
                    log(f"  {name}, {c} cores: {err}")
                    continue
                bad = at_rest(r, contacts)
                log(f"  rep {rep}/{reps}, {n} disks, {c} cores, {name}: {r.wall:.3f} s, "
                    f"{cell['steps']:,} steps, {n * cell['steps'] / r.wall / 1e6:.2f} M "
                    f"p-steps/s; at rest: base/weight-1 {r.base / r.weight - 1:+.1e}, "
                    f"{r.contacts} contacts" + (f" -- {bad}" if bad else ""))
                if bad:
                    cell["error"] = bad
                elif rep == 0:
                    cell["steps"] = max(steps, round(seconds * steps / max(r.wall, 1e-9)))
                else:
                    cell["runs"].append(r)
    return contacts, out


def table(results) -> list[str]:
    lines = [("| disks (contacts) | cores | engine | at rest: base/weight - 1, contacts "
              "| wall [s] (steps) | M particle-steps/s, median (min - max) "
              "| diskpile / engine |"),
             "|---|---|---|---|---|---|---|"]
    for n, (contacts, res) in results.items():
        med = {}
        for (name, c), cell in res.items():
            if cell["runs"] and not cell["error"]:
                med[name, c] = float(np.median([n * cell["steps"] / r.wall
                                                for r in cell["runs"]]))
        order = sorted(res.items(), key=lambda kv: (kv[0][1], list(ENGINES).index(kv[0][0])))
        for (name, c), cell in order:
            runs = cell["runs"]
            rest = (f"{runs[0].base / runs[0].weight - 1:+.1e}, {runs[0].contacts}"
                    if runs else "-")
            if cell["error"]:
                lines.append(f"| {n} ({contacts}) | {c} | {name} | {rest} | - | "
                             f"**failed**: {cell['error']} | - |")
                continue
            steps = cell["steps"]
            rates = [n * steps / r.wall for r in runs]
            wall = float(np.median([r.wall for r in runs]))
            ratio = (f"**{med['diskpile', c] / med[name, c]:.1f}x**"
                     if name != "diskpile" and ("diskpile", c) in med else "")
            lines.append(f"| {n} ({contacts}) | {c} | {name} | {rest} | {wall:.3g} "
                         f"({steps:,}) | **{med[name, c] / 1e6:.2f}** ({min(rates) / 1e6:.2f} "
                         f"- {max(rates) / 1e6:.2f}) | {ratio} |")
    return lines


def header(title: str, command: str, loads) -> list[str]:
    return [f"## {title}", "", f"- command: `{command}`",
            f"- date: {datetime.date.today().isoformat()}",
            (f"- machine: {machine()}; load average (1 min) {loads[0]} at the start, "
            f"{loads[1]} at the end")]


def neighbour_settings(cfg: config.RunConfig) -> str:
    """The table's line on the neighbour lists: one skin for every engine, that of ``cfg``
    (:func:`common.config_for` of a pile: where every engine takes its skin from)."""
    return (f"- neighbour lists: every engine at a Verlet skin of {1e3 * cfg.skin_min:.2g} mm "
            f"({cfg.integration.skin_min_dmax:g} D_max, the skin diskpile sizes for a pile at "
            "rest; LAMMPS is faster with it than with 0.1 D_max); LAMMPS `neigh_modify delay 0 "
            "every 1 check yes`, YADE `InsertionSortCollider(verletDist = skin / 2)`, "
            "diskpile a rebuild when a disk has moved skin / 2")


def static(args, command: str) -> str:
    steps_of = dict(zip(args.sizes, args.steps)) if args.steps else DEFAULT_STEPS
    warmup_of = {n: args.warmup or max(200, steps_of[n] // 10) for n in args.sizes}
    results, loads = {}, [load()]
    with tempfile.TemporaryDirectory(prefix="peers-") as tmp:
        for n in args.sizes:
            log(f"{n} disks: {steps_of[n]} steps after {warmup_of[n]} warm-up, "
                f"{args.reps} reps, cores {args.cores}, {', '.join(args.engines)}")
            contacts, res = bench(n, steps_of[n], warmup_of[n], args.cores, args.reps,
                                  args.engines, Path(tmp), args.seconds)
            results[n] = (contacts, res)
    loads.append(load())
    ver = versions()
    lines = [START, *header("diskpile against LAMMPS and YADE: the same static pile "
                            "(`benchmarks/peers/run.py`)", command, loads),
             "- engines: " + "; ".join(f"{k}: {ver[k]}" for k in args.engines),
             f"- dt = {DT:g} s, Table-1 law; medians of {args.reps} repetitions, engines "
             f"alternating (A B C A B C ...), each engine's runs ~{args.seconds:g} s long "
             "(its steps calibrated by a first, uncounted run); warm-up "
             + ", ".join(f"{warmup_of[n]:,}" for n in args.sizes) + " steps; cores = "
             "diskpile threads, LAMMPS MPI ranks, YADE OpenMP threads",
             neighbour_settings(config_for(pile(args.sizes[0], log))),
             ("- at rest: after the warm-up, the vertical base reaction / total weight - 1 "
             f"(limit {REST_BASE:g}) and the touching contacts, base included (limit "
             f"{REST_CONTACTS:.0%} of diskpile's pile), first repetition"), "",
             *table(results), "",
             ("The same pile: diskpile and YADE step the cached pile with its springs (YADE's "
             "elastic shear forces set from them); LAMMPS cannot load springs, so it settles "
             "the same positions back to rest itself (`lmp_peer.py`) and steps its restart. "
             "Residual differences of the laws: `docs/performance.md`."), END]
    return "\n".join(lines)


def paper(args, command: str) -> str:
    """The whole protocol of ``args.paper_config`` on diskpile and on the LAMMPS backend."""
    cfg = config.load(args.paper_config)
    if args.paper_dt:
        cfg = dataclasses.replace(cfg, integration=dataclasses.replace(cfg.integration,
                                                                       dt=args.paper_dt))
    loads, rows = [load()], []
    with tempfile.TemporaryDirectory(prefix="peers-paper-") as tmp:
        path = Path(tmp) / "config.toml"
        path.write_text(config.dumps(cfg))
        exe = Path(sys.executable).parent / "diskpile"
        for name, extra in (("diskpile", []), ("LAMMPS backend", ["--backend", "lammps",
                                                                   "--np", "1"])):
            out = Path(tmp) / name.split()[0]
            cmd = [str(exe), "run", str(path), "--out", str(out), "--quiet", *extra]
            log(f"  {name}: {shlex.join(cmd)}")
            t0 = time.perf_counter()
            p = subprocess.run(cmd, capture_output=True, text=True, check=False)
            wall = time.perf_counter() - t0
            tail = " ".join((p.stdout + p.stderr).split())[-300:]
            status = "at rest" if p.returncode == 0 else (
                "not at rest" if p.returncode == 1 else
                f"**failed** (exit {p.returncode}): {tail}")
            try:
                results = load_run(out / "run.h5").progress["results"].values()
                steps = sum(r["steps"] for r in results)
            except (RunFileError, KeyError):
                steps = 0
            log(f"  {name}: {wall:.1f} s, {steps:,} steps, {status}")
            rows.append((name, wall, steps, status, p.returncode in (0, 1)))
    loads.append(load())
    ratio = (f"LAMMPS / diskpile: **{rows[1][1] / rows[0][1]:.1f}x** end to end, "
             f"**{rows[1][1] / rows[1][2] / (rows[0][1] / rows[0][2]):.1f}x** per step (the "
             "two runs take different steps: deposition is chaotic, docs/lammps.md)."
             if rows[0][4] and rows[1][4] and rows[0][2] and rows[1][2] else
             "No ratio: a run failed.")
    lines = [PAPER_START, *header("The whole paper protocol: diskpile against its LAMMPS "
                                  "backend (`benchmarks/peers/run.py --paper`)", command,
                                  loads),
             (f"- config: `{args.paper_config}`, dt = {cfg.integration.dt:g} s, seed "
             f"{cfg.seed}, {cfg.particles.n} disks; 1 thread / 1 MPI rank; wall time of "
             "`diskpile run` end to end (deposit, relax, perturb, relax again)"), "",
             "| engine | wall [s] | steps | steps/s | status |", "|---|---|---|---|---|",
             *[f"| {name} | {wall:.1f} | {steps:,} | {steps / wall:,.0f} | {status} |"
               for name, wall, steps, status, _ in rows], "",
             ratio, PAPER_END]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", metavar="FILE", help="write/replace the section in FILE")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(DEFAULT_STEPS),
                    choices=list(DEFAULT_STEPS))
    ap.add_argument("--steps", type=int, nargs="+",
                    help="steps of the calibration run and the fewest timed, one per size "
                         "(default 20,000 at 495, 1,000 at 10,000)")
    ap.add_argument("--warmup", type=int, help="warm-up steps (default steps/10, >= 200)")
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--seconds", type=float, default=1.5,
                    help="wall time of each engine's timed runs [s] (default 1.5): the "
                         "steps are calibrated per engine, at least --steps")
    ap.add_argument("--cores", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--engines", nargs="+", default=list(ENGINES), choices=list(ENGINES))
    ap.add_argument("--paper", action="store_true",
                    help="time the whole protocol instead (diskpile vs --backend lammps)")
    ap.add_argument("--paper-config", default="configs/paper.toml")
    ap.add_argument("--paper-dt", type=float, help="override integration.dt (a quick check)")
    args = ap.parse_args(argv)
    if args.steps and len(args.steps) != len(args.sizes):
        ap.error("--steps takes one value per size")
    if "diskpile" not in args.engines:
        ap.error("--engines must include diskpile (the reference of the check and ratios)")
    command = shlex.join([os.path.relpath(sys.executable) if sys.executable.startswith(
        str(ROOT)) else sys.executable, os.path.relpath(__file__), *sys.argv[1:]])
    text = paper(args, command) if args.paper else static(args, command)
    emit(text, args.write, *((PAPER_START, PAPER_END) if args.paper else (START, END)))


if __name__ == "__main__":
    main()
