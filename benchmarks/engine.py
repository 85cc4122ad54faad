"""Benchmark of the native engine: particle-steps per second on static piles.

Run from the repository root::

    .venv/bin/python benchmarks/engine.py                      # print the table
    .venv/bin/python benchmarks/engine.py --write BENCHMARKS.md  # and record it

Two static piles (Table-1 law, bidisperse 7.6/8.0 mm disks in equal numbers, areal density
1060 * 0.006 kg/m^2, g = 10 m/s^2, about 20 layers): 495 disks in a box 25 D_max = 0.2 m
wide, and 10,000 disks in a box 500 D_max = 4 m wide. Each is built as a hex-like stack
of randomly sized disks, settled to rest at a 10x larger dt, checked (max speed and
unbalanced-force ratio) and cached under ``benchmarks/.cache/``. ``Engine.step`` is then
timed at the paper's dt = 3.16e-7 s with 1 and 2 threads, the variants alternating,
and the medians over the repetitions are reported.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from diskpile.box import Box
from diskpile.diagnostics import diagnostics
from diskpile.native import Engine
from diskpile.law import ContactLaw
from diskpile.state import ContactForces, Neighbors, State, disks

HERE = Path(__file__).resolve().parent
CACHE = HERE / ".cache"
#: bump when the pile recipe changes, so stale caches are not reused
RECIPE = 1

R_BIG, R_SMALL = 0.0040, 0.0038
AREAL = 1060.0 * 0.006
G = 10.0
DT = 3.16e-7
SETTLE_DT = 3.16e-6
LAYERS = 20

SECTION_START = "<!-- bench:engine:start -->"
SECTION_END = "<!-- bench:engine:end -->"


# -- piles --------------------------------------------------------------------------------
def hex_stack(n: int, per_row: int, seed: int) -> State:
    """n disks on a hex lattice of pitch D_max, ``per_row`` to a row, sizes shuffled."""
    d = 2 * R_BIG
    rng = np.random.default_rng(seed)
    radius = np.where(np.arange(n) % 2 == 0, R_BIG, R_SMALL)
    rng.shuffle(radius)
    k = np.arange(n)
    row, col = k // per_row, k % per_row
    x = (col + 0.5 + 0.5 * (row % 2)) * d
    y = R_BIG + row * d * np.sqrt(3) / 2 * 1.001
    return disks(Box(per_row * d), np.stack([x, y], axis=1), radius, AREAL)


def settle(st: State, threads: int, log) -> State:
    """Settle under gravity at SETTLE_DT until at rest, then check it is static.

    Disks on the base without side contacts roll freely (no rolling resistance) and keep
    rattling for a long time, so after a first fall the velocities are zeroed every
    5,000 steps (a quench), and the pile is then left alone for 20,000 steps."""
    law = ContactLaw()
    eng = Engine(st, law, dt=SETTLE_DT, gravity=G, threads=threads)
    eng.advance(60_000)
    for k in range(60):
        s = eng.state()
        d = diagnostics(s, law, G)
        if k % 5 == 0:
            log(f"    settle: step {d.step}, max speed {d.max_speed:.2e} m/s, "
                f"unbalanced {d.unbalanced:.2e}")
        if d.max_speed < 1e-6 and d.unbalanced < 1e-5:
            break
        s = s.replace(vel=np.zeros_like(s.vel), omega=np.zeros_like(s.omega))
        eng = Engine(s, law, dt=SETTLE_DT, gravity=G, threads=threads)
        eng.advance(5_000)
    eng.advance(20_000)
    return eng.state()


def _save(path: Path, s: State):
    nb, c = s.neighbors, s.contacts
    np.savez(path, recipe=RECIPE, width=s.box.width, pos=s.pos, image=s.image, vel=s.vel,
             theta=s.theta, omega=s.omega, radius=s.radius, mass=s.mass,
             inertia=s.inertia, force=s.force, torque=s.torque, pairs=nb.pairs,
             shift=nb.shift, xi=nb.xi, xi_base=nb.xi_base, ref_pos=nb.ref_pos,
             skin=nb.skin, fn=c.fn, ft=c.ft, fn_base=c.fn_base, ft_base=c.ft_base,
             time=s.time, step=s.step)


def _load(path: Path) -> State | None:
    try:
        z = np.load(path)
        if int(z["recipe"]) != RECIPE:
            return None
        a = {k: z[k] for k in z.files}
    except (OSError, KeyError, ValueError):
        return None
    return State(box=Box(float(a["width"])), pos=a["pos"], image=a["image"], vel=a["vel"],
                 theta=a["theta"], omega=a["omega"], radius=a["radius"], mass=a["mass"],
                 inertia=a["inertia"], force=a["force"], torque=a["torque"],
                 neighbors=Neighbors(a["pairs"], a["shift"], a["xi"], a["xi_base"],
                                     a["ref_pos"], float(a["skin"])),
                 contacts=ContactForces(a["fn"], a["ft"], a["fn_base"], a["ft_base"]),
                 time=float(a["time"]), step=int(a["step"]))


def pile(n: int, log) -> State:
    """The settled static pile of n disks (from the cache when there)."""
    per_row = -(-n // LAYERS) if n > 1000 else 25
    path = CACHE / f"pile_{n}_r{RECIPE}.npz"
    st = _load(path) if path.exists() else None
    if st is None:
        log(f"  building and settling the {n}-disk pile (cached afterwards in {path})")
        t0 = time.perf_counter()
        st = settle(hex_stack(n, per_row, seed=n), threads=min(2, os.cpu_count() or 1),
                    log=log)
        CACHE.mkdir(exist_ok=True)
        _save(path, st)
        log(f"  settled in {time.perf_counter() - t0:.0f} s")
    d = diagnostics(st, ContactLaw(), G)
    if not (d.max_speed < 1e-4 and d.unbalanced < 1e-3):
        raise SystemExit(f"the {n}-disk pile is not static: max speed {d.max_speed:.2e} "
                         f"m/s, unbalanced {d.unbalanced:.2e}")
    return st


# -- timing -------------------------------------------------------------------------------
def time_steps(st: State, threads: int, steps: int) -> float:
    """Particle-steps per second of ``Engine.advance(steps)`` (engine built and warmed up
    outside the timed region)."""
    eng = Engine(st, ContactLaw(), dt=DT, gravity=G, threads=threads)
    eng.advance(50)
    t0 = time.perf_counter()
    eng.advance(steps)
    return st.n * steps / (time.perf_counter() - t0)


def bench(st: State, threads_list, steps: int, reps: int):
    """{threads: [rates]} with the thread counts alternating rep by rep."""
    out = {t: [] for t in threads_list}
    for _ in range(reps):
        for t in threads_list:
            out[t].append(time_steps(st, t, steps))
    return out


def pile_facts(st: State) -> dict:
    d = diagnostics(st, ContactLaw(), G)
    eng = Engine(st, ContactLaw(), DT)
    eng.advance(1)          # the list the timed steps use (its skin sized to the pile at rest)
    return {"disks": st.n, "contacts": d.contacts, "base": d.base_contacts,
            "pairs": len(eng.state().neighbors.pairs), "skin": eng.skin,
            "width": st.box.width, "max_speed": d.max_speed, "unbalanced": d.unbalanced}


# -- report -------------------------------------------------------------------------------
def machine() -> str:
    model = platform.processor() or "?"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        m = re.search(r"Model name:\s*(.+)", out)
        model = m.group(1).strip() if m else model
    except (OSError, subprocess.CalledProcessError):
        pass
    return f"{model}, {os.cpu_count()} logical CPUs"


def report(results, facts, command: str, reps: int) -> str:
    lines = [SECTION_START, "## Engine throughput (`benchmarks/engine.py`)", "",
             f"- command: `{command}`",
             f"- date: {datetime.date.today().isoformat()}",
             f"- machine: {machine()}; Python {platform.python_version()}, "
             f"numba {numba.__version__}, numpy {np.__version__}",
             f"- dt = {DT:g} s, Table-1 law, g = {G:g} m/s^2; medians of {reps} "
             "repetitions, thread counts alternating", "",
             "| pile | contacts (base) | listed pairs | skin [mm] | threads | "
             "M particle-steps/s (median) | min - max | 2/1 threads |",
             "|---|---|---|---|---|---|---|---|"]
    for n, res in results.items():
        f = facts[n]
        med = {t: float(np.median(r)) for t, r in res.items()}
        for t, r in res.items():
            ratio = f"{med[t] / med[1]:.2f}x" if t != 1 and 1 in med else ""
            lines.append(f"| {n} disks, {f['width']:.2g} m | {f['contacts']} ({f['base']}) "
                         f"| {f['pairs']} | {1e3 * f['skin']:.2g} | {t} | "
                         f"**{med[t] / 1e6:.1f}** | {min(r) / 1e6:.1f} - {max(r) / 1e6:.1f} "
                         f"| {ratio} |")
    lines += ["", "Piles at rest: " + "; ".join(
        f"{n} disks max speed {f['max_speed']:.1e} m/s, unbalanced force ratio "
        f"{f['unbalanced']:.1e}" for n, f in facts.items()) + ".", SECTION_END]
    return "\n".join(lines)


def write_section(path: Path, text: str, start: str = SECTION_START, end: str = SECTION_END):
    """Replace the section between the ``start`` and ``end`` markers of ``path`` by
    ``text`` (which includes them), or append it."""
    old = path.read_text() if path.exists() else "# Benchmarks\n"
    if start in old and end in old:
        a = old.index(start)
        b = old.index(end) + len(end)
        new = old[:a] + text + old[b:]
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    path.write_text(new)


def emit(text: str, path, start: str = SECTION_START, end: str = SECTION_END):
    """Print the section ``text`` (its markers included) and, with a ``path`` (a file
    name, or None), write it there (:func:`write_section`)."""
    print(text)
    if path:
        write_section(Path(path), text, start, end)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", metavar="FILE", help="write/replace the section in FILE")
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="the small pile only")
    args = ap.parse_args(argv)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    threads = [1, 2] if (os.cpu_count() or 1) >= 2 else [1]
    plan = {495: 20_000} if args.quick else {495: 20_000, 10_000: 1_000}
    results, facts = {}, {}
    for n, steps in plan.items():
        st = pile(n, log)
        facts[n] = pile_facts(st)
        log(f"  timing {n} disks: {steps} steps x {args.reps} reps x threads {threads}")
        results[n] = bench(st, threads, steps, args.reps)
    exe = os.path.relpath(sys.executable) if sys.executable.startswith(os.getcwd()) \
        else sys.executable
    command = shlex.join([exe, os.path.relpath(__file__)] + sys.argv[1:])
    emit(report(results, facts, command, args.reps), args.write)


if __name__ == "__main__":
    main()
