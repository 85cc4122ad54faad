"""The engine's trajectories, bit for bit, against a stored reference.

Speed work on the step loops is meant to leave every rounding as it was (docs/performance.md
says which changes were bit-identical); this test holds them to it. A pile of 80 disks
with random velocities and spins, some pressed into the base, is stepped 29,001 steps in
calls of mixed lengths with both damping modes, on 1 and 2 threads, with the default
"rounded" folds and with exact ones (``Engine(folds=...)``), and every array of the final
state must equal ``tests/data/trajectory.npz`` exactly.

A change that is meant to alter the rounding (a new integrator, another order of summation)
regenerates the reference, and says why in its commit::

    .venv/bin/python tests/test_trajectory.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from diskpile.native import Engine
from diskpile.law import ContactLaw
from diskpile.state import disks

from conftest import AREAL, DT, jittered_packing

REFERENCE = Path(__file__).parent / "data" / "trajectory.npz"
LAWS = {"eta": ContactLaw(), "restitution": ContactLaw(damping_ratio_n=0.15)}
CALLS = (1000, 1, 2, 997, 3000, 1, 4000, 20000)
FIELDS = ("pos", "vel", "omega", "theta", "force", "torque")


def final_state(law: ContactLaw, threads: int, folds: str = "rounded") -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    box, pos, radius = jittered_packing(rng, 20, 4, box_height=False, spacing=1.0,
                                        jitter=0.01, lift=-2e-5)
    st = disks(box, pos, radius, AREAL, vel=rng.normal(0, 0.02, pos.shape),
               omega=rng.normal(0, 5, len(radius)))
    eng = Engine(st, law, dt=DT, gravity=10.0, threads=threads, folds=folds)
    for k in CALLS:
        eng.advance(k)
    s = eng.state()
    out = {f: getattr(s, f) for f in FIELDS}
    out.update(xi=s.neighbors.xi, pairs=s.neighbors.pairs, fn=s.contacts.fn,
               ft=s.contacts.ft, xi_base=s.neighbors.xi_base, fn_base=s.contacts.fn_base,
               ft_base=s.contacts.ft_base)
    return out


def key(name: str, folds: str) -> str:
    """The reference's prefix of a law and a fold mode (the "rounded" ones as before)."""
    return name if folds == "rounded" else f"{name}/{folds}"


@pytest.mark.parametrize("folds", ["rounded", "exact"])
@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("name", sorted(LAWS))
def test_trajectory_is_the_reference_bit_for_bit(name, threads, folds):
    ref, k = np.load(REFERENCE), key(name, folds)
    got = final_state(LAWS[name], threads, folds)
    # the reference ends with disks on the base and touching pairs
    assert np.count_nonzero(ref[f"{k}/fn_base"]) > 0 < np.count_nonzero(ref[f"{k}/fn"])
    changed = [f for f, a in got.items() if not np.array_equal(a, ref[f"{k}/{f}"])]
    assert not changed, (f"{name}, {folds} folds, {threads} thread(s): {changed} differ "
                         f"from {REFERENCE.name} (if intended, regenerate it: see this file)")


if __name__ == "__main__":
    arrays = {f"{key(name, folds)}/{f}": a for name, law in LAWS.items()
              for folds in ("rounded", "exact")
              for f, a in final_state(law, 1, folds).items()}
    np.savez_compressed(REFERENCE, **arrays)
    print(f"wrote {REFERENCE} ({len(arrays)} arrays)")
