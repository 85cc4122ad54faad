"""A/B of the step loop between two source trees, on a pile at rest, one thread.

Run it alternately against the tree under test and another one, in one session::

    for i in 1 2 3; do
        PYTHONPATH=/path/to/old/src .venv/bin/python benchmarks/ab_kernel.py
        .venv/bin/python benchmarks/ab_kernel.py
    done

Each call takes the "before" state of RUN.h5 (default ``results/paper/run.h5``, from
``make reproduce``), warms up 2,000 steps (numba's cache compiles there), then times three
calls of ``Engine.advance(20000)`` at dt = 3.16e-7 s and prints the best, in particle-steps
per second, with the tree it ran.
"""

from __future__ import annotations

import argparse
import time

import diskpile
from diskpile import config
from diskpile.native import Engine
from diskpile.runfile import load_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="?", default="results/paper/run.h5", help="a run file")
    ap.add_argument("--steps", type=int, default=20_000, help="steps per timed call")
    args = ap.parse_args()
    run = load_run(args.run)
    st = run.stages["before"].state
    eng = Engine(st, config.loads(run.config).contact_law(), dt=3.16e-7, gravity=10.0,
                 threads=1)
    eng.advance(2000)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        eng.advance(args.steps)
        times.append(time.perf_counter() - t)
    tree = diskpile.__file__.rsplit("/src/", 1)[0]
    print(f"{tree}: {st.n * args.steps / min(times) / 1e6:.2f} M particle-steps/s")


if __name__ == "__main__":
    main()
