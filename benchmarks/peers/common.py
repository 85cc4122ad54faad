"""What the peer modules share: the benchmark constants, a run's result, a peer failure."""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # benchmarks/engine.py

from engine import DT, G

from diskpile.config import BoxConfig, RunConfig

__all__ = ["DT", "G", "PeerError", "Result", "config_for"]


class PeerError(RuntimeError):
    """A peer engine that is missing or failed (one line: the reason)."""


@dataclass(frozen=True)
class Result:
    """One timed run: wall [s] of the timed steps only; at-rest check after the warm-up:
    vertical base reaction and weight [N], touching contacts (base contacts included)."""

    wall: float
    base: float
    weight: float
    contacts: int


def config_for(st) -> RunConfig:
    """The paper's configuration (Table-1 law, 7.6/8.0 mm disks) with the pile's width."""
    cfg = RunConfig()
    k = round(st.box.width / cfg.d_max)
    cfg = dataclasses.replace(cfg, box=BoxConfig(width_dmax=float(k)))
    if cfg.box_width != st.box.width:
        raise PeerError(f"the pile's width {st.box.width!r} m is not a whole number of "
                        f"D_max = {cfg.d_max!r} m")
    return cfg
