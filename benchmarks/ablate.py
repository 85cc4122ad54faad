"""Where a step goes: the serial step loop timed with parts of it removed.

Run from the repository root::

    .venv/bin/python benchmarks/ablate.py                 # print the table
    .venv/bin/python benchmarks/ablate.py --write BENCHMARKS.md

Each variant is ``native/loop.py`` with textual edits (an edit that no longer matches the
step loop stops the script), compiled as a module of its own in a temporary folder. All
variants run in one process on ``engine.py``'s cached 495-disk pile at rest (1 thread),
each on an engine of its own, taking turns round by round (the engine's serial step loop
is switched to the variant's for its turn): the table has the medians of the rounds and
of the paired ratios to "full" in the same round, and, from their differences, what each
part of a step costs. (Separate processes per variant, as before, read 11.5-16.6 us for
the same full step on a shared VM: the machine code's placement and the host's moment
differ between processes.) Removing the pair loop or its sums leaves the pile out of
balance, so those variants, and a control "full at dt = 1e-12 s", step at dt = 1e-12 s,
where the pile stays put (no rebuild, no flagged overlap) and the loops do the same work
(no branch of the step depends on dt). So do the two variants that price the pair loop's
gathers of the disks' records: the same arithmetic, with j's (then i's too) kinematics
read from per-pair arrays in sequence instead.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import statistics
import tempfile
import time
from pathlib import Path

from engine import DT, G, emit, machine, pile

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SECTION = ("<!-- bench:ablate:start -->", "<!-- bench:ablate:end -->")

#: the pair loop's slice, the disk loop's two pair sums and its drift
PAIRS = "np.uint64(npairs * (t + 1) // nchunk)):"
SUMS = [("for k in range(trow[i], trow[i + 1]):", "for k in range(trow[i], trow[i]):"),
        ("for p in range(row[i], row[i + 1]):", "for p in range(row[i], row[i]):")]
DRIFT = "kin[a + X], kin[a + Y], far = drift(kin[a + X], kin[a + Y], vxi, vyi,"
NO_PAIRS = (PAIRS, PAIRS.replace("(t + 1)", "t"))
#: the drift's call made a tuple of its arguments, unused (the next line closes it)
NO_DRIFT = (DRIFT, "far = False\n                    _ = (kin[a + X], kin[a + Y], vxi, vyi,")
#: the pair loop with the neighbour j's kinematics (x, y, vx, vy, w: gathered from its
#: record) read instead from per-pair arrays in sequence, and then i's too: the same
#: arithmetic on other (finite) numbers, with the overlap flag off so that the nonsense
#: distances stop nothing (no branch of the pair loop depends on the values)
NO_FLAG = ("o = touching & (delta > lim)", "o = touching & (delta > 1e300)")
J_READS = [("dx = kin[b + X] + sx[p]", "dx = rad_i[p] + sx[p]"),
           ("dy = kin[b + Y] + sy[p]", "dy = rad_j[p] + sy[p]"),
           ("kin[a + VX] - kin[b + VX], kin[a + VY] - kin[b + VY]",
            "kin[a + VX] - eta_p[p], kin[a + VY] - sx[p]"),
           ("fma(kin[b + W], rj, kin[a + W] * ri)", "fma(sy[p], rj, kin[a + W] * ri)")]
IJ_READS = J_READS[:2] + [("sx[p] - kin[a + X]", "sx[p] - xi[p]"),
                          ("sy[p] - kin[a + Y]", "sy[p] - eta_p[p]"),
                          (J_READS[2][0], "rad_j[p] - eta_p[p], rad_i[p] - sx[p]"),
                          (J_READS[3][0], "fma(sy[p], rj, sx[p] * ri)")]
#: name -> edits (old, new) of native/loop.py; "full" is the engine as it is
VARIANTS = {
    "full": [],
    "full at dt = 1e-12 s": [],
    "no pair loop": [NO_PAIRS],
    "no pair loop, no pair sums": [NO_PAIRS, *SUMS],
    "no pair loop, no pair sums, no drift": [NO_PAIRS, *SUMS, NO_DRIFT],
    "pair loop without j's gathers": [*J_READS, NO_FLAG],
    "pair loop without gathers": [*IJ_READS, NO_FLAG],
}

#: dt [s] of the variants that leave the pile out of balance (and of the control)
STILL_DT = 1e-12


def make_variant(folder: Path, name: str, edits):
    """native/loop.py with ``edits`` applied, imported as the module ``name`` from
    ``folder``."""
    text = (ROOT / "src" / "diskpile" / "native" / "loop.py").read_text()
    for old, new in edits:
        if text.count(old) != 1:
            raise SystemExit(f"ablate.py: an edit no longer matches native/loop.py:\n{old}")
        text = text.replace(old, new)
    text = text.replace("from ._jit import", "from diskpile.native._jit import")
    text = text.replace("from .contact import", "from diskpile.native.contact import")
    text = text.replace("from .layout import", "from diskpile.native.layout import")
    path = folder / f"{name}.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def engines(modules: dict, law) -> dict:
    """One engine per variant on the cached 495-disk pile, compiled and warmed up."""
    from diskpile.native import Engine, loop

    st = pile(495, lambda *a: None)
    out = {}
    for name, module in modules.items():
        loop._advance_serial = module._advance_serial
        dt = DT if name == "full" else STILL_DT
        eng = Engine(st, law, dt=dt, gravity=G, threads=1)
        eng.advance(2000)
        out[name] = eng
    return out


def timed(module, eng, steps: int, reps: int) -> float:
    """Median us per step of ``reps`` calls of ``eng.advance(steps)`` with ``module``'s
    serial step loop."""
    from diskpile.native import loop

    loop._advance_serial = module._advance_serial
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        eng.advance(steps)
        ts.append(1e6 * (time.perf_counter() - t0) / steps)
    return statistics.median(ts)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=21, help="alternating rounds (default 21)")
    ap.add_argument("--steps", type=int, default=4_000, help="steps per timing")
    ap.add_argument("--reps", type=int, default=3, help="timings per round (median)")
    ap.add_argument("--write", type=Path, help="replace the ablation section of this file")
    args = ap.parse_args(argv)
    from diskpile.law import ContactLaw
    from diskpile.native import loop

    original = loop._advance_serial
    with tempfile.TemporaryDirectory() as tmp:
        modules = {name: make_variant(Path(tmp), f"ablate_v{k}", edits)
                   for k, (name, edits) in enumerate(VARIANTS.items())}
        engs = engines(modules, ContactLaw())
        times: dict[str, list[float]] = {name: [] for name in modules}
        for _ in range(args.rounds):
            for name, module in modules.items():
                times[name].append(timed(module, engs[name], args.steps, args.reps))
        loop._advance_serial = original
    ratio = {name: statistics.median(b / a for a, b in zip(times["full"], v))
             for name, v in times.items()}
    med = {name: statistics.median(v) for name, v in times.items()}
    us = {name: ratio[name] * med["full"] for name in times}     # from the paired ratios
    parts = [("pair loop (every listed pair: gathers, distance, contact law; vectorized)",
              us["full"] - us["no pair loop"]),
             ("pair sums of the disk loop (each pair read at its i and at its j)",
              us["no pair loop"] - us["no pair loop, no pair sums"]),
             ("drift (position, skin test) in the disk loop",
              us["no pair loop, no pair sums"] - us["no pair loop, no pair sums, no drift"]),
             ("the rest of the disk loop (registers, base, kicks, angle, gravity reset)",
              us["no pair loop, no pair sums, no drift"]),
             ("of the pair loop: the gathers of j's kinematics (against the control)",
              us["full at dt = 1e-12 s"] - us["pair loop without j's gathers"]),
             ("of the pair loop: the gathers of i's kinematics",
              us["pair loop without j's gathers"] - us["pair loop without gathers"])]
    lines = [SECTION[0], "## Where a step goes (`benchmarks/ablate.py`)", "",
             "- command: `.venv/bin/python benchmarks/ablate.py --write BENCHMARKS.md`",
             f"- date: {datetime.date.today()}; machine: {machine()}",
             f"- 495-disk pile at rest, 1 thread, dt = 3.16e-7 s (\"full\"; the others "
             f"{STILL_DT:g} s); one process, medians of {args.rounds} alternating rounds of "
             f"{args.reps} x {args.steps:,} steps", "",
             "| variant | us/step: median (range) | / full: median of the rounds' ratios |",
             "|---|---|---|"]
    lines += [f"| {name} | **{med[name]:.2f}** ({min(v):.2f}-{max(v):.2f}) | {ratio[name]:.3f} |"
              for name, v in times.items()]
    lines += ["", "| part of a step (from the ratios, times the full step's median) | us | share |",
              "|---|---|---|"]
    lines += [f"| {name} | {t:.2f} | {100 * t / med['full']:.0f} % |" for name, t in parts]
    lines.append(SECTION[1])
    emit("\n".join(lines), args.write, *SECTION)


if __name__ == "__main__":
    main()
