"""The incremental quasi-static path (diskpile.theory.incremental) on the 60-disk pile."""

from __future__ import annotations

import numpy as np
import pytest

from diskpile import analysis
from diskpile.theory import frozen, incremental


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
    """30 % (one contact opens, six slide): the scheme is first order, the differences of
    successive step halvings halve (ratio 0.5 +- 0.2; measured 0.500, 0.500); every state
    keeps |ft| <= mu fn and the out-of-balance force left by the return mapping is of the
    order of the step (measured 1.14 step x the load's weight change)."""
    before, law, path, st = rest
    g0 = before.gravity
    runs = {h: incremental.advance(path, st, 0.7 * g0, law, step=h)
            for h in (0.01, 0.005, 0.0025)}
    for h, s in runs.items():
        ch = path.changes(s)
        assert ch["opened"] == 1 and ch["sliding"] > 0 and s.dissipated > 0
        assert np.all(np.abs(s.ft) <= path.mu_c * path.fn(s) * (1 + 1e-12))
        imbalance = np.linalg.norm(path.imbalance(s) - path.r0)
        assert imbalance < 2 * h * np.linalg.norm(before.mass * g0 * 0.3)
    q = [disp(runs[h]) for h in (0.01, 0.005, 0.0025)]
    d1, d2 = np.linalg.norm(q[0] - q[1]), np.linalg.norm(q[1] - q[2])
    assert 0.3 < d2 / d1 < 0.7 and d2 < 0.005 * np.linalg.norm(q[2])


def test_a_large_unloading_meets_a_mechanism(rest):
    """50 %: the contacts that open leave a disk without a stable support (~41 %, moving
    by < 1 % of g between steps 0.0025 and 0.00125: measured 40.6 % and 39.9 %); the path
    ends there, with the gravity it reached, and cycle_paths stops before the factor."""
    before, law, path, st = rest
    g0 = before.gravity
    reached = []
    for h in (0.0025, 0.00125):
        with pytest.raises(incremental.Breakdown, match="mechanism at g =") as e:
            incremental.advance(path, st, 0.5 * g0, law, step=h)
        reached.append(e.value.gravity / g0)
    assert 0.5 < reached[0] < 0.7 and abs(reached[0] - reached[1]) < 0.01
    out = incremental.cycle_paths(before, law, [0.9, 0.5], cycle=False)
    assert [r["factor"] for r in out["rows"]] == [0.9]
    assert out["breakdown"]["unloading"] == pytest.approx(1 - reached[0])
