"""Is a C kernel faster than numba's? The step loop in C, checked bit for bit and timed.

Run from the repository root::

    .venv/bin/python benchmarks/c_twin.py                    # print the table
    .venv/bin/python benchmarks/c_twin.py --write BENCHMARKS.md
    .venv/bin/pip install ziglang                            # optional: clang, via zig cc

``benchmarks/c_twin.c`` is the engine's serial step loop (``native/loop.py``) written in C
with the same operations in the same order. Each C compiler found (``gcc``, ``clang``, and
``python -m ziglang cc`` where the ``ziglang`` wheel is installed: clang with its own
LLVM) compiles it, with and without ``-mtune=skylake`` (gcc vectorizes the pair loop only
with a tuning that allows gathers; for clang it selects the hardware gathers, which
``znver3`` tuning avoids), always ``-O3 -march=native -ffp-contract=off`` (no contraction
of a * b + c: the engine's FMAs are explicit). Every build is first checked against numba's
loop on the cached pile at rest and on the same pile set moving (seeded random
velocities): the same status, steps and every array bit for bit, or the script stops. Then
the builds and numba's loop run in one process, in turns, on copies of the same arrays
(``engine.py``'s cached piles, 1 thread); the table has the medians of the times and of
the ratios to numba's in the same round.
"""

from __future__ import annotations

import argparse
import ctypes
import datetime
import importlib.util
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from engine import DT, G, emit, machine, pile

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "c_twin.c"
SECTION = ("<!-- bench:c-twin:start -->", "<!-- bench:c-twin:end -->")
FLAGS = ["-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math",
         "-shared", "-fPIC"]


def compilers() -> dict[str, list[str]]:
    """name -> command of each C compiler found."""
    found = {name: [path] for name in ("gcc", "clang") if (path := shutil.which(name))}
    if importlib.util.find_spec("ziglang") is not None:
        found["zig cc"] = [sys.executable, "-m", "ziglang", "cc", "-target", "x86_64-linux-gnu"]
    return found


def version(cmd: list[str]) -> str:
    out = subprocess.run(cmd + ["--version"], capture_output=True, text=True).stdout
    return out.splitlines()[0] if out else "?"


def builds(folder: Path) -> dict[str, ctypes.CDLL]:
    """label -> the loaded library of each compiler and tuning."""
    out = {}
    for name, cmd in compilers().items():
        for tune in ([], ["-mtune=skylake"]):
            via = " via zig cc" if name == "zig cc" else ""
            label = f"{version(cmd)}{via}, {' '.join(FLAGS[:2] + tune)}"
            lib = folder / f"twin{len(out)}.so"
            made = subprocess.run(cmd + FLAGS + tune + ["-o", str(lib), str(SOURCE)],
                                  capture_output=True, text=True)
            if made.returncode != 0:
                why = (made.stderr.strip().splitlines() or ["?"])[-1]
                raise SystemExit(f"c_twin.py: {label} could not compile {SOURCE.name}: {why}")
            out[label] = ctypes.CDLL(str(lib))
    return out


class Case:
    """An engine's arrays at a step boundary, and the calls of numba's and a C step loop
    on fresh copies of its state arrays."""

    def __init__(self, st, steps: int):
        from diskpile.law import ContactLaw
        from diskpile.native.engine import Engine

        e = Engine(st, ContactLaw(), dt=DT, gravity=G, threads=1)
        e.advance(50)
        nl, self.e, self.steps = e.nlist, e, steps
        self.idx, self.prs = nl.idx, nl.prs
        prs = nl.prs
        self.init = dict(kin=e._kin.reshape(-1), acc=e._acc.reshape(-1), xi=prs.xi,
                         fn=prs.fn, ft=prs.ft, fx=prs.fx, fy=prs.fy, over=prs.over,
                         xi_base=e._xi_base, fn_base=e._fn_base, ft_base=e._ft_base)
        self.init = {k: v.copy() for k, v in self.init.items()}
        self.ref = np.ascontiguousarray(nl.ref).reshape(-1)        # flat, as loop.advance
        self.body = np.ascontiguousarray(e._body).reshape(-1)      # passes them
        self.half_skin, self.pairs = nl.half.copy(), len(self.idx.pair_i)

    def fresh(self) -> dict:
        return {k: v.copy() for k, v in self.init.items()}

    def numba(self, a: dict):
        """numba's serial step loop on the arrays ``a``, called as the engine calls it."""
        from diskpile.native import loop

        e = self.e
        prs = self.prs._replace(**{k: a[k] for k in ("xi", "fn", "ft", "fx", "fy", "over")})
        return loop.advance(a["kin"], a["acc"], e._mass, self.idx, prs, a["xi_base"],
                            a["fn_base"], a["ft_base"], self.ref, e._height, self.body,
                            e._law, e.dt, self.half_skin, e._lim, self.steps, loop.AT_STEP,
                            False)

    def c(self, lib, a: dict):
        e, idx, prs = self.e, self.idx, self.prs
        out = np.zeros(3, np.int64)

        def p(x):
            return ctypes.c_void_p(x.ctypes.data)

        status = lib.advance(
            p(a["kin"]), p(a["acc"]), p(e._mass), p(idx.pair_i), p(idx.pair_j), p(idx.row),
            p(idx.trow), p(idx.tcol), ctypes.c_int64(len(e._mass)),
            ctypes.c_int64(self.pairs), p(idx.rad_i), p(idx.rad_j), p(idx.eta_p),
            p(a["xi"]), p(a["fn"]), p(a["ft"]), p(prs.sx), p(prs.sy), p(a["fx"]),
            p(a["fy"]), p(a["over"]), p(a["xi_base"]), p(a["fn_base"]), p(a["ft_base"]),
            p(self.ref), ctypes.c_double(e._height), p(self.body), p(e._law),
            ctypes.c_double(e.dt), p(self.half_skin), ctypes.c_double(e._lim),
            ctypes.c_int64(self.steps), ctypes.c_int64(0), p(out))
        return int(out[0]), int(status), int(out[1]), int(out[2])


def check(case: Case, libs: dict, what: str):
    """Stop unless every build gives numba's result bit for bit."""
    a = case.fresh()
    want = tuple(int(v) for v in case.numba(a))
    for label, lib in libs.items():
        b = case.fresh()
        got = case.c(lib, b)
        bad = [k for k in a if not np.array_equal(a[k], b[k])]
        if got != want or bad:
            raise SystemExit(f"c_twin.py: {label} differs from numba's step loop on {what}: "
                             f"(steps, status, disk, phase) {got} against {want}, arrays "
                             f"{bad}; does benchmarks/c_twin.c follow native/loop.py?")


def timed(case: Case, libs: dict, rounds: int) -> dict[str, list[float]]:
    """label -> us per step of each round, numba's loop first, in turns."""
    calls = {"numba": case.numba, **{k: (lambda a, lib=lib: case.c(lib, a))
                                      for k, lib in libs.items()}}
    out: dict[str, list[float]] = {k: [] for k in calls}
    for r in range(rounds + 1):             # round 0 warms up, uncounted
        for label, call in calls.items():
            a = case.fresh()
            t0 = time.perf_counter()
            res = call(a)
            dt = time.perf_counter() - t0
            if res[0] != case.steps:
                raise SystemExit(f"c_twin.py: {label} stopped after {res[0]} steps")
            if r:
                out[label].append(1e6 * dt / case.steps)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=10, help="alternating rounds (default 10)")
    ap.add_argument("--sizes", type=int, nargs="+", default=[495, 10_000])
    ap.add_argument("--write", type=Path, help="replace the c-twin section of this file")
    args = ap.parse_args(argv)
    steps = {495: 20_000}
    lines = [SECTION[0], "## The step loop in C (`benchmarks/c_twin.py`)", "",
             "- command: `.venv/bin/python benchmarks/c_twin.py --write BENCHMARKS.md`",
             f"- date: {datetime.date.today()}; machine: {machine()}",
             f"- piles at rest, 1 thread, dt = {DT:g} s; one process, medians of "
             f"{args.rounds} alternating rounds; every build gives the engine's bits", "",
             "| pile | step loop | us/step: median (range) | / numba: median of the rounds' "
             "ratios (range) |", "|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        libs = builds(Path(tmp))
        for n in args.sizes:
            st = pile(n, lambda *a: None)
            case = Case(st, steps.get(n, max(200, 4_000_000 // n)))
            check(case, libs, f"the {n}-disk pile at rest")
            rng = np.random.default_rng(n)
            moving = st.replace(vel=st.vel + rng.normal(0.0, 1e-2, st.vel.shape))
            check(Case(moving, case.steps), libs, f"the {n}-disk pile moving")
            times = timed(case, libs, args.rounds)
            base = times["numba"]
            for label, v in times.items():
                r = [b / a for a, b in zip(base, v)]
                lines.append(f"| {n} disks, {case.pairs} pairs, {case.steps:,} steps | {label} "
                             f"| **{statistics.median(v):.2f}** ({min(v):.2f}-{max(v):.2f}) | "
                             f"{statistics.median(r):.3f} ({min(r):.3f}-{max(r):.3f}) |")
    lines.append(SECTION[1])
    emit("\n".join(lines), args.write, *SECTION)


if __name__ == "__main__":
    main()
