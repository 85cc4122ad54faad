"""This machine's floating-point throughput, and so the limit of a step on the paper's pile.

Run from the repository root::

    .venv/bin/python benchmarks/peers/flops.py           # microbenchmarks, limit, diskpile

The microbenchmarks are numba loops of K independent chains (``x = fma(x, b, a)``,
``x = x + a``, both kinds at once (K/2 of each: "mix"), ``x = sqrt(x + a)``,
``x = a / (x + b)``), run twice in child processes: with LLVM's SLP vectorizer off
(scalar: one instruction per chain and step) and on (the K chains packed into vector
registers; the width is read from the machine code). K = 1 gives the latency; the peak
needs enough chains to cover latency x pipes but few enough to stay in registers, so K
runs from 1 to 64 and the limit takes the best rate of each operation. The mix matters
where adds have pipes of their own (AMD Zen: two FMA/multiply pipes and two add pipes),
so that a step's adds run beside its multiplies and FMAs. The limit then takes the
floating-point work of one step of ``diskpile.native.loop`` on the cached 495-disk pile
(counts per listed pair, per contact, per base contact and per disk:
``docs/performance.md``) at the measured rates: the longest of the multiplies and FMAs at
the FMA rate, the adds at the add rate, all FP instructions (compares included) at the
mix rate, and the divider's square roots and divisions; and compares it with
``Engine.advance`` (``engine.time_steps``).

With ``--bandwidth RUN_H5`` it measures the memory bandwidth instead (a STREAM-style triad
``a = b + s c`` on 3 x 128 MB, serial and on 2 threads) and holds the step of a pile too
large for the caches to it: the rest state of ``RUN_H5`` tiled to ~10^6 disks, the bytes
one step moves (:func:`bytes_per_step`: the pair and disk arrays the two loops stream)
against the step's measured time on 2 threads.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time

import common  # noqa: F401 -- puts benchmarks/ on sys.path (engine.py)
import numba
import numpy as np
from engine import pile, pile_facts, time_steps

from diskpile.native._jit import fma

#: FP instructions of one step, from diskpile/native/loop.py (docs/performance.md has the
#: line-by-line count): (adds, muls, fmas, compares) per item; sqrt and div per contact
PER_PAIR = (4, 2, 1, 1)          # every listed pair: separation, d^2, the touch test
PER_CONTACT = (7, 8, 11, 3)      # a touching pair, beyond PER_PAIR (+1 sqrt, +1 div)
PER_BASE = (4, 3, 4, 2)          # a base contact (contact_law, sums)
PER_DISK = (6, 9, 9, 3)          # two half kicks, drift, gravity reset, skin and NaN checks
#: chains per microbenchmark: 1 gives the latency; the peak needs latency x pipes
#: independent chains that still fit the registers (16 on AVX2: 64 scalar chains spill),
#: so the limit takes the best rate over all counts
CHAINS = (1, 4, 8, 12, 14, 16, 32, 48, 64)
REPEAT = 7
#: instructions per timed call
INSTR = {"fma": 40_000_000, "add": 40_000_000, "mix": 40_000_000, "sqrt": 8_000_000,
         "div": 8_000_000}
OPS = tuple(INSTR)


def _kernel(op: str, k: int):
    """A numba function running ``n`` rounds of ``op`` on k independent chains (plain
    ``numba.njit``: generated source cannot go to numba's disk cache)."""
    fma_body, add_body = "x{i} = fma(x{i}, b, a)", "x{i} = x{i} + a"
    body = {"fma": [fma_body] * k, "add": [add_body] * k,
            "mix": [(fma_body, add_body)[i % 2] for i in range(k)],
            "sqrt": ["x{i} = math.sqrt(x{i} + a)"] * k, "div": ["x{i} = a / (x{i} + b)"] * k}[op]
    lines = ["def run(n, a, b):"]
    lines += [f"    x{i} = a + {i} * 1e-3" for i in range(k)]
    lines += ["    for _ in range(n):"] + ["        " + b.format(i=i) for i, b in enumerate(body)]
    lines += ["    return " + " + ".join(f"x{i}" for i in range(k))]
    scope = {"fma": fma, "math": __import__("math")}
    exec("\n".join(lines), scope)  # noqa: S102 (generated source of k chains)
    return numba.njit(error_model="numpy")(scope["run"])


def _measure() -> dict:
    """{op: {k: (G instructions/s, vector width of the loop)}} in this process."""
    out: dict = {}
    for op in OPS:
        out[op] = {}
        for k in CHAINS:
            f = _kernel(op, k)
            f(10, 0.5, 0.999)
            rounds = INSTR[op] // k
            best = min(_time(lambda: f(rounds, 0.5, 0.999)) for _ in range(REPEAT))
            asm = next(iter(f.inspect_asm().values()))
            width = max([1] + [{"x": 2, "y": 4, "z": 8}[r] for r in re.findall(
                r"\tv(?:fmadd\w*pd|addpd|sqrtpd|divpd)\s+%([xyz])mm", asm)])
            out[op][k] = (rounds * k / best / 1e9, width)
    return out


def _time(fn) -> float:
    """Wall time [s] of one call ``fn()``."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def rates() -> dict:
    """{"scalar": ..., "simd": ...} from child processes with the SLP vectorizer off/on."""
    res = {}
    for name, slp in (("scalar", "0"), ("simd", "1")):
        env = dict(os.environ, NUMBA_SLP_VECTORIZE=slp)
        out = subprocess.run([sys.executable, __file__, "--child"], capture_output=True,
                             text=True, env=env, check=True).stdout
        res[name] = {op: {int(k): v for k, v in d.items()}
                     for op, d in json.loads(out).items()}
    return res


def work(facts: dict) -> dict:
    """FP instructions of one step on a pile (``engine.pile_facts``)."""
    n, pairs, base = facts["disks"], facts["pairs"], facts["base"]
    contacts = facts["contacts"] - base
    tot = np.zeros(4)
    for count, per in ((pairs, PER_PAIR), (contacts, PER_CONTACT), (base, PER_BASE),
                       (n, PER_DISK)):
        tot += count * np.asarray(per)
    return {"add": tot[0], "mul": tot[1], "fma": tot[2], "cmp": tot[3],
            "sqrt": contacts, "div": contacts, "arith": tot[:3].sum(), "ports": tot.sum(),
            "flops": tot[0] + tot[1] + 2 * tot[2] + 2 * contacts}


#: bytes a step streams per listed pair: the pair loop reads pair_i, pair_j (2 x 4),
#: sx, sy, rad_i, rad_j, eta_p, xi (6 x 8) and writes fx, fy, fn, ft, xi (5 x 8) and the
#: flag (1); the disk loop reads tcol (4) and fx, fy, ft twice (at i and at j, 6 x 8)
PAIR_BYTES = 8 + 48 + 41 + 4 + 48
#: bytes per disk: the kinematics (64) and accumulator (32) rows read and written, the
#: body force, the reference position (2 x 16), the mass (8), the base spring and forces
#: read and written (2 x 24), row and trow (2 x 8)
DISK_BYTES = 2 * 64 + 2 * 32 + 32 + 8 + 48 + 16


def bytes_per_step(disks: int, pairs: int) -> float:
    """Bytes a step of the two loops moves to and from memory when nothing stays cached
    (the gathers of neighbours' rows not counted: in a pile they mostly hit the cache)."""
    return disks * DISK_BYTES + pairs * PAIR_BYTES


def _triad_source(parallel: bool) -> str:
    rng = "numba.prange" if parallel else "range"
    return (f"def triad(a, b, c, s):\n    for i in {rng}(a.shape[0]):\n"
            f"        a[i] = b[i] + s * c[i]\n")


def bandwidth(threads: int, mb: int = 128, repeat: int = 7) -> float:
    """Best GB/s of a triad on three ``mb``-MB arrays (24 bytes an element, STREAM's
    count) on ``threads`` threads."""
    scope = {"numba": numba}
    exec(_triad_source(threads > 1), scope)  # noqa: S102 (serial or prange source)
    f = numba.njit(parallel=threads > 1, error_model="numpy")(scope["triad"])
    n = mb * 2**20 // 8
    a, b, c = np.zeros(n), np.ones(n), np.full(n, 2.0)
    if threads > 1:
        numba.set_num_threads(threads)
    f(a, b, c, 3.0)
    best = min(_time(lambda: f(a, b, c, 3.0)) for _ in range(repeat))
    return 24 * n / best / 1e9


def memory_bound(run_h5: str, tiles: int, steps: int, reps: int) -> None:
    """Print the triad bandwidth and the large pile's step against it."""
    from native_scale import tiled_step

    bw1, bw2 = bandwidth(1), bandwidth(2)
    print(f"triad bandwidth: {bw1:.1f} GB/s on 1 thread, {bw2:.1f} GB/s on 2")
    step = tiled_step(run_h5, tiles, 2, steps, reps)
    n, pairs, t = step["n"], step["pairs"], step["wall_s"] / steps
    b = bytes_per_step(n, pairs)
    print(f"pile: {n:,} disks, {pairs:,} listed pairs; a step streams {b / 1e6:.0f} MB "
          f"({DISK_BYTES} B a disk, {PAIR_BYTES} B a pair)")
    print(f"step on 2 threads: {t * 1e3:.1f} ms (median of {reps} x {steps}) = "
          f"{n / t / 1e6:.1f} M particle-steps/s, {b / t / 1e9:.1f} GB/s: "
          f"{b / t / 1e9 / bw2:.0%} of the triad's; the bandwidth bound "
          f"{b / bw2 / 1e6:.1f} ms a step, diskpile {t / (b / bw2 / 1e9):.2f}x it")


def divider(w: dict, rate: dict, k: dict) -> float:
    """Seconds per step of the sqrt and div of ``work`` at the rates of ``k[op]`` chains."""
    return (w["sqrt"] / rate["sqrt"][k["sqrt"]][0] + w["div"] / rate["div"][k["div"]][0]) / 1e9


def fp_time(w: dict, rate: dict, k: dict) -> dict:
    """Seconds per step of ``work`` ``w`` at the peak rates ``rate[op][k[op]]``: each pipe
    group's share (the multiplies and FMAs at the FMA rate, the adds at the add rate), all
    FP instructions, compares included, at the rate of FMAs and adds mixed, and the
    divider (sqrt and div) beside them; "bound" is the longest."""
    peak = {op: rate[op][k[op]][0] * 1e9 for op in ("fma", "add", "mix")}
    t = {"fma pipes": (w["mul"] + w["fma"]) / peak["fma"], "add pipes": w["add"] / peak["add"],
         "all FP": w["ports"] / peak["mix"], "divider": divider(w, rate, k),
         "all FP at the FMA rate": w["ports"] / peak["fma"]}
    t["bound"] = max(t[key] for key in ("fma pipes", "add pipes", "all FP", "divider"))
    return t


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--bandwidth", metavar="RUN_H5", default=None,
                    help="measure the memory bandwidth and the step of this run's rest "
                         "state tiled --tiles times against it")
    ap.add_argument("--tiles", type=int, default=10)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(_measure()))
        return
    if args.bandwidth is not None:
        memory_bound(args.bandwidth, args.tiles, min(args.steps, 200), args.reps)
        return
    r = rates()
    print("| op | chains | scalar: G instr/s | SIMD: G lanes/s (vector width) |")
    print("|---|---|---|---|")
    for op in OPS:
        for k in CHAINS:
            s, v = r["scalar"][op][k], r["simd"][op][k]
            print(f"| {op} | {k} | {s[0]:.2f} | {v[0]:.2f} ({v[1]}) |")
    st = pile(495, lambda m: print(m, file=sys.stderr))
    facts = pile_facts(st)
    w = work(facts)
    best = {mode: {op: max(r[mode][op], key=lambda k: r[mode][op][k][0]) for op in r[mode]}
            for mode in r}                            # the chain count of each peak
    t = {mode: fp_time(w, r[mode], best[mode]) for mode in r}
    t_scalar, t_simd = t["scalar"]["bound"], t["simd"]["bound"]
    measured = [time_steps(st, 1, args.steps) for _ in range(args.reps)]
    med = float(np.median(measured))
    print(f"\npile: {facts['disks']} disks, {facts['pairs']} listed pairs, "
          f"{facts['contacts'] - facts['base']} pair + {facts['base']} base contacts")
    print("per step: " + ", ".join(f"{k} {v:,.0f}" for k, v in w.items()))
    for mode in t:
        print(f"{mode}, us/step: " + ", ".join(f"{key} {v * 1e6:.2f}"
                                              for key, v in t[mode].items()))
    print(f"limit, scalar FP ports: {t_scalar * 1e6:.2f} us/step = "
          f"{facts['disks'] / t_scalar / 1e6:.1f} M particle-steps/s")
    print(f"peak rates taken at chains: scalar {best['scalar']}, SIMD {best['simd']}")
    print(f"limit, SIMD ({r['simd']['fma'][best['simd']['fma']][1]}-wide, no gather cost): "
          f"{t_simd * 1e6:.2f} us/step = {facts['disks'] / t_simd / 1e6:.0f} M p-steps/s")
    print(f"diskpile, 1 thread, median of {args.reps} x {args.steps} steps: "
          f"{facts['disks'] / med * 1e6:.2f} us/step = {med / 1e6:.1f} M p-steps/s "
          f"(min {min(measured) / 1e6:.1f}, max {max(measured) / 1e6:.1f}): "
          f"{med * t_scalar / facts['disks']:.0%} of the scalar limit, "
          f"{med * t_simd / facts['disks']:.0%} of the SIMD one")


if __name__ == "__main__":
    main()
