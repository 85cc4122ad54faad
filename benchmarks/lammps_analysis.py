"""Analysis time at the LAMMPS backend's scale: a run's rest states tiled k times along x.

A pile periodic in x, copied k times side by side into a box k times wider, is still a
pile at rest (every copy keeps its contacts, forces and springs; the pairs across the
periodic boundary connect neighbouring copies), so a 2,000-disk run tiled 50 times is a
100,000-disk pair of rest states on which ``diskpile.analysis.analyse`` (tessellation,
strain, profiles, the frozen-network sparse solve) can be timed without the hours a
100,000-disk deposition takes. Run from the repository root::

    .venv/bin/python benchmarks/lammps_analysis.py RUN.h5 --tiles 1 10 50

RUN.h5 is any complete run (e.g. the output of ``benchmarks/lammps_scale.py --n 2000``).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from diskpile.analysis import Options, analyse
from diskpile.box import Box
from diskpile.runfile import Run, load_run
from diskpile.state import ContactForces, Neighbors, State


def tile(state: State, k: int) -> State:
    """``state`` copied ``k`` times along x into a box ``k`` times wider (copy m of disk a
    is disk a + m N, its unwrapped position shifted by m W)."""
    n, w = state.n, state.box.width
    nb, c = state.neighbors, state.contacts
    box = Box(k * w)

    def rep(a):
        return np.concatenate([a] * k)

    copy = np.repeat(np.arange(k), n)
    pos, image = box.wrap(rep(state.unwrapped) + copy[:, None] * np.array([w, 0.0]))
    # pair (a, b) of copy m joins copy m of a to the copy of b whose unwrapped position
    # lies at the pair's separation d from it
    a, b = nb.pairs[:, 0], nb.pairs[:, 1]
    d = state.pos[b] + nb.shift * state.box.periods - state.pos[a]
    m = np.repeat(np.arange(k), len(a))
    i = rep(a) + m * n
    j = rep(b) + (m + rep(nb.shift[:, 0] + state.image[a, 0] - state.image[b, 0])) % k * n
    sx = np.rint((pos[i, 0] + rep(d[:, 0]) - pos[j, 0]) / box.width).astype(np.int64)
    flip = i > j                       # keep i < j: the shift changes sign, fn/ft/xi do not
    i, j, sx = np.where(flip, j, i), np.where(flip, i, j), np.where(flip, -sx, sx)
    order = np.lexsort((j, i))
    shift = np.stack([sx, np.zeros_like(sx)], axis=1)[order]
    return State(box=box, pos=pos, image=image, vel=rep(state.vel), theta=rep(state.theta),
                 omega=rep(state.omega), radius=rep(state.radius), mass=rep(state.mass),
                 inertia=rep(state.inertia), force=rep(state.force), torque=rep(state.torque),
                 neighbors=Neighbors(np.stack([i, j], axis=1)[order], shift, rep(nb.xi)[order],
                                     rep(nb.xi_base), pos.copy(), nb.skin),
                 contacts=ContactForces(rep(c.fn)[order], rep(c.ft)[order], rep(c.fn_base),
                                        rep(c.ft_base)),
                 time=state.time, step=state.step)


def tiled_run(run: Run, k: int) -> Run:
    """The run with its "before" and "after" states tiled ``k`` times."""
    stages = {name: dataclasses.replace(run.stages[name], state=tile(run.stages[name].state, k))
              for name in ("before", "after")}
    return dataclasses.replace(run, stages=stages)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="a complete run file")
    ap.add_argument("--tiles", type=int, nargs="+", default=[1, 10, 50])
    args = ap.parse_args(argv)
    run = load_run(args.run)
    print("| disks | tiles | analyse [s] | nu | E' |")
    print("|---|---|---|---|---|")
    for k in args.tiles:
        big = tiled_run(run, k)
        t0 = time.perf_counter()
        res, _ = analyse(big, Options())
        wall = time.perf_counter() - t0
        print(f"| {big.stages['before'].state.n:,} | {k} | {wall:.1f} | "
              f"{res['poisson_ratio']:.4f} | {res['youngs_modulus']:.4g} |", flush=True)


if __name__ == "__main__":
    main()
