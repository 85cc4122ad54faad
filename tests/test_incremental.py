"""The incremental quasi-static path (diskpile.theory.incremental) on the 60-disk pile."""

from __future__ import annotations

import numpy as np
import pytest

from pathlib import Path

from diskpile import analysis
from diskpile.frame import Frame
from diskpile.law import ContactLaw
from diskpile.theory import frozen, incremental

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def rest(reference):
    cfg, before, _ = analysis.frames(reference.path)
    law = cfg.contact_law()
    path, st = incremental.start(before, law)
    return before, law, path, st


def disp(st):
    return st.q.reshape(-1, 3)[:, :2]


def test_the_rest_state_is_balanced_and_the_candidates_are_its_near_pairs(rest):
    """The path's forces reproduce the rest state's balance (the out-of-balance force is
    the rest criterion's, ~1e-4 of the weight: a sign error in the contact forces would
    make it ~2), and the candidates are the contacts plus pairs within 5 % of a radius."""
    before, _, path, _ = rest
    weight = np.linalg.norm(before.mass * before.gravity)
    assert np.linalg.norm(path.r0) < 1e-3 * weight
    assert path.contact.sum() == np.sum(before.fn > 0)
    gap = -path.frame.overlap[~path.contact]
    assert len(gap) > 0 and np.all(gap <= 0.05 * before.radius.min() + 1e-15)


def test_a_small_step_is_the_frozen_network(rest):
    """One step without an event is the frozen network's linear response (the same
    sliding rule: contacts exactly at their cap slide) to solver precision."""
    before, law, path, st = rest
    g0 = before.gravity
    one = incremental.advance(path, st, (1 - 1e-4) * g0, law)
    lin = frozen.solve(before, -1e-4 * g0, law, tol=1e-9)
    assert one.steps == 1 and path.changes(one)["opened"] == 0
    assert np.abs(disp(one) - lin.du).max() < 1e-9 * np.abs(lin.du).max()


def test_an_unloading_without_events_is_reversible(rest):
    """10 %: no contact opens, closes or slides on this pile, so the reload returns to the
    rest state to round-off and nothing is dissipated."""
    before, law, path, st = rest
    down = incremental.advance(path, st, 0.9 * before.gravity, law)
    ch = path.changes(down)
    assert ch["opened"] == ch["closed"] == ch["sliding"] == 0
    back = incremental.advance(path, down, before.gravity, law)
    assert np.abs(disp(back)).max() < 1e-9 * np.abs(disp(down)).max()
    assert back.dissipated == 0.0


def test_the_path_converges_with_the_step_and_keeps_the_contact_law(rest):
    """30 % (one contact opens, six slide): the path is the same for steps of 1 %, 0.5 %
    and 0.25 % of g within 1e-3 of its displacement (measured 3e-4: the sliding law is
    solved to a fixed point in each step, so the remaining error is the fixed point's
    tolerance), every state keeps |ft| <= mu fn, the out-of-balance force left is below
    1e-3 of the load's change (measured 2e-4), and the frictional dissipation agrees
    within 2 % (measured 0.8 %)."""
    before, law, path, st = rest
    g0 = before.gravity
    runs = {h: incremental.advance(path, st, 0.7 * g0, law, step=h)
            for h in (0.01, 0.005, 0.0025)}
    load = np.linalg.norm(before.mass * g0 * 0.3)
    for s in runs.values():
        ch = path.changes(s)
        assert ch["opened"] == 1 and ch["sliding"] > 0 and s.dissipated > 0
        assert np.all(np.abs(s.ft) <= path.mu_c * path.fn(s) * (1 + 1e-12))
        assert np.linalg.norm(path.imbalance(s) - path.r0) < 1e-3 * load
    q = [disp(runs[h]) for h in (0.01, 0.005, 0.0025)]
    for a in q[:2]:
        assert np.linalg.norm(a - q[2]) < 1e-3 * np.linalg.norm(q[2])
    d = [runs[h].dissipated for h in (0.01, 0.005, 0.0025)]
    assert max(d) - min(d) < 0.02 * d[2]


@pytest.fixture(scope="module")
def paper_pile():
    """The rest state of the paper's pile, seed 1 of the 8-pile ensemble (495 disks)."""
    d = np.load(DATA / "pile_seed1_rest.npz")
    frame = Frame.from_arrays(*(d[k] for k in ("width", "pos", "radius", "mass", "i", "j",
                                                  "normal", "fn", "ft", "gravity")))
    law = ContactLaw(kn=float(d["kn"]), kt=float(d["kt"]), eta_n=0.0, eta_t=0.0,
                     mu=float(d["mu"]), mu_base=float(d["mu_base"]))
    return frame, law


def test_the_paper_pile_meets_a_mechanism(paper_pile):
    """The contacts that open leave a disk without a stable support at 12.9 % unloading
    on seed 1 (the DEM's onset of dissipation there: 12.4 %), the same for steps of 0.25 %
    (cycle_paths, at the sweeps' step) and 0.125 % of g (measured 12.91 % both); the path
    ends there with the gravity it reached, and cycle_paths stops before the factor
    beyond."""
    frame, law = paper_pile
    g0 = frame.gravity
    out = incremental.cycle_paths(frame, law, [0.95, 0.8], cycle=False, step=0.0025)
    assert [r["factor"] for r in out["rows"]] == [0.95]
    assert "mechanism at g =" in out["breakdown"]["reason"]
    coarse = out["breakdown"]["gravity"] / g0
    assert out["breakdown"]["unloading"] == pytest.approx(1 - coarse)
    path, st = incremental.start(frame, law)
    with pytest.raises(incremental.Breakdown, match="mechanism at g =") as e:
        incremental.advance(path, st, 0.8 * g0, law, step=0.00125)
    fine = e.value.gravity / g0
    assert 0.85 < coarse < 0.9 and abs(coarse - fine) < 0.005
