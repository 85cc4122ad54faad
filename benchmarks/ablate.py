"""Where a step goes: the serial step loop timed with parts of it removed.

Run from the repository root::

    .venv/bin/python benchmarks/ablate.py                 # print the table
    .venv/bin/python benchmarks/ablate.py --write BENCHMARKS.md

Each variant is a copy of ``src/`` in a temporary folder with textual edits of
``native/loop.py`` (an edit that no longer matches the step loop stops the script). The
variants run in separate processes, alternating round by round, on ``engine.py``'s cached
495-disk pile at rest (1 thread, dt = 3.16e-7 s); the table has the medians of the rounds
and, from their differences, what each part of a step costs. Removing the pair loop
leaves the pile without contact forces, so those variants fall freely during the short
timed run (a few micrometres: no rebuild), which changes no cost but the one removed.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from engine import machine, write_section

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SECTION = ("<!-- bench:ablate:start -->", "<!-- bench:ablate:end -->")

#: the pair loop's slice, the disk loop's two pair sums and its drift
PAIRS = "np.uint64(npairs * (t + 1) // nchunk)):"
SUMS = [("for k in range(trow[i], trow[i + 1]):", "for k in range(trow[i], trow[i]):"),
        ("for p in range(row[i], row[i + 1]):", "for p in range(row[i], row[i]):")]
DRIFT = "if not close:  # and the drift"
NO_PAIRS = (PAIRS, PAIRS.replace("(t + 1)", "t"))
NO_DRIFT = (DRIFT, DRIFT.replace("not close", "False"))
#: name -> edits (old, new) of native/loop.py; "full" is the engine as it is
VARIANTS = {
    "full": [],
    "no pair loop": [NO_PAIRS],
    "no pair loop, no pair sums": [NO_PAIRS, *SUMS],
    "no pair loop, no pair sums, no drift": [NO_PAIRS, *SUMS, NO_DRIFT],
}

CHILD = """
import json, statistics, sys, time
sys.path[:0] = [{src!r}, {bench!r}]
import engine as B
from diskpile.native import Engine
from diskpile.law import ContactLaw
st = B.pile(495, lambda *a: None)
eng = Engine(st, ContactLaw(), dt=B.DT, gravity=B.G, threads=1)
eng.advance(2000)
ts = []
for _ in range({reps}):
    t0 = time.perf_counter()
    eng.advance({steps})
    ts.append((time.perf_counter() - t0) / {steps})
print(json.dumps({{"us": 1e6 * statistics.median(ts), "pairs": len(eng.state().neighbors.pairs)}}))
"""


def make_variant(folder: Path, edits) -> Path:
    """A copy of src/ under ``folder`` with ``edits`` applied to native/loop.py."""
    src = folder / "src"
    shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__"))
    kernel = src / "diskpile" / "native" / "loop.py"
    text = kernel.read_text()
    for old, new in edits:
        if text.count(old) != 1:
            raise SystemExit(f"ablate.py: an edit no longer matches native/loop.py:\n{old}")
        text = text.replace(old, new)
    kernel.write_text(text)
    return src


def time_variant(src: Path, steps: int, reps: int) -> dict:
    code = CHILD.format(src=str(src), bench=str(HERE), steps=steps, reps=reps)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    ap.add_argument("--steps", type=int, default=10_000, help="steps per timing")
    ap.add_argument("--reps", type=int, default=3, help="timings per round (median)")
    ap.add_argument("--write", type=Path, help="replace the ablation section of this file")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        srcs = {name: make_variant(Path(tmp) / f"v{k}", edits)
                for k, (name, edits) in enumerate(VARIANTS.items())}
        for src in srcs.values():                       # compile once, untimed
            time_variant(src, 100, 1)
        times = {name: [] for name in srcs}
        for _ in range(args.rounds):
            for name, src in srcs.items():
                times[name].append(time_variant(src, args.steps, args.reps)["us"])
    med = {name: statistics.median(v) for name, v in times.items()}
    parts = [("pair loop (every listed pair: gathers, distance, contact law; vectorized)",
              med["full"] - med["no pair loop"]),
             ("pair sums of the disk loop (each pair read at its i and at its j)",
              med["no pair loop"] - med["no pair loop, no pair sums"]),
             ("drift (position, skin test) in the disk loop",
              med["no pair loop, no pair sums"] - med["no pair loop, no pair sums, no drift"]),
             ("the rest of the disk loop (registers, base, kicks, angle, gravity reset)",
              med["no pair loop, no pair sums, no drift"])]
    lines = [SECTION[0], "## Where a step goes (`benchmarks/ablate.py`)", "",
             "- command: `.venv/bin/python benchmarks/ablate.py --write BENCHMARKS.md`",
             f"- date: {datetime.date.today()}; machine: {machine()}",
             f"- 495-disk pile at rest, 1 thread, dt = 3.16e-7 s; medians of {args.rounds} "
             f"alternating rounds of {args.reps} x {args.steps:,} steps", "",
             "| variant | us/step (median) | rounds |", "|---|---|---|"]
    lines += [f"| {name} | **{med[name]:.2f}** | {', '.join(f'{t:.2f}' for t in v)} |"
              for name, v in times.items()]
    lines += ["", "| part of a step | us | share |", "|---|---|---|"]
    lines += [f"| {name} | {us:.2f} | {100 * us / med['full']:.0f} % |" for name, us in parts]
    lines.append(SECTION[1])
    text = "\n".join(lines)
    print(text)
    if args.write:
        write_section(args.write, text, *SECTION)


if __name__ == "__main__":
    main()
