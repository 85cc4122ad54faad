"""The frozen contact network's linear response (diskpile.theory.frozen) against analytic
spring series, equilibrium, a dense NumPy twin and the dynamic DEM."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from diskpile.frame import Frame
from diskpile.law import ContactLaw
from diskpile.measure import stress
from diskpile.protocol import Experiment
from diskpile.theory import frozen

LAW = ContactLaw()  # kn 1.27e4, kt 2.54e3, mu 0.4
R, M, G = 0.004, 3.2e-4, 10.0


def column(k: int, dx: float = 0.0) -> Frame:
    """k equal disks stacked on the base, at rest under G (overlaps = load / kn)."""
    carried = M * G * np.arange(k, 0, -1)        # load through the contact below disk q
    y = np.empty(k)
    y[0] = R - carried[0] / LAW.kn
    for q in range(1, k):
        y[q] = y[q - 1] + 2 * R - carried[q] / LAW.kn
    pos = np.column_stack([0.05 + dx * np.arange(k), y])
    i = np.concatenate([[0], np.arange(k - 1)])
    j = np.concatenate([[-1], np.arange(1, k)])
    normal = np.array([[0.0, -1.0]] + [[0.0, 1.0]] * (k - 1))
    return Frame.from_arrays(0.1, pos, [R] * k, [M] * k, i, j, normal, carried, np.zeros(k), G)


def hex_network(nx: int, ny: int, seed: int = 0, squeeze=1e-3, jitter=2e-4) -> Frame:
    """A jittered, slightly squeezed hexagonal network of nx*ny disks on the base."""
    rng = np.random.default_rng(seed)
    a = 2 * R * (1 - squeeze)
    ix, iy = (v.ravel() for v in np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij"))
    pos = np.column_stack([(ix + 0.5 * (iy % 2)) * a, R * (1 - squeeze)
                           + iy * a * np.sqrt(3) / 2])
    pos += rng.uniform(-jitter, jitter, pos.shape) * R

    def idx(p, q):
        return (p % nx) * ny + q

    k, up, odd = idx(ix, iy), iy < ny - 1, iy % 2 == 1
    bot = np.flatnonzero(iy == 0)
    i = np.concatenate([k, k[up], k[up], bot])
    j = np.concatenate([idx(ix + 1, iy), idx(np.where(odd, ix, ix - 1), iy + 1)[up],
                        idx(np.where(odd, ix + 1, ix), iy + 1)[up], np.full(len(bot), -1)])
    width = nx * a
    d = np.where(j[:, None] >= 0, pos[np.maximum(j, 0)] - pos[i], [0.0, -1.0])
    d[:, 0] -= width * np.round(d[:, 0] / width) * (j >= 0)
    overlap = np.where(j >= 0, 2 * R - np.hypot(*d.T), R - pos[i, 1])
    fn = LAW.kn * np.maximum(overlap, 1e-9)
    ft = rng.uniform(-0.1, 0.1, len(i)) * fn
    return Frame.from_arrays(width, pos, np.full(len(pos), R), np.full(len(pos), M), i, j,
                             d / np.hypot(*d.T)[:, None], fn, ft, G)


def wedge(tie: float, g: float = G) -> Frame:
    """Two disks side by side on the base, touching (the "tie" contact 0, normal force
    ``tie`` [N]), and a third resting on both (60 degrees), at rest under g: the tie is
    the network's one self-stress, so the other contact forces follow from balance. With
    tie = 0 the pile is statically determinate (|ft| / fn = tan 15 deg at every contact)."""
    pos = np.array([[0.05 - R, R], [0.05 + R, R], [0.05, R + np.sqrt(3) * R]])
    i, j = np.array([0, 0, 1, 0, 1]), np.array([1, 2, 2, -1, -1])
    d = np.where(j[:, None] >= 0, pos[np.maximum(j, 0)] - pos[i], [0.0, -1.0])
    args = (0.2, pos, [R] * 3, [M] * 3, i, j, d / np.hypot(*d.T)[:, None])
    probe = Frame.from_arrays(*args, np.ones(5), np.zeros(5), g)
    net = frozen.network(probe, LAW)
    a = np.hstack([net.bn.T.toarray(), -net.bt.T.toarray()])  # (9, 10): (fn, ft) -> force
    rhs = -frozen.load(probe, g)                              # contacts balance gravity
    rest, *_ = np.linalg.lstsq(a[:, 1:], rhs - a[:, 0] * tie, rcond=None)
    f = np.concatenate([[tie], rest])
    assert np.abs(a @ f - rhs).max() < 1e-12 * M * g
    return Frame.from_arrays(*args, f[:5], f[5:], g)


def balance(frame: Frame, res: frozen.FrozenResponse, dg: float) -> np.ndarray:
    """(N, 3) net force increment (x, y) and torque / radius on each disk, load included."""
    f = -res.dfn[:, None] * frame.normal + res.dft[:, None] * frame.tangent
    out = np.zeros((frame.n, 3))
    np.add.at(out[:, :2], frame.i, f)
    np.add.at(out[:, 2], frame.i, res.dft)             # torque a dft with a = radius
    disk = ~frame.base
    np.add.at(out[:, :2], frame.j[disk], -f[disk])
    np.add.at(out[:, 2], frame.j[disk], res.dft[disk])
    out[:, 1] -= frame.mass * dg
    return out


# -- 1. analytic spring series ---------------------------------------------------------
def test_single_disk_on_base_rises_by_weight_over_kn():
    dg = -1.0
    res = frozen.solve(column(1), dg, LAW)
    assert res.du[0, 1] > 0                            # less gravity: the disk rises
    np.testing.assert_allclose(res.du[0, 1], -M * dg / LAW.kn, rtol=1e-10)
    assert abs(res.du[0, 0]) < 1e-20 and abs(res.dtheta[0]) < 1e-20
    np.testing.assert_allclose(res.dfn, [M * dg], rtol=1e-12)
    assert res.local_modes == 1                        # rolling on the base
    assert res.residual < 1e-12


def test_column_of_five_is_a_spring_series():
    k, dg = 5, -0.7
    res = frozen.solve(column(k), dg, LAW)
    step = -dg * M * np.arange(k, 0, -1) / LAW.kn       # stretch of the contact below q
    np.testing.assert_allclose(res.du[:, 1], np.cumsum(step), rtol=1e-10)
    np.testing.assert_allclose(res.dfn, M * dg * np.arange(k, 0, -1), rtol=1e-10)
    np.testing.assert_allclose(res.du[:, 0], 0, atol=1e-20)
    # x-theta: 10 dofs, 5 tangential springs -> 5 zero modes (gear/rolling chains), all
    # found (1 local, the top disk's rolling; 4 collective) and fixed
    assert res.local_modes + res.collective_modes == 5
    assert res.fixed_dofs == 5 and len(res.unsupported) == 0
    assert res.residual < 1e-12


# -- 2. equilibrium ---------------------------------------------------------------------
@pytest.mark.parametrize("pile, sliding", [("reference", "normal"), ("reference", "keep"),
                                           ("hex", "normal"), ("hex", "drop")])
def test_force_and_moment_balance(reference, pile, sliding):
    if pile == "reference":
        before = Frame.from_state(reference.stages["before"].state, 10.0)
        tol = 0.3     # a loose tolerance turns the most loaded contacts into sliding ones
    else:
        before = hex_network(12, 12, seed=0)
        tol = 0.8     # |ft| >= 0.08 fn: 66 of 420 contacts
    dg = -1.0
    res = frozen.solve(before, dg, LAW, tol=tol, sliding=sliding)
    assert res.n_sliding > 0
    scale = np.max(before.mass) * abs(dg)
    assert np.abs(balance(before, res, dg)).max() < 1e-9 * scale
    base = before.base & res.keep
    np.testing.assert_allclose(res.dfn[base].sum(), before.mass.sum() * dg, rtol=1e-10)
    if sliding == "normal":
        assert np.all(res.dft[res.sliding] == 0) and np.any(res.dfn[res.sliding] != 0)
    if sliding == "drop":
        assert np.all(res.dfn[res.sliding] == 0)
    assert res.residual < 1e-10


def test_a_disk_on_one_oblique_contact_is_a_mechanism():
    # what dropping a loaded contact of a disk with two leaves: a disk on one oblique
    # contact, which the load rolls off; this must raise, not return garbage
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    pos = np.array([[0.05, R * (1 - 1e-4)], [0.05 + 2 * R * (1 - 1e-4) * c,
                                              R * (1 - 1e-4) + 2 * R * (1 - 1e-4) * s]])
    fn = LAW.kn * 1e-4 * R * np.ones(2)
    before = Frame.from_arrays(0.2, pos, np.full(2, R), np.full(2, M), [0, 0], [1, -1],
                               [[c, s], [0.0, -1.0]], fn, np.zeros(2), G)
    with pytest.raises(frozen.FrozenError, match="mechanism"):
        frozen.solve(before, -1.0, LAW)


def test_after_frame_feeds_the_measurements(reference):
    before = Frame.from_state(reference.stages["before"].state, 10.0)
    res = frozen.solve(before, -1.0, LAW)
    after = frozen.frozen_after_frame(before, res)
    assert after.gravity == pytest.approx(9.0)
    np.testing.assert_allclose(after.pos, before.pos + res.du, rtol=0, atol=0)
    np.testing.assert_allclose(after.fn, before.fn + res.dfn, rtol=0, atol=0)
    # the base carries the weight at g + dg; the Love-Weber increments are finite
    np.testing.assert_allclose(after.fn[after.base].sum(), before.fn[before.base].sum()
                               + before.mass.sum() * -1.0, rtol=1e-12)
    ds = stress.increment(before, after, np.full(before.n, 1e-4))
    assert np.all(np.isfinite(ds))


def test_unsupported_disk_is_reported_and_an_unbalanced_mechanism_raises():
    fr = column(2)
    # add a third disk far away with no contact: fixed, its load reported as lost
    three = Frame.from_arrays(fr.width, np.vstack([fr.pos, [[0.08, 0.02]]]),
                              [R] * 3, [M] * 3, fr.i, fr.j, fr.normal, fr.fn, fr.ft, G)
    res = frozen.solve(three, -1.0, LAW)
    assert list(res.unsupported) == [2] and res.fixed_dofs >= 3
    assert res.lost_load == pytest.approx(1 / np.sqrt(3), rel=1e-12)
    assert np.all(res.du[2] == 0)
    # a disk resting on another through one oblique contact can roll off: the load
    # drives that zero mode, so there is no static answer
    c = np.array([0.05, R])
    n = np.array([np.sqrt(0.5), np.sqrt(0.5)])
    oblique = Frame.from_arrays(0.1, [c, c + 2 * R * n], [R, R], [M, M], [0, 0], [-1, 1],
                                [[0, -1], n], [2 * M * G, 1e-3], [0, 0], G)
    with pytest.raises(frozen.FrozenError, match="mechanism"):
        frozen.solve(oblique, -1.0, LAW)


# -- 2b. unilateral network ----------------------------------------------------------------
@pytest.mark.parametrize("pile, dg, kw", [("reference", -1.0, {}),
                                          ("reference", -1.0, {"tol": 0.3}),
                                          ("wedge", -1.0, {"tol": 0.5, "sliding": "keep"})])
def test_unilateral_equals_bilateral_without_tension_or_slip(reference, pile, dg, kw):
    if pile == "reference":
        before = Frame.from_state(reference.stages["before"].state, 10.0)
    else:
        before = wedge(0.01 * M * G)       # a reduction compresses the tie: nothing opens
    bi = frozen.solve(before, dg, LAW, **kw)
    assert bi.n_sliding > 0 or "tol" not in kw
    mu_c = np.where(before.base, LAW.mu_base, LAW.mu)
    fn1, ft1 = before.fn + bi.dfn, before.ft + bi.dft
    spring = bi.keep & ~(bi.sliding & (bi.sliding_mode == "normal"))   # contacts with kt
    assert not np.any(bi.keep & (fn1 < 0))
    assert not np.any(spring & (np.abs(ft1) > mu_c * fn1))
    assert not bi.opened.any() and not bi.freed.any() and bi.iterations == 0
    uni = frozen.solve_unilateral(before, dg, LAW, **kw)
    assert uni.iterations == 1 and not uni.opened.any() and not uni.freed.any()
    assert uni.n_sliding == bi.n_sliding and np.array_equal(uni.keep, bi.keep)
    for name in ("du", "dtheta", "dfn", "dft"):
        want = getattr(bi, name)
        np.testing.assert_allclose(getattr(uni, name), want, rtol=0,
                                   atol=1e-12 * np.abs(want).max(), err_msg=name)


def test_unilateral_opens_the_tie_of_a_wedge():
    # a gravity increase presses the top disk between the two bottom ones, which the
    # bilateral network holds together by pulling on their tie (0.01 of a weight): the
    # unilateral network opens it, and the rest is the statically determinate wedge at g + dg
    tie, dg = 0.01 * M * G, 3.0
    before = wedge(tie)
    bi = frozen.solve(before, dg, LAW)
    assert before.fn[0] + bi.dfn[0] < 0 and np.all(before.fn[1:] + bi.dfn[1:] > 0)
    uni = frozen.solve_unilateral(before, dg, LAW)
    assert list(np.flatnonzero(uni.opened)) == [0] and not uni.freed.any()
    assert uni.iterations == 2 and not uni.keep[0] and np.all(uni.keep[1:])
    assert uni.dfn[0] == -before.fn[0] and uni.dft[0] == -before.ft[0]
    fn1, ft1 = before.fn + uni.dfn, before.ft + uni.dft
    assert np.all(fn1[uni.keep] > 0)
    assert np.all(np.abs(ft1) <= LAW.mu * fn1 + 1e-15)
    assert len(uni.unsupported) == 0 and uni.residual < 1e-12
    assert np.abs(balance(before, uni, dg)).max() < 1e-9 * M * abs(dg)
    free_wedge = wedge(0.0, G + dg)
    np.testing.assert_allclose(fn1, free_wedge.fn, rtol=0, atol=1e-12 * M * G)
    np.testing.assert_allclose(ft1, free_wedge.ft, rtol=0, atol=1e-12 * M * G)
    after = uni.after_frame(before)
    assert after.fn[0] == 0 and after.ft[0] == 0
    np.testing.assert_allclose(after.fn[after.base].sum(), 3 * M * (G + dg), rtol=1e-12)
    with pytest.raises(frozen.FrozenError, match="max_iter = 1"):
        frozen.solve_unilateral(before, dg, LAW, max_iter=1)


def test_unilateral_frees_base_contacts_over_mu_base():
    # a reduction raises |ft| / fn at the base of the wedge from 0.092 to 0.099 (the disk
    # contacts: 0.279 -> 0.302, below mu = 0.4): over mu_base = 0.095, both base contacts
    # are freed; their tangential force is then held (0.103 fn afterwards: the stated
    # approximation), and the three disks still balance on the normal springs
    law = dataclasses.replace(LAW, mu_base=0.095)
    before, dg = wedge(0.01 * M * G), -1.0
    uni = frozen.solve_unilateral(before, dg, law)
    assert list(np.flatnonzero(uni.freed)) == [3, 4] and not uni.opened.any()
    assert uni.iterations == 2 and np.all(uni.keep) and uni.n_sliding == 0
    assert np.all(uni.dft[uni.freed] == 0) and np.all(uni.dfn[uni.freed] != 0)
    fn1, ft1 = before.fn + uni.dfn, before.ft + uni.dft
    assert np.all(np.abs(ft1[:3]) <= law.mu * fn1[:3])
    assert np.abs(balance(before, uni, dg)).max() < 1e-9 * M * abs(dg)
    assert uni.residual < 1e-12


def test_unilateral_reference_pile_under_a_large_reduction(reference):
    """dg = -3 (g 10 -> 7): the bilateral network puts 2 contacts in tension and 10 over
    their cap. Both tensile contacts belong to disk 0, a disk on the base pressed down by
    one neighbour; opened one per solve, the first leaves it on its base contact, free to
    roll: that local zero mode carries the rest state's own imbalance (released with the
    opened force), which no equilibrium carries: it is counted as lost load, not as
    residual, so the solve is exact on the rest (before that rule: a residual of a few
    1e-5, accepted only with max_residual = 1e-4)."""
    before = Frame.from_state(reference.stages["before"].state, 10.0)
    dg = -3.0
    bi = frozen.solve(before, dg, LAW)
    uni = frozen.solve_unilateral(before, dg, LAW)
    assert uni.residual < 1e-9 and 1e-6 < uni.lost_load < 1e-3
    assert uni.opened.any() and uni.freed.any() and uni.iterations >= 2
    assert not np.any(uni.opened & uni.freed) and not np.any(uni.keep & uni.opened)
    mu_c = np.where(before.base, LAW.mu_base, LAW.mu)
    fn1, ft1 = before.fn + uni.dfn, before.ft + uni.dft
    assert np.all(fn1[uni.keep] >= 0)
    stuck = uni.keep & ~uni.freed & ~uni.sliding       # the contacts with a tangential spring
    assert np.all(np.abs(ft1[stuck]) <= mu_c[stuck] * fn1[stuck])
    assert np.all(uni.dft[uni.freed] == 0)             # freed: tangential force held
    np.testing.assert_array_equal(fn1[uni.opened], 0)
    np.testing.assert_array_equal(ft1[uni.opened], 0)
    supported = np.ones(before.n, bool)
    supported[uni.unsupported] = False
    # the rolling disk 0 keeps the rest state's imbalance (~7e-5 of its weight)
    assert np.abs(balance(before, uni, dg)[supported]).max() < 1e-3 * before.mass.max() * 10
    # softer: the load does at least the bilateral work
    f = frozen.load(before, dg)
    assert f @ uni.dq >= (1 - 1e-9) * (f @ bi.dq) > 0
    after = uni.after_frame(before)
    assert np.all(after.fn >= 0)
    assert np.all(np.isfinite(stress.increment(before, after, np.full(before.n, 1e-4))))


def test_drop_and_free_masks_remove_exactly_their_springs():
    before = hex_network(6, 6, seed=1)
    full = frozen.network(before, LAW)
    c = 7
    mask = np.zeros(len(before.i), bool)
    mask[c] = True
    bn, bt = full.bn[c].toarray(), full.bt[c].toarray()
    k_n, k_t = LAW.kn * bn.T @ bn, LAW.kt * bt.T @ bt
    k = full.stiffness.toarray()
    dropped = frozen.network(before, LAW, drop=mask)
    freed = frozen.network(before, LAW, free=mask)
    assert not dropped.keep[c] and dropped.kn[c] == 0 and dropped.kt[c] == 0
    assert freed.keep[c] and freed.kn[c] == LAW.kn and freed.kt[c] == 0
    tol = 1e-12 * np.abs(k).max()
    np.testing.assert_allclose(k - frozen.stiffness(before, LAW, drop=mask).toarray(),
                               k_n + k_t, rtol=0, atol=tol)
    np.testing.assert_allclose(k - frozen.stiffness(before, LAW, free=mask).toarray(), k_t,
                               rtol=0, atol=tol)
    res = frozen.solve(before, -1.0, LAW, drop=mask)
    assert res.dfn[c] == 0 and res.dft[c] == 0 and not res.keep[c]
    with pytest.raises(frozen.FrozenError, match="drop must be"):
        frozen.network(before, LAW, drop=mask[1:])


# -- 3. NumPy twin ------------------------------------------------------------------------
def _dense_by_loop(frame: Frame) -> np.ndarray:
    n = frame.n
    k = np.zeros((3 * n, 3 * n))
    for c in range(len(frame.i)):
        if frame.fn[c] <= 0:
            continue
        a, b = frame.i[c], frame.j[c]
        nrm = frame.normal[c]
        t = np.array([-nrm[1], nrm[0]])
        # Delta = u_B - u_A - (a_A th_A + a_B th_B) t as rows over (q_A, q_B)
        rn = {a: np.array([-nrm[0], -nrm[1], 0.0])}
        rt = {a: np.array([-t[0], -t[1], -frame.radius[a]])}
        if b >= 0:
            rn[b] = np.array([nrm[0], nrm[1], 0.0])
            rt[b] = np.array([t[0], t[1], -frame.radius[b]])
        for p in rn:
            for q in rn:
                k[3 * p:3 * p + 3, 3 * q:3 * q + 3] += (LAW.kn * np.outer(rn[p], rn[q])
                                                        + LAW.kt * np.outer(rt[p], rt[q]))
    return k


def _energy(frame: Frame, q: np.ndarray) -> float:
    q = q.reshape(-1, 3)
    a, b, base = frame.i, np.maximum(frame.j, 0), frame.base
    t = frame.tangent
    ub = np.where(base[:, None], 0.0, q[b, :2])
    thb = np.where(base, 0.0, q[b, 2])
    delta = (ub - q[a, :2] - (frame.radius[a] * q[a, 2]
                              + frame.radius[b] * thb)[:, None] * t)
    on = frame.fn > 0
    dn = np.sum(delta * frame.normal, 1)[on]
    dt = np.sum(delta * t, 1)[on]
    return 0.5 * (LAW.kn * dn @ dn + LAW.kt * dt @ dt)


def test_sparse_stiffness_matches_a_dense_loop_and_the_energy(reference):
    fr = Frame.from_state(reference.stages["before"].state, 10.0)
    k = frozen.stiffness(fr, LAW).toarray()
    s = np.column_stack([np.ones(fr.n), np.ones(fr.n), 1 / fr.radius]).ravel()
    scaled = s[:, None] * k * s[None, :]               # all entries in N/m
    loop = s[:, None] * _dense_by_loop(fr) * s[None, :]
    tol = 1e-10 * np.abs(scaled).max()
    assert np.abs(scaled - loop).max() < tol
    # polarisation of the quadratic energy: K_pq = W(e_p + e_q) - W(e_p) - W(e_q)
    m = 3 * fr.n
    e = np.diag(s)                                     # unit scaled dofs: q = s z
    w1 = np.array([_energy(fr, e[p]) for p in range(m)])
    pol = np.empty((m, m))
    for p in range(m):
        for q in range(p, m):
            pol[p, q] = pol[q, p] = _energy(fr, e[p] + e[q]) - w1[p] - w1[q]
    np.fill_diagonal(pol, 2 * w1)
    assert np.abs(scaled - pol).max() < tol
    assert np.abs(scaled - scaled.T).max() < tol


# -- 4. against the DEM -------------------------------------------------------------------
def test_frozen_response_matches_the_dem_at_rest(reference, small_cfg, tmp_path):
    """1 % gravity reduction with a tight rest rule. The reference "before" state (at rest
    to 1e-4) is first relaxed again under the tight rule at g = 10, so that its residual
    imbalance does not pollute the increments; then the engine runs perturb (x 0.99) and
    relax_after. We compare du of the force-carrying disks (>= 2 contacts; the two
    rattlers roll freely on the base) with the frozen solve on the tightly relaxed
    "before" frame: measured 2.3e-4 for the norm of the du_y error over the norm of du_y
    (6e-4 for the largest per-disk error over max |du_y|); slice means (1.5 D_max, 4
    slices) agree to 1e-4 to 2e-4. Asserted: below 3 % (the issue's acceptance)."""
    relax = dataclasses.replace(small_cfg.relax, unbalanced=1e-7, max_speed=1e-8,
                                kinetic_per_disk=1e-20, max_time=10.0)
    cfg = dataclasses.replace(small_cfg, relax=relax,
                              perturb=dataclasses.replace(small_cfg.perturb, factor=0.99))
    run = Experiment(cfg, tmp_path, stages=("relax", "perturb", "relax_after"),
                     start=reference.stages["before"].state, quiet=True).run()
    for name in ("before", "after"):
        assert run.stages[name].attrs["status"] == "at_rest"
    before = Frame.from_state(run.stages["before"].state, run.stages["before"].attrs["gravity"])
    after = Frame.from_state(run.stages["after"].state, run.stages["after"].attrs["gravity"])
    dg = after.gravity - before.gravity
    assert dg == pytest.approx(-0.1)
    res = frozen.solve(before, dg, small_cfg.contact_law())
    assert res.n_sliding == 0 and res.residual < 1e-10
    contacts = np.bincount(np.concatenate([before.i, before.j[before.j >= 0]]),
                           minlength=before.n)
    carry = contacts >= 2
    du = (after.pos - before.pos)[carry]
    err = res.du[carry] - du
    rel_y = np.linalg.norm(err[:, 1]) / np.linalg.norm(du[:, 1])
    rel_x = np.linalg.norm(err[:, 0]) / np.linalg.norm(du[:, 1])
    assert rel_y < 0.03 and rel_x < 0.03
    # slices of 1.5 D_max: mean du_y, frozen against DEM
    y = before.pos[carry, 1]
    sl = np.floor(y / (1.5 * small_cfg.d_max)).astype(int)
    for s_ in np.unique(sl):
        on = sl == s_
        dem, fro = du[on, 1].mean(), res.du[carry][on, 1].mean()
        assert abs(fro - dem) < 0.03 * abs(dem), (s_, fro, dem)


# -- scaling ------------------------------------------------------------------------------
def test_ten_thousand_disk_network_solves():
    # its speed is measured in benchmarks/lammps_analysis.py, not asserted here
    fr = hex_network(100, 100)
    res = frozen.solve(fr, -1.0, LAW)
    assert res.residual < 1e-9 and res.fixed_dofs == 0
    assert np.abs(balance(fr, res, -1.0)).max() < 1e-9 * M
