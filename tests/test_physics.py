"""The engine against analytic mechanics: collisions, energy, rolling, friction, statics,
periodicity, blow-up detection and thread determinism."""

from __future__ import annotations

import numpy as np
import pytest

from diskpile.box import Box
from diskpile.native import BlowUpError, Engine
from diskpile.law import ContactLaw
from diskpile.restitution import clamped_collision, damping_ratio_for_restitution
from diskpile.state import disks

from conftest import AREAL, DT, R76, R8, jittered_packing

G = 10.0


def _collide(law, r1, r2, base, v0=0.05, dt=DT):
    """Head-on collision; returns (measured e, force-carrying duration [s], m_eff)."""
    box = Box(0.3)
    if base:
        st = disks(box, [[0.1, r1 + 1e-6]], [r1], AREAL, vel=[[0.0, -v0]])
        m_eff = st.mass[0]
    else:
        st = disks(box, [[0.1, 0.1], [0.1 + r1 + r2 + 1e-6, 0.1]], [r1, r2], AREAL,
                   vel=[[v0, 0.0], [-v0, 0.0]])
        m_eff = st.mass[0] * st.mass[1] / st.mass.sum()
    eng = Engine(st, law, dt=dt, gravity=0.0)
    steps_touching = 0
    was = False
    for _ in range(20000):
        eng.advance(1)
        c = eng.state().contacts
        on = (c.fn_base[0] if base else c.fn.sum()) > 0
        steps_touching += on
        if was and not on:
            break
        was = was or on
    v = eng.state().vel
    rel_after = v[0, 1] if base else v[1, 0] - v[0, 0]
    e = rel_after / (v0 if base else 2 * v0)
    return e, steps_touching * dt, m_eff


@pytest.mark.parametrize("base", [False, True])
@pytest.mark.parametrize("radii", [(R8, R8), (R76, R8)])
def test_head_on_collision_matches_clamped_solution(base, radii):
    law = ContactLaw()
    e, tc, m_eff = _collide(law, *radii, base=base)
    e_ref, tc_ref = clamped_collision(law.kn, law.eta_n, m_eff)
    assert e == pytest.approx(e_ref, rel=5e-3)
    assert tc == pytest.approx(tc_ref, rel=5e-3)
    assert 0.35 < e_ref < 0.6   # the clamped e of Table 1's eta (not its quoted 0.6)


@pytest.mark.parametrize("base", [False, True])
def test_restitution_mode_gives_the_requested_e(base):
    law = ContactLaw(damping_ratio_n=damping_ratio_for_restitution(0.6))
    for radii in [(R8, R8), (R76, R8)]:
        e, _, _ = _collide(law, *radii, base=base)
        assert e == pytest.approx(0.6, rel=5e-3)


def _energy_drift(st, steps, gravity=0.0, every=1000, dt=DT):
    """Largest relative energy change over ``steps``, sampled at instants without
    contacts (inside a contact velocity Verlet's energy oscillates by (omega dt)^2/8, which
    is not drift)."""
    law = ContactLaw(eta_n=0.0, eta_t=0.0, mu=0.0, mu_base=0.0)
    eng = Engine(st, law, dt=dt, gravity=gravity)
    e0 = eng.diagnostics().energy
    diags = list(eng.run(steps, every=every))
    free = [d for d in diags if d.contacts == 0]
    assert len(free) >= 10, "enough contact-free samples"
    assert sum(d.contacts for d in diags) > 0, "collisions happened"
    return max(abs(d.energy - e0) for d in free) / abs(e0), diags


def test_energy_conserved_two_disks():
    """Velocity Verlet meets the kink of the force at first touch: each collision changes
    the energy by a phase-dependent amount of either sign, up to about (omega dt)^2 / 4
    (2e-6 at the paper's dt, measured). At dt = 1e-7 (t_c / dt = 3,700) a 1e5-step run
    with repeated collisions stays below 1e-6."""
    box = Box(0.03, 0.03)   # periodic both ways: the pair collides again and again
    st = disks(box, [[0.005, 0.01], [0.02, 0.0105]], [R8, R76], AREAL,
               vel=[[0.6, 0.01], [-0.6, 0.0]])
    drift, diags = _energy_drift(st, 100_000, dt=1e-7)
    assert drift < 1e-6
    assert diags[-1].kinetic > 0


def test_energy_conserved_gas_of_50_disks(rng):
    box = Box(0.2, 0.2)
    gx, gy = np.meshgrid(np.arange(10), np.arange(5), indexing="ij")
    pos = np.stack([(gx.ravel() + 0.5) * 0.02, (gy.ravel() + 0.5) * 0.04], axis=1)
    radius = np.where(np.arange(50) % 2 == 0, R8, R76)
    st = disks(box, pos, radius, AREAL, vel=rng.normal(0, 0.3, (50, 2)))
    drift, diags = _energy_drift(st, 100_000)
    assert drift < 1e-6


def test_energy_conserved_gas_under_gravity_on_the_base(rng):
    box = Box(0.2)
    pos = np.stack([np.linspace(0.01, 0.19, 20), rng.uniform(0.01, 0.05, 20)], axis=1)
    st = disks(box, pos, np.full(20, R8), AREAL, vel=rng.normal(0, 0.2, (20, 2)))
    drift, diags = _energy_drift(st, 100_000, gravity=G)
    assert drift < 1e-6


def test_disk_launched_along_base_ends_rolling_at_two_thirds():
    v0 = 0.1
    st = disks(Box(0.5), [[0.1, R8 - 6.36 * np.pi * R8**2 * G / 1.27e4]], [R8], AREAL,
               vel=[[v0, 0.0]])
    eng = Engine(st, ContactLaw(), dt=DT, gravity=G)
    eng.advance(60_000)    # sliding lasts v0 / (3 mu g) = 8.3 ms = 26,000 steps
    s = eng.state()
    assert s.vel[0, 0] == pytest.approx(2 * v0 / 3, rel=1e-2)
    assert s.vel[0, 0] + s.omega[0] * R8 == pytest.approx(0.0, abs=1e-3 * v0)  # rolling


@pytest.mark.parametrize("ratio, sticks", [(0.9, True), (1.1, False)])
def test_tangential_load_below_mu_n_sticks_above_slides(ratio, sticks):
    """A disk that cannot rotate (huge inertia) under a tilted gravity: it sticks when the
    tangential load is below mu N and slides at (g_x - mu g_y) when above."""
    law = ContactLaw()
    st = disks(Box(0.5), [[0.1, R8 - AREAL * np.pi * R8**2 * G / law.kn]], [R8], AREAL)
    st = st.replace(inertia=st.inertia * 1e12)
    gx = ratio * law.mu_base * G
    eng = Engine(st, law, dt=DT, gravity=(gx, -G))
    eng.advance(20_000)
    v1 = eng.state().vel[0, 0]
    eng.advance(20_000)
    v2 = eng.state().vel[0, 0]
    if sticks:
        assert abs(v2) < 1e-6 and abs(eng.state().contacts.ft_base[0]) < law.mu_base * \
            eng.state().contacts.fn_base[0]
    else:
        acc = (v2 - v1) / (20_000 * DT)
        assert acc == pytest.approx(gx - law.mu_base * G, rel=1e-3)


def _settle(st, law=ContactLaw(), steps=400_000, dt=3.16e-6):
    eng = Engine(st, law, dt=dt, gravity=G)
    eng.advance(steps)
    return eng.state()


def _balance(s, law):
    """Residual net force and torque per disk from the stored contact forces."""
    return np.abs(s.force).max(), np.abs(s.torque).max()


def test_static_column_base_reaction_equals_weight():
    n = 8
    y = R8 + 2 * R8 * np.arange(n)
    st = disks(Box(0.1), np.stack([np.full(n, 0.05), y], axis=1), np.full(n, R8), AREAL)
    s = _settle(st, steps=200_000)
    weight = s.mass.sum() * G
    assert s.contacts.fn_base.sum() == pytest.approx(weight, rel=1e-6)
    assert np.abs(s.force).max() < 1e-6 * weight
    # disk k carries the weight of the n - k disks above it, through its top contact
    fn = np.sort(s.contacts.fn[s.contacts.fn > 0])[::-1]
    np.testing.assert_allclose(fn, s.mass[0] * G * np.arange(n - 1, 0, -1), rtol=1e-6)


def test_small_static_pile_balances_forces_and_moments(rng):
    box, pos, radius = jittered_packing(rng, 10, 4, box_height=False, spacing=1.06,
                                        jitter=0.02, lift=0.001)
    radius = np.where(rng.random(len(radius)) < 0.5, R8, R76)
    st = disks(box, pos, radius, AREAL)
    law = ContactLaw()
    s = _settle(st, law, steps=600_000)
    weight = s.mass.sum() * G
    assert s.contacts.fn_base.sum() == pytest.approx(weight, rel=1e-6)
    # every disk in force and moment balance: net force (gravity included) and torque
    # are residuals of the dynamics, tiny against a disk's weight and weight * radius
    w = s.mass.min() * G
    f, t = _balance(s, law)
    assert f < 1e-6 * w
    assert t < 1e-6 * w * R8
    # the stored contact forces reproduce the balance exactly (no hidden force)
    i, j = s.neighbors.pairs.T
    d = s.pos[j] + s.neighbors.shift * box.periods - s.pos[i]
    n = d / np.hypot(*d.T)[:, None]
    t_ = np.stack([-n[:, 1], n[:, 0]], axis=1)
    fi = -s.contacts.fn[:, None] * n + s.contacts.ft[:, None] * t_
    total = s.mass[:, None] * np.array([0.0, -G])
    np.add.at(total, i, fi)
    np.add.at(total, j, -fi)
    total[:, 0] += s.contacts.ft_base
    total[:, 1] += s.contacts.fn_base
    np.testing.assert_allclose(total, s.force, atol=1e-12 * weight)


def test_pair_across_the_periodic_boundary_feels_the_same_force():
    width = 0.1
    v = [[0.01, 0.002], [-0.02, 0.0]]
    out = []
    for x0 in (0.05, width - 0.9 * R8):
        st = disks(Box(width), [[x0, 0.05], [x0 + 2 * R8 - 1e-5, 0.0505]], [R8, R8], AREAL,
                   vel=v, omega=[3.0, -1.0])
        eng = Engine(st, ContactLaw(), dt=DT, gravity=0.0)
        eng.advance(300)
        out.append(eng.state())
    a, b = out
    np.testing.assert_allclose(a.vel, b.vel, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.omega, b.omega, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.contacts.fn, b.contacts.fn, rtol=1e-9)
    shift = b.unwrapped - a.unwrapped
    np.testing.assert_allclose(shift - shift[0], 0.0, atol=1e-12)
    assert b.image[1, 0] == 1  # the second disk of b lives across the boundary


def test_unwrapped_positions_are_continuous_across_wraps():
    st = disks(Box(0.05, 0.05), [[0.01, 0.02]], [R8], AREAL, vel=[[3.0, -1.3]])
    eng = Engine(st, ContactLaw(), dt=1e-5, gravity=0.0)
    for k in range(1, 21):
        eng.advance(500)
        s = eng.state()
        np.testing.assert_allclose(s.unwrapped[0], [0.01 + 3.0 * k * 5e-3,
                                                    0.02 - 1.3 * k * 5e-3], atol=1e-12)
        assert 0 <= s.pos[0, 0] < 0.05 + eng.skin
    assert s.image[0, 0] == 6 and s.image[0, 1] == -3


def test_blow_up_names_step_and_disk():
    st = disks(Box(0.1), [[0.05, R8 + 1e-4]], [R8], AREAL, vel=[[0.0, -5.0]])
    eng = Engine(st, ContactLaw(kn=10.0, eta_n=0.0), dt=DT, gravity=G)
    with pytest.raises(BlowUpError, match=r"overlap .* at step \d+ .*disk 0.*dt"):
        eng.advance(100_000)


def test_non_finite_values_stop_the_run_naming_the_disk():
    st = disks(Box(0.1), [[0.02, 0.05], [0.06, 0.05]], [R8, R8], AREAL,
               vel=[[0.0, 0.0], [np.nan, 0.0]])
    eng = Engine(st, ContactLaw(), dt=DT, gravity=G)
    with pytest.raises(BlowUpError, match=r"non-finite .* at step \d+ .*disk 1"):
        eng.advance(10)


@pytest.mark.parametrize("overlap, fails", [(0.0485, False), (0.0505, True)])
def test_overlap_limit_is_per_pair(overlap, fails):
    """The step loops flag any overlap above 5 % of the smallest radius in the pile; the
    engine then applies the exact rule (5 % of the pair's smaller radius): two large disks
    pressed 4.85 % of R8 together (above 5 % of R76) go on, 5.05 % stops. A near miss
    flagged inside a call (a step that is not the call's last) closes its step at a
    boundary, so the run goes on exactly as a run of one-step calls."""
    d = 2 * R8 * (1 - overlap / 2)
    st = disks(Box(0.1), [[0.03, 0.05], [0.03 + d, 0.05], [0.08, 0.02]], [R8, R8, R76],
               AREAL)
    assert overlap * R8 > 0.05 * R76
    if fails:
        with pytest.raises(BlowUpError, match=r"overlap 5.05 % .*disk [01]"):
            Engine(st, ContactLaw(eta_n=0.0), dt=DT, gravity=(0.0, 0.0)).advance(5)
    else:
        spun = disks(st.box, st.pos, st.radius, AREAL, omega=[3.0, -2.0, 1.0])
        one = Engine(spun, ContactLaw(eta_n=0.0), dt=DT, gravity=G)
        assert one.advance(50) == 50              # every step flagged, each a near miss
        each = Engine(spun, ContactLaw(eta_n=0.0), dt=DT, gravity=G)
        for _ in range(50):
            each.advance(1)
        a, b = one.state(), each.state()
        assert a.pos[1, 0] > st.pos[1, 0]      # the pair moved apart
        for f in ("pos", "vel", "omega", "theta", "force", "torque"):
            assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_skin_does_not_change_the_trajectory(rng):
    """The neighbour list only decides which pairs are examined: the same pile stepped
    with a tiny skin (many rebuilds) and a wide one gives the same trajectory."""
    box, pos, radius = jittered_packing(rng, 10, 4, box_height=False, spacing=1.03,
                                        jitter=0.02, lift=0.002)
    st = disks(box, pos, radius, AREAL)
    out = []
    for skin, skin_min in ((2e-5, 2e-5), (2e-3, 2e-3), (2e-3, 2e-5)):   # last: sized
        eng = Engine(st, ContactLaw(), dt=DT, gravity=G, skin=skin, skin_min=skin_min)
        for _ in range(20):
            eng.advance(1_000)
        out.append(eng.state())
    for other in out[1:]:
        np.testing.assert_allclose(out[0].unwrapped, other.unwrapped, rtol=0, atol=1e-13)
        np.testing.assert_allclose(out[0].omega, other.omega, rtol=1e-9, atol=1e-9)


def test_exact_folds_make_the_trajectory_the_same_bits_for_any_skin():
    """With ``folds="exact"`` the skin and the rebuilds it brings change no bit: a pile
    drifting across the periodic boundary (disks fold at rebuilds) stepped with four
    skins, fixed and sized, on 1 and 2 threads, ends on the same bits. With the default
    "rounded" folds the same runs end apart (the test sees folds that matter)."""
    def final(folds, skin, skin_min, threads):
        rng = np.random.default_rng(3)
        box, pos, radius = jittered_packing(rng, 12, 3, box_height=False, spacing=1.0,
                                            jitter=0.01, lift=-2e-5)
        st = disks(box, pos, radius, AREAL, vel=rng.normal(0, 0.02, pos.shape) + [1.0, 0.0],
                   omega=rng.normal(0, 5, len(radius)))
        eng = Engine(st, ContactLaw(), dt=DT, gravity=G, skin=skin, skin_min=skin_min,
                     threads=threads, folds=folds)
        for k in (3000, 1, 6999, 10000):
            eng.advance(k)
        return eng.state()

    runs = ((None, None, 1), (2e-3, 2e-3, 1), (4e-4, 1e-5, 2), (4e-3, 1e-4, 1))
    fields = ("pos", "image", "vel", "omega", "theta", "force", "torque")
    exact = [final("exact", *r) for r in runs]
    assert exact[0].image[:, 0].max() >= 1          # disks crossed the boundary
    assert len({len(s.neighbors.pairs) for s in exact}) > 1      # the lists differ
    for other in exact[1:]:
        for f in fields:
            assert np.array_equal(getattr(exact[0], f), getattr(other, f)), f
        assert np.array_equal(exact[0].neighbors.xi_base, other.neighbors.xi_base)
    rounded = [final("rounded", *r) for r in runs]
    assert any(not np.array_equal(rounded[0].pos, s.pos) for s in rounded[1:])
    with pytest.raises(ValueError, match="folds must be"):
        Engine(exact[0], ContactLaw(), dt=DT, folds="exactly")


def test_skin_is_sized_to_the_fastest_disk(rng):
    box, pos, radius = jittered_packing(rng, 10, 3, box_height=False, spacing=0.999,
                                        jitter=0.0, lift=0.0)
    pos[:, 1] = np.maximum(pos[:, 1], radius)             # nothing under the base
    v = np.zeros_like(pos)
    v[3] = [0.1, 0.0]
    eng = Engine(disks(box, pos, radius, AREAL, vel=v), ContactLaw(), dt=DT, gravity=G,
                 skin=1e-3, skin_min=1e-5)
    from diskpile.native.neighbors import REBUILD_STEPS
    assert eng.skin == pytest.approx(2 * REBUILD_STEPS * 0.1 * DT)    # 3.2e-5 m
    still = Engine(disks(box, pos, radius, AREAL), ContactLaw(), dt=DT, gravity=G,
                   skin=1e-3, skin_min=1e-5)
    assert still.skin == 1e-5
    # a list built while fast is thinned on the next call once the pile has slowed
    fast = disks(box, pos, radius, AREAL, vel=np.full_like(pos, 10.0))
    eng = Engine(fast, ContactLaw(), dt=DT, gravity=G, skin=1e-3, skin_min=1e-5)
    assert eng.skin == 1e-3
    eng._vel[:] = 0.0
    eng.advance(1)
    assert eng.skin == 1e-5
    with pytest.raises(ValueError, match="skin_min"):
        Engine(fast, ContactLaw(), dt=DT, skin=1e-3, skin_min=2e-3)


def test_exact_folds_size_each_disks_skin_to_its_own_speed(rng):
    """With exact folds each disk's skin follows its own speed: the fast disk's is
    2 REBUILD_STEPS v dt, the resting ones' skin_min, and the list holds exactly the pairs
    closer than r_i + r_j + (s_i + s_j) / 2 (against every pair by minimum image); the
    rounded default keeps one skin, the fastest disk's, for all."""
    from diskpile.native.neighbors import REBUILD_STEPS

    box, pos, radius = jittered_packing(rng, 10, 3, box_height=False, spacing=1.01,
                                        jitter=0.01, lift=0.0)
    pos[:, 1] = np.maximum(pos[:, 1], radius)
    v = np.zeros_like(pos)
    v[3] = [0.1, 0.0]
    st = disks(box, pos, radius, AREAL, vel=v)
    eng = Engine(st, ContactLaw(), dt=DT, gravity=G, skin=1e-3, skin_min=1e-5,
                 folds="exact")
    skins = 2 * eng.nlist.half
    want = np.full(st.n, 1e-5)
    want[3] = 2 * REBUILD_STEPS * 0.1 * DT
    np.testing.assert_allclose(skins, want, rtol=1e-12)
    assert eng.skin == pytest.approx(want[3])
    s = eng.state()
    i, j = np.triu_indices(st.n, 1)
    d = s.pos[j] - s.pos[i]
    d[:, 0] -= box.width * np.round(d[:, 0] / box.width)
    near = np.hypot(d[:, 0], d[:, 1]) < radius[i] + radius[j] + 0.5 * (skins[i] + skins[j])
    assert {tuple(p) for p in s.neighbors.pairs.tolist()} == set(zip(i[near].tolist(),
                                                                   j[near].tolist()))
    rounded = Engine(st, ContactLaw(), dt=DT, gravity=G, skin=1e-3, skin_min=1e-5)
    np.testing.assert_array_equal(2 * rounded.nlist.half, np.full(st.n, want[3]))


@pytest.mark.parametrize("folds", ["rounded", "exact"])
def test_a_saved_state_continues_bit_for_bit(rng, folds):
    """An engine made from another's State continues its trajectory bit for bit, with
    either folds (exact: the saved list, one skin, is listed anew with each disk's skin,
    the springs and forces carried), its forces and springs as the State has them."""
    box, pos, radius = jittered_packing(rng, 12, 3, box_height=False, spacing=1.0,
                                        jitter=0.01, lift=-2e-5)
    st = disks(box, pos, radius, AREAL, vel=rng.normal(0, 0.02, pos.shape) + [1.0, 0.0],
               omega=rng.normal(0, 5, len(radius)))
    whole = Engine(st, ContactLaw(), dt=DT, gravity=G, folds=folds)
    whole.advance(20000)
    part = Engine(st, ContactLaw(), dt=DT, gravity=G, folds=folds)
    part.advance(8000)
    saved = part.state()
    again = Engine(saved, ContactLaw(), dt=DT, gravity=G, folds=folds)
    back = again.state()
    for f in ("pos", "image", "vel", "omega", "theta", "force", "torque"):
        assert np.array_equal(getattr(back, f), getattr(saved, f)), f
    touching = saved.contacts.fn > 0
    got = dict(zip(map(tuple, back.neighbors.pairs.tolist()),
                   zip(back.neighbors.xi, back.contacts.fn, back.contacts.ft)))
    for p, xi, fn, ft in zip(saved.neighbors.pairs[touching].tolist(),
                             saved.neighbors.xi[touching], saved.contacts.fn[touching],
                             saved.contacts.ft[touching]):
        assert got[tuple(p)] == (xi, fn, ft)
    again.advance(12000)
    a, b = whole.state(), again.state()
    assert a.image[:, 0].max() >= 1
    for f in ("pos", "image", "vel", "omega", "theta", "force", "torque"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_one_and_two_threads_are_bit_identical(rng):
    box, pos, radius = jittered_packing(rng, 20, 6, box_height=False, spacing=1.02,
                                        jitter=0.02, lift=0.001)
    st = disks(box, pos, radius, AREAL, vel=rng.normal(0, 0.02, pos.shape))
    out = []
    for threads in (1, 2):
        eng = Engine(st, ContactLaw(), dt=DT, gravity=G, threads=threads)
        eng.advance(5_000)
        out.append(eng.state())
    for f in ("pos", "vel", "omega", "force", "torque"):
        np.testing.assert_array_equal(getattr(out[0], f), getattr(out[1], f))
    np.testing.assert_array_equal(out[0].neighbors.xi, out[1].neighbors.xi)


def test_saved_state_continues_bit_for_bit(rng):
    box, pos, radius = jittered_packing(rng, 10, 4, box_height=False, spacing=1.03,
                                        jitter=0.02, lift=0.002)
    st = disks(box, pos, radius, AREAL)
    eng = Engine(st, ContactLaw(), dt=DT, gravity=G)
    eng.advance(7_000)
    mid = eng.state()
    eng.advance(9_000)
    again = Engine(mid, ContactLaw(), dt=DT, gravity=G)
    again.advance(9_000)
    for f in ("pos", "vel", "omega", "image"):
        np.testing.assert_array_equal(getattr(eng.state(), f), getattr(again.state(), f))


def test_added_disks_keep_the_old_springs(rng):
    box, pos, radius = jittered_packing(rng, 10, 2, box_height=False, spacing=1.03,
                                        jitter=0.02, lift=0.002)
    eng = Engine(disks(box, pos, radius, AREAL), ContactLaw(), dt=3.16e-6, gravity=G)
    eng.advance(20_000)
    before = eng.state()
    from diskpile.state import add_disks
    grown = add_disks(before, [[0.02, 0.05], [0.05, 0.05]], [R8, R76], AREAL)
    eng2 = Engine(grown, ContactLaw(), dt=3.16e-6, gravity=G)
    after = eng2.state()
    assert after.n == before.n + 2
    old = {tuple(p): x for p, x in zip(before.neighbors.pairs.tolist(), before.neighbors.xi)}
    new = {tuple(p): x for p, x in zip(after.neighbors.pairs.tolist(), after.neighbors.xi)}
    assert any(x != 0 for x in old.values())
    for k, x in old.items():
        assert new.get(k, 0.0) == x
    np.testing.assert_array_equal(after.neighbors.xi_base[:before.n], before.neighbors.xi_base)
    np.testing.assert_allclose(after.force[-2:], (grown.mass[-2:, None] * [0.0, -G]))
