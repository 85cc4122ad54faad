"""The pile on diskpile's own engine (in this process)."""

from __future__ import annotations

import time

from common import DT, G, Result, config_for

from diskpile.diagnostics import diagnostics
from diskpile.native import Engine
from diskpile.law import ContactLaw


def prepare(st, folder):
    """Nothing to write: the cached pile is stepped as it is, springs included."""
    return st


def run(st, cores: int, warmup: int, steps: int) -> Result:
    """One timed run of ``steps`` steps of ``Engine.step`` on ``cores`` threads, the skins
    those of the configuration the peers take theirs from (:func:`common.config_for`)."""
    law, cfg = ContactLaw(), config_for(st)
    eng = Engine(st, law, dt=DT, gravity=G, threads=cores, skin=cfg.skin,
                 skin_min=cfg.skin_min)
    eng.advance(warmup)
    s = eng.state()
    d = diagnostics(s, law, G)
    t0 = time.perf_counter()
    eng.advance(steps)
    wall = time.perf_counter() - t0
    return Result(wall=wall, base=float(s.contacts.fn_base.sum()),
                  weight=float(s.mass.sum() * G), contacts=d.contacts)
