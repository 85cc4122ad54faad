"""Love-Weber stress and slice profiles against hand computations and NumPy loops."""

from __future__ import annotations

import numpy as np
import pytest

from diskpile.frame import Frame, FrameError
from diskpile.measure import profiles, stress


def _frame_one_disk_on_base(delta=1e-6):
    r, m, g = 0.004, 3.2e-4, 10.0
    return Frame.from_arrays(0.1, [[0.05, r - delta]], [r], [m], [0], [-1], [[0.0, -1.0]],
                             [m * g], [0.0], g)


def test_disk_on_base_by_hand():
    f = _frame_one_disk_on_base()
    s = stress.per_disk(f, np.array([2e-5]))[0]
    r = 0.004 - 0.5e-6   # arm to the middle of the overlap
    np.testing.assert_allclose(s, [[0, 0], [0, -3.2e-3 * r / 2e-5]], rtol=1e-12, atol=1e-20)


def test_moment_sums_match_a_plain_loop(reference):
    fr = Frame.from_state(reference.stages["before"].state, 10.0)
    want = np.zeros((fr.n, 2, 2))
    t = fr.tangent
    for c in range(len(fr.i)):
        a = fr.i[c]
        fa = -fr.fn[c] * fr.normal[c] + fr.ft[c] * t[c]
        ra = (fr.radius[a] - 0.5 * fr.overlap[c]) * fr.normal[c]
        want[a] += np.outer(fa, ra)
        if fr.j[c] >= 0:
            b = fr.j[c]
            rb = ra - fr.branch[c]
            want[b] += np.outer(-fa, rb)
    np.testing.assert_allclose(stress.moment_sums(fr), want, rtol=1e-12, atol=1e-18)


def test_stress_at_rest_is_symmetric_and_sums_to_the_contact_virial(reference):
    fr = Frame.from_state(reference.stages["before"].state, 10.0)
    m = stress.moment_sums(fr)
    scale = np.abs(m).max()
    # moment balance of each force-carrying disk: the antisymmetric part is the residual
    # torque of the relaxation (unbalanced ratio < 1e-4)
    asym = np.abs(m[:, 0, 1] - m[:, 1, 0])
    assert asym.max() < 1e-3 * scale
    # sum over disks = sum over disk-disk contacts of f ⊗ (x_j - x_i) + base contacts
    disk = ~fr.base
    virial = np.einsum("ck,cl->kl", fr.force[disk], fr.branch[disk])
    virial += np.einsum("ck,cl->kl", fr.force[fr.base], fr.arm_i[fr.base])
    np.testing.assert_allclose(m.sum(axis=0), virial, rtol=1e-10, atol=1e-12 * scale)
    # vertical equilibrium of the whole pile: sum of sigma_22 V = - sum m g y (to rest)
    weight_moment = -(fr.mass * fr.gravity * fr.pos[:, 1]).sum()
    assert m.sum(axis=0)[1, 1] == pytest.approx(weight_moment, rel=2e-3)


def test_increment_uses_the_before_areas(reference):
    b = Frame.from_state(reference.stages["before"].state, 10.0)
    a = Frame.from_state(reference.stages["after"].state, 9.0)
    areas = np.full(b.n, 5e-5)
    d = stress.increment(b, a, areas)
    np.testing.assert_allclose(d, stress.per_disk(a, areas) - stress.per_disk(b, areas),
                               rtol=1e-10, atol=1e-16)
    assert np.mean(d[:, 1, 1]) > 0   # less gravity: less compression (tension positive)
    np.testing.assert_allclose(stress.paper_areas(b, 0.8), np.pi * b.radius**2 / 0.8)


def test_slices_and_line_fit():
    rng = np.random.default_rng(1)
    y = rng.uniform(0, 0.1, 400)
    w = rng.uniform(1, 2, 400)
    field = 3.0 * y - 0.2 + rng.normal(0, 1e-3, 400)
    p = profiles.slices(y, field, w, 0.012)
    k = np.floor(y / 0.012).astype(int)
    for s, c in enumerate(np.unique(k)):
        sel = k == c
        assert p.value[s] == pytest.approx(np.sum(w[sel] * field[sel]) / w[sel].sum())
        assert p.count[s] == sel.sum()
    fit = profiles.fit_line(p.mean_y, p.value)
    assert fit.slope == pytest.approx(3.0, abs=5 * fit.slope_err + 1e-3)
    assert fit.intercept == pytest.approx(-0.2, abs=5 * fit.intercept_err + 1e-4)
    ref = np.polyfit(p.mean_y, p.value, 1, cov=True)
    assert fit.slope == pytest.approx(ref[0][0], rel=1e-10)
    assert fit.slope_err == pytest.approx(np.sqrt(ref[1][0, 0]), rel=1e-6)


@pytest.mark.parametrize("change, match", [
    (dict(pos=[[0.05, np.nan]]), "NaN"),
    (dict(pos=[[0.05, -0.01]]), "below the base"),
    (dict(radius=[-1.0]), "positive"),
    (dict(j=[5]), "out of range"),
    (dict(normal=[[0.0, -2.0]]), "unit"),
])
def test_bad_frames_are_refused(change, match):
    args = dict(width=0.1, pos=[[0.05, 0.004]], radius=[0.004], mass=[3e-4], i=[0], j=[-1],
                normal=[[0.0, -1.0]], fn=[3e-3], ft=[0.0], gravity=10.0)
    args.update(change)
    with pytest.raises(FrameError, match=match):
        Frame.from_arrays(**args)


def test_overlapping_disks_and_empty_contacts():
    with pytest.raises(FrameError, match="overlap"):
        Frame.from_arrays(0.1, [[0.05, 0.004], [0.0575, 0.004]], [0.004] * 2, [3e-4] * 2,
                          [0], [1], [[1.0, 0.0]], [1.0], [0.0], 10.0)
    f = Frame.from_arrays(0.1, [[0.05, 0.02]], [0.004], [3e-4], [], [], np.zeros((0, 2)),
                          [], [], 10.0)
    assert stress.moment_sums(f).sum() == 0.0


def test_method_of_planes_carries_the_weight_above(reference):
    fr = Frame.from_state(reference.stages["before"].state, 10.0)
    y = fr.pos[:, 1]
    planes = np.linspace(0.5, 4.0, 15) * 0.008
    t = stress.plane_traction(fr, planes)
    weight_above = np.array([fr.mass[y > p].sum() for p in planes]) * 10.0 / fr.width
    # exact up to the residual forces of the rest state (unbalanced ratio < 1e-4)
    np.testing.assert_allclose(t[:, 1], -weight_above, rtol=2e-3)
    assert np.abs(t[:, 0]).max() < 2e-3 * weight_above.max()


def test_slab_stress_by_hand():
    # disk 0 sits on the base, disk 1 on top of it (branch 0.008 m up), disk 2 beside
    # disk 1 (a horizontal branch); forces on i chosen freely, the sums are linear in them
    r, m, g, w = 0.004, 3.2e-4, 10.0, 0.1
    pos = [[0.05, r - 1e-6], [0.05, 3 * r - 1e-6], [0.05 + 2 * r - 1e-6, 3 * r - 1e-6]]
    f = Frame.from_arrays(w, pos, [r] * 3, [m] * 3, [0, 0, 1], [-1, 1, 2],
                          [[0.0, -1.0], [0.0, 1.0], [1.0, 0.0]], [2.0, 1.0, 0.5],
                          [0.3, 0.2, 0.1], g)
    width = 0.004
    centres = np.array([0.002, 0.006, 0.010, 0.014])
    s = stress.slab_stress(f, centres, width)
    assert s.shape == (4, 2, 2)
    fo, arm = f.force, f.arm_i
    b01 = np.array([0.0, 2 * r])
    y0, y1 = pos[0][1], pos[1][1]
    expected = np.zeros((4, 2, 2))
    for k, c in enumerate(centres):
        lo, hi = c - width / 2, c + width / 2
        # base contact: the segment from the centre of disk 0 down to its contact point
        ylo = y0 + arm[0, 1]
        expected[k] += np.outer(fo[0], arm[0]) * max(0.0, min(hi, y0) - max(lo, ylo)) / (y0 - ylo)
        expected[k] += np.outer(fo[1], b01) * max(0.0, min(hi, y1) - max(lo, y0)) / (y1 - y0)
        if lo <= y1 < hi:                  # horizontal: wholly in the slab of its height
            expected[k] += np.outer(fo[2], [2 * r - 1e-6, 0.0])
    np.testing.assert_allclose(s, expected / (w * width), rtol=1e-12, atol=1e-12)
    # the base contact point lies in the overlap, 0.5 um below y = 0: that bit of the
    # base segment is in no slab
    total = s.sum(axis=0) * w * width
    assert total[1, 1] == pytest.approx(fo[0, 1] * (arm[0, 1] + 0.5e-6) + fo[1, 1] * b01[1],
                                        rel=1e-12)


def test_slab_stress_is_the_slab_mean_of_the_plane_traction(reference):
    fr = Frame.from_state(reference.stages["before"].state, 10.0)
    width = 0.012
    centres = np.array([1.5, 2.3, 3.0]) * 0.008       # above every base contact
    s = stress.slab_stress(fr, centres, width)
    n = 4000
    for k, c in enumerate(centres):
        planes = c - width / 2 + (np.arange(n) + 0.5) * width / n
        t = stress.plane_traction(fr, planes).mean(axis=0)
        # midpoint rule on a piecewise-constant traction: error <= jumps * step
        np.testing.assert_allclose(s[k, :, 1], t, rtol=2e-3, atol=1e-3 * abs(t[1]))
        # the weight above, averaged over the same planes
        above = np.array([fr.mass[fr.pos[:, 1] > p].sum() for p in planes])
        assert stress.weight_stress(fr, [c], width)[0] == pytest.approx(
            -10.0 / fr.width * above.mean(), rel=2e-3)
    # at rest the coarse-grained stress carries the weight above (residual forces only)
    np.testing.assert_allclose(s[:, 1, 1], stress.weight_stress(fr, centres, width), rtol=2e-3)
