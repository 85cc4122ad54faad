"""The pile on diskpile's own engine (in this process)."""

from __future__ import annotations

import time

from common import DT, G, Result

from diskpile.diagnostics import diagnostics
from diskpile.native import Engine
from diskpile.law import ContactLaw


def prepare(st, folder):
    """Nothing to write: the cached pile is stepped as it is, springs included."""
    return st


def run(st, cores: int, warmup: int, steps: int) -> Result:
    """One timed run of ``steps`` steps of ``Engine.step`` on ``cores`` threads."""
    law = ContactLaw()
    eng = Engine(st, law, dt=DT, gravity=G, threads=cores)
    eng.advance(warmup)
    s = eng.state()
    d = diagnostics(s, law, G)
    t0 = time.perf_counter()
    eng.advance(steps)
    wall = time.perf_counter() - t0
    return Result(wall=wall, base=float(s.contacts.fn_base.sum()),
                  weight=float(s.mass.sum() * G), contacts=d.contacts)
