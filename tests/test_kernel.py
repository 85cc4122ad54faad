"""Each numba kernel against its plain NumPy twin in tests/naive.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from diskpile.native import layout, loop, neighbors
from diskpile.native.contact import overlap_limit
from diskpile.box import Box
from diskpile.law import ContactLaw

import naive
from conftest import random_state

LAWS = [ContactLaw(), ContactLaw(mu=0.05, mu_base=0.02, eta_t=0.1),
        ContactLaw(damping_ratio_n=0.2, mu=1e-3)]


def compute_forces(pos, vel, omega, radius, mass, inertia, force, torque, pairs, shift, xi,
                   fn, ft, xi_base, fn_base, ft_base, width, height, gravity, law, dt,
                   nchunk=1):
    """Total forces and torques at the current positions, then the closing half kick of
    dt/2 (the second half of a step of :func:`diskpile.native.loop.advance`), on separate
    arrays (packed and unpacked here). With ``dt = 0`` it only evaluates the forces
    (springs and velocities unchanged). ``nchunk > 1`` runs the multithreaded loop on that
    many chunks.

    Returns:
        The first flagged disk (an overlap over :func:`overlap_limit`), or -1.
    """
    n = len(radius)
    kin = layout.pack_disks(pos, vel, omega, radius, mass, inertia, dt)
    acc = np.zeros((n, layout.ACC_FIELDS))
    body = layout.body_forces(np.asarray(mass, dtype=np.float64), gravity)
    layout.reset_forces(acc, body)
    prs = layout.pair_state(xi, shift, width, height, fn, ft)
    idx = layout.index(pairs, radius, mass, law, nchunk)
    # own copies of the arrays the loops write (they are compiled noalias: a caller's two
    # views of one buffer must not reach them)
    base = [np.array(b, dtype=np.float64) for b in (xi_base, fn_base, ft_base)]
    done, status, disk, _ = loop.advance(kin, acc, mass, idx, prs, *base, pos, height, body,
                                         law, dt, np.zeros(n), overlap_limit(radius), 0,
                                         loop.PENDING, nchunk > 1)
    xi_base[:], fn_base[:], ft_base[:] = base
    xi[:], fn[:], ft[:] = prs.xi, prs.fn, prs.ft
    vel[:] = kin[:, layout.VX:layout.VY + 1]
    omega[:] = kin[:, layout.W]
    force[:] = acc[:, layout.FX:layout.FY + 1]
    torque[:] = acc[:, layout.TQ]
    return disk


def _kernel_forces(st, law, xi_pairs, xi_base, gravity, dt, parallel):
    height = st.box.height or 0.0
    pairs, shift = neighbors.build(st.pos, st.radius, st.box.width, height, 0.2 * 0.004)
    xi = np.array([xi_pairs.get((a, b), 0.0) for a, b in pairs])
    out = [np.zeros((st.n, 2)), np.zeros(st.n)]
    fn, ft = np.zeros(len(pairs)), np.zeros(len(pairs))
    xb, fnb, ftb = xi_base.copy(), np.zeros(st.n), np.zeros(st.n)
    vel, omega = st.vel.copy(), st.omega.copy()   # the kernel kicks them by dt/2
    # parallel: three chunks, so that pairs between chunks are exercised
    nchunk = 3 if parallel else 1
    bounds = layout.index(pairs, st.radius, st.mass, law.as_array(), nchunk).bounds
    owner = np.searchsorted(bounds, np.arange(st.n), side="right")
    assert np.any(owner[pairs[:, 0]] != owner[pairs[:, 1]]) or not parallel
    bad = compute_forces(st.pos, vel, omega, st.radius, st.mass, st.inertia, out[0],
                                out[1], pairs, shift, xi, fn, ft, xb, fnb, ftb, st.box.width,
                                height, np.asarray(gravity, float), law.as_array(), dt,
                                nchunk)
    assert bad == -1
    np.testing.assert_allclose(vel, st.vel + 0.5 * dt * out[0] / st.mass[:, None], rtol=1e-14)
    keys = [tuple(p) for p in pairs.tolist()]
    return out[0], out[1], dict(zip(keys, xi)), dict(zip(keys, fn)), dict(zip(keys, ft)), \
        xb, fnb, ftb


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("periodic_y", [True, False])
@pytest.mark.parametrize("parallel", [False, True])
def test_forces_match_numpy_twin(rng, law, periodic_y, parallel):
    st = random_state(rng, periodic_y=periodic_y)
    ref = naive.all_pairs(st.pos, st.radius, st.box.width, st.box.height or 0, 0.0)
    # springs: random, large enough that some contacts slide and some stick
    xi_pairs = {k: rng.normal(0, 2e-6) for k in ref}
    xi_base = np.zeros(st.n) if periodic_y else rng.normal(0, 2e-6, st.n)
    g = (0.3, -10.0)
    got = _kernel_forces(st, law, xi_pairs, xi_base, g, 3.16e-7, parallel)
    want = naive.forces(st.pos, st.vel, st.omega, st.radius, st.mass, xi_pairs, xi_base,
                        st.box.width, st.box.height or 0, g, law, 3.16e-7)
    fscale = np.abs(want[0]).max()
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-12 * fscale)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-12 * fscale * 0.004)
    assert len(want[2]) > 50, "the configuration should have many contacts"
    for k in want[2]:            # touching pairs: springs and forces
        assert got[2][k] == pytest.approx(want[2][k], rel=1e-12, abs=1e-20)
        assert got[3][k] == pytest.approx(want[3][k], rel=1e-12, abs=1e-15 * fscale)
        assert got[4][k] == pytest.approx(want[4][k], rel=1e-12, abs=1e-15 * fscale)
    for k in set(got[2]) - set(want[2]):   # listed but apart: history cleared
        assert got[2][k] == 0.0 and got[3][k] == 0.0
    for a, b in zip(got[5:], want[5:]):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-20)
    slides = sum(abs(want[4][k]) >= law.mu * want[3][k] * (1 - 1e-12) for k in want[2])
    assert 0 < slides < len(want[2]), "both sticking and sliding contacts are exercised"


@pytest.mark.parametrize("nx, ny, periodic_y", [(14, 10, True), (14, 10, False),
                                                (4, 4, True), (30, 3, False)])
def test_neighbor_search_matches_all_pairs(rng, nx, ny, periodic_y):
    for trial in range(3):
        st = random_state(rng, nx, ny, periodic_y=periodic_y)
        pos = st.pos + rng.normal(0, 0.001, st.pos.shape)   # disorder beyond the grid
        pos, _ = st.box.wrap(pos)
        if not periodic_y:
            pos[:, 1] = np.abs(pos[:, 1])
        skin = 0.0008
        h = st.box.height or 0.0
        pairs, shift = neighbors.build(pos, st.radius, st.box.width, h, skin)
        for nchunk in (2, 3, 7):          # on threads: the same list, bit for bit
            p2, s2 = neighbors.build(pos, st.radius, st.box.width, h, skin, nchunk)
            np.testing.assert_array_equal(p2, pairs)
            np.testing.assert_array_equal(s2, shift)
        want = naive.all_pairs(pos, st.radius, st.box.width, h, skin)
        got = [tuple(p) for p in pairs.tolist()]
        assert len(got) == len(set(got)), "no duplicates"
        assert set(got) == want
        keys = pairs[:, 0] * st.n + pairs[:, 1]
        assert np.all(np.diff(keys) > 0), "sorted by (i, j)"
        # the shift gives the minimum image
        d = pos[pairs[:, 1]] + shift * st.box.periods - pos[pairs[:, 0]]
        np.testing.assert_allclose(d, st.box.min_image(d), atol=1e-15)


def test_neighbor_search_overflow_retries_on_threads(rng):
    """A chunk that finds more pairs than its share of the first capacity (a dense end of
    the box) is searched again with room for it: the same list as the serial search."""
    st = random_state(rng, 30, 6, periodic_y=False)
    pos = st.pos.copy()
    crowd = pos[:, 0] < 0.3 * st.box.width            # squeezed into the first chunk's columns
    pos[crowd, 0] *= 0.5
    pos[crowd, 1] *= 0.5
    got = neighbors.build(pos, st.radius, st.box.width, 0.0, 0.004, 4)
    want = neighbors.build(pos, st.radius, st.box.width, 0.0, 0.004, 1)
    assert len(want[0]) > 2 * st.n          # beyond the per-chunk capacity of 8 N / 4
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


def test_box_too_small_is_refused():
    with pytest.raises(ValueError, match="box width"):
        neighbors.build(np.zeros((2, 2)) + [[0.001, 0.01]], np.full(2, 0.004), 0.01, 0.0,
                        0.001)


def test_carry_history():
    old = np.array([[0, 1], [0, 3], [2, 5], [4, 5]])
    new = np.array([[0, 1], [1, 2], [2, 5], [3, 4], [4, 5]])
    xi = neighbors.carry_history(old, np.array([1.0, 2.0, 3.0, 4.0]), new, 6)
    np.testing.assert_array_equal(xi, [1.0, 0.0, 3.0, 0.0, 4.0])
    empty = neighbors.carry_history(old[:0], np.zeros(0), new, 6)
    np.testing.assert_array_equal(empty, np.zeros(5))


def test_fold_counts_images():
    pos = np.array([[-0.01, 0.5], [0.25, -0.3], [0.1, 0.1]])
    image = np.zeros((3, 2), np.int64)
    box = Box(0.2, 0.4)
    want_pos, want_img = box.wrap(pos)
    neighbors.fold(pos, image, 0.2, 0.4)
    np.testing.assert_allclose(pos, want_pos, atol=1e-15)
    np.testing.assert_array_equal(image, want_img)


@pytest.mark.parametrize("period", [0.2, 0.16, 0.3, 0.4, 1.0 / 3.0, 4.0, 7.3e-3, 123.456])
def test_binade_frame_makes_folds_and_separations_exact(rng, period):
    """In the frame of :func:`binade_frame` (checked against exact rational arithmetic) a
    fold by one period, and the separation x_j + s L - x_i of two disks either side of
    the boundary, round nothing: the frame holds the box and its margins in one binade
    and the period is a multiple of that binade's ulp, moved by at most half of it."""
    from fractions import Fraction as Q

    width, origin = neighbors.binade_frame(period)
    u = math.ulp(origin)
    assert period != 0.2 or width == 0.2        # the paper's box is not moved
    assert abs(width - period) <= u / 2 and (Q(width) / Q(u)).denominator == 1
    m = neighbors.MARGIN * (1 - 1e-9)
    lo, hi = origin - m * width, origin + (1 + m) * width
    assert math.ulp(lo) == math.ulp(hi) == u and (1 << 52) * u <= lo       # one binade
    x = origin + rng.uniform(-m, 1 + m, 2000) * width
    k = np.floor((x - origin) / width)
    pos, image = np.stack([x, np.full_like(x, 0.5)], axis=1), np.zeros((len(x), 2), np.int64)
    neighbors.fold(pos, image, width, 0.0, origin, 0.0)
    for a, f, m in zip(x[:200], pos[:200, 0], k[:200]):
        assert Q(f) == Q(a) - int(m) * Q(width)                          # exact fold
        assert origin <= f < origin + width
    np.testing.assert_array_equal(image[:, 0], k.astype(np.int64))
    # a pair across the boundary: j near the left edge seen from i near the right one
    xi_, xj = origin + width * rng.uniform(0.9, 1.0, 200), origin + width * rng.uniform(0, 0.1, 200)
    for a, b in zip(xi_, xj):
        assert Q((b + width) - a) == Q(b) + Q(width) - Q(a)


@pytest.mark.parametrize("nchunk", [2, 3, 7])
def test_chunked_forces_are_bit_identical_to_serial(rng, nchunk):
    """Any chunking (the pairs in slices that write only their own slots, the disks in
    chunks that sum them) gives the serial summation order, so the same bits."""
    st = random_state(rng, 12, 8, periodic_y=False)
    pairs, shift = neighbors.build(st.pos, st.radius, st.box.width, 0.0, 0.0008)
    xi0 = rng.normal(0, 2e-6, len(pairs))
    out = []
    for k in (1, nchunk):
        bounds = layout.index(pairs, st.radius, st.mass, ContactLaw().as_array(), k).bounds
        assert bounds[0] == 0 and bounds[-1] == st.n and np.all(np.diff(bounds) >= 0)
        arrays = [st.vel.copy(), st.omega.copy(), np.zeros((st.n, 2)), np.zeros(st.n),
                  xi0.copy(), np.zeros(len(pairs)), np.zeros(len(pairs)),
                  np.zeros(st.n), np.zeros(st.n), np.zeros(st.n)]
        vel, omega, f, tq, xi, fn, ft, xb, fnb, ftb = arrays
        assert compute_forces(st.pos, vel, omega, st.radius, st.mass, st.inertia, f,
                                     tq, pairs, shift, xi, fn, ft, xb, fnb, ftb,
                                     st.box.width, 0.0, np.array([0.0, -10.0]),
                                     ContactLaw().as_array(), 3.16e-7, k) == -1
        out.append(arrays)
    for a, b in zip(*out):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("nchunk", [2, 3])
def test_chunks_balance_the_disk_loop(rng, nchunk):
    """The disk loop of a chunk reads each pair at its i and again at its j, and does some
    work per disk: counting both splits it to within a row's work, also when the pairs
    crowd at one end of the list (here the first third of the disks has all of them,
    where an equal split by disks is far off). The transposed list holds each disk's
    pairs (i < j, j) in list order (the summation order)."""
    st = random_state(rng, 40, 12, periodic_y=False)
    pairs, _ = neighbors.build(st.pos, st.radius, st.box.width, 0.0, 0.0008)
    pairs = pairs[pairs[:, 1] < st.n // 3]
    idx = layout.index(pairs, st.radius, st.mass, ContactLaw().as_array(), nchunk)
    b = idx.bounds.astype(np.int64)
    assert b[0] == 0 and b[-1] == st.n and np.all(np.diff(b) > 0)
    per_disk = np.bincount(pairs[:, 0], minlength=st.n) + \
        np.bincount(pairs[:, 1], minlength=st.n) + 1
    work = np.add.reduceat(per_disk, b[:-1])
    assert work.sum() == 2 * len(pairs) + st.n
    assert work.max() - work.min() <= 2 * per_disk.max(), work
    even = np.add.reduceat(per_disk, np.arange(nchunk) * st.n // nchunk)
    assert even.max() - even.min() > 2 * per_disk.max(), even
    for j in range(st.n):
        got = idx.tcol[idx.trow[j]:idx.trow[j + 1]]
        np.testing.assert_array_equal(got, np.flatnonzero(pairs[:, 1] == j))


@pytest.mark.parametrize("threads", [1, 2])
def test_step_loop_arrays_never_overlap(rng, monkeypatch, threads):
    """The step loops are compiled with numba's noalias flag (``_jit.jit(noalias=True)``):
    a promise that no two of their array arguments share memory. Every call the engine
    and compute_forces make, including those after a rebuild and from a saved state,
    keeps it."""
    from diskpile.native import Engine

    calls = []
    for name in ("_advance_serial", "_advance_par"):
        real = getattr(loop, name)

        def spy(*args, real=real):
            calls.append([a for a in args if isinstance(a, np.ndarray)])
            return real(*args)
        monkeypatch.setattr(loop, name, spy)
    st = random_state(rng, 10, 6, periodic_y=False)
    eng = Engine(st, ContactLaw(), dt=3.16e-7, gravity=10.0, threads=threads)
    eng.advance(20)
    eng._rebuild()
    eng.advance(20)
    Engine(eng.state(), ContactLaw(), dt=3.16e-7, gravity=10.0, threads=threads).advance(5)
    pairs, shift = neighbors.build(st.pos, st.radius, st.box.width, 0.0, 0.0008)
    z = [np.zeros(st.n) for _ in range(3)]
    compute_forces(st.pos, st.vel.copy(), st.omega.copy(), st.radius, st.mass,
                          st.inertia, np.zeros((st.n, 2)), np.zeros(st.n), pairs, shift,
                          np.zeros(len(pairs)), np.zeros(len(pairs)), np.zeros(len(pairs)),
                          *z, st.box.width, 0.0, np.array([0.0, -10.0]),
                          ContactLaw().as_array(), 3.16e-7, threads)
    assert len(calls) >= 4
    for arrays in calls:
        assert len(arrays) >= 20
        for k, a in enumerate(arrays):
            for b in arrays[k + 1:]:
                assert not np.shares_memory(a, b)


def test_fma_python_twin_rounds_once():
    """The no-JIT twin of the fma intrinsic rounds a*b + c once: 0.1 * 10 - 1 is the
    rounding error of 0.1 (5.55e-17), where two roundings give 0."""
    from diskpile.native._jit import _fma_python

    assert 0.1 * 10 - 1 == 0.0
    assert _fma_python(0.1, 10.0, -1.0) == 5.551115123125783e-17
    assert _fma_python(3.0, 2.0, 1.0) == 7.0
    assert np.isnan(_fma_python(np.inf, 0.0, 1.0))


NO_JIT_DRIVER = """
import sys
import numpy as np
sys.path.insert(0, {tests!r})
from conftest import AREAL, jittered_packing
from diskpile import config
from diskpile.native import Engine
from diskpile.state import disks
box, pos, radius = jittered_packing(np.random.default_rng(5), 4, 3, box_height=False,
                                    lift=0.0)
eng = Engine(disks(box, pos, radius, AREAL), config.RunConfig().contact_law(), dt=3.16e-6)
eng.advance(30)
s = eng.state()
np.save(sys.argv[1], np.concatenate([s.pos.ravel(), s.vel.ravel(), s.omega, s.contacts.fn]))
"""


def test_the_engine_runs_without_jit_bit_identically(tmp_path):
    """NUMBA_DISABLE_JIT=1 (coverage of the kernels, debugging) runs the same step loop as
    Python, fma through its exact twin: 30 steps of a 12-disk pile on the base end in the
    same bits as the compiled engine's."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    code = NO_JIT_DRIVER.format(tests=str(Path(__file__).parent))
    out = {}
    for name, jit in (("python", "1"), ("compiled", "0")):
        out[name] = tmp_path / f"{name}.npy"
        subprocess.run([sys.executable, "-c", code, str(out[name])], check=True,
                       env=os.environ | {"NUMBA_DISABLE_JIT": jit})
    a, b = np.load(out["python"]), np.load(out["compiled"])
    assert np.count_nonzero(a[-20:]) > 5          # contacts carry force
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("n, npairs", [(1, 0), (5, 0), (50, 200), (3000, 9000)])
def test_csr_index_matches_numpy_sorts(rng, n, npairs):
    """layout._csr (a counting sort) against the stable argsort and searches it replaced."""
    i, j = rng.integers(0, n, npairs), rng.integers(0, n, npairs)
    a, b = np.minimum(i, j), np.maximum(i, j)
    pairs = np.unique(np.stack([a[a < b], b[a < b]], 1), axis=0).astype(np.int64)
    pairs = pairs.reshape(-1, 2)
    row, trow, tcol = layout._csr(pairs, n)
    want = np.argsort(pairs[:, 1], kind="stable")
    np.testing.assert_array_equal(row, np.searchsorted(pairs[:, 0], np.arange(n + 1)))
    np.testing.assert_array_equal(tcol, want)
    np.testing.assert_array_equal(trow, np.searchsorted(pairs[want, 1], np.arange(n + 1)))


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("n, npairs", [(1, 0), (50, 200), (3000, 9000)])
def test_pair_index_and_state_match_numpy(rng, law, n, npairs):
    """layout.index and layout.pair_state (compiled) against the NumPy forms they replaced:
    dtypes, values and dashpots bit for bit (both damping modes), each array its own."""
    i, j = rng.integers(0, n, npairs), rng.integers(0, n, npairs)
    a, b = np.minimum(i, j), np.maximum(i, j)
    pairs = np.unique(np.stack([a[a < b], b[a < b]], 1), axis=0).astype(np.int64)
    pairs = pairs.reshape(-1, 2)
    radius, mass = rng.uniform(3e-3, 4e-3, n), rng.uniform(1e-3, 2e-3, n)
    vec = law.as_array()
    idx = layout.index(pairs, radius, mass, vec, 2)
    if vec[7] > 0.0:
        mi, mj = mass[pairs[:, 0]], mass[pairs[:, 1]]
        eta = vec[7] * np.sqrt(mi * mj / (mi + mj))
    else:
        eta = np.full(len(pairs), vec[2])
    row, trow, tcol = layout._csr(pairs, n)
    want = [pairs[:, 0].astype(np.uint32), pairs[:, 1].astype(np.uint32),
            row.astype(np.uint64), trow.astype(np.uint64), tcol.astype(np.uint32),
            layout.chunks(row, trow, 2).astype(np.uint32), radius[pairs[:, 0]],
            radius[pairs[:, 1]], eta]
    for got, exp in zip(idx, want):
        assert got.dtype == exp.dtype
        np.testing.assert_array_equal(got, exp)
    xi, shift = rng.normal(size=len(pairs)), rng.integers(-1, 2, (len(pairs), 2))
    fn = rng.uniform(size=len(pairs))
    prs = layout.pair_state(xi, shift, 0.2, 0.3, fn=fn, ft=2.5)
    want = [xi, fn, np.full(len(pairs), 2.5), shift[:, 0] * 0.2, shift[:, 1] * 0.3,
            np.zeros(len(pairs)), np.zeros(len(pairs)), np.zeros(len(pairs), np.int8)]
    for got, exp in zip(prs, want):
        assert got.dtype == exp.dtype
        np.testing.assert_array_equal(got, exp)
    arrays = list(prs) + [xi, fn]
    assert not any(np.shares_memory(u, v) for k, u in enumerate(arrays) for v in arrays[:k])


def test_max_speed_matches_numpy(rng):
    """neighbors._max_speed2 against NumPy's max of the squared speeds: none, NaN, views."""
    vel = rng.normal(size=(500, 2))
    kin = np.zeros((500, 8))
    kin[:, 2:4] = vel
    assert neighbors._max_speed2(kin[:, 2:4]) == np.max(vel[:, 0]**2 + vel[:, 1]**2)
    assert neighbors._max_speed2(np.zeros((0, 2))) == 0.0
    vel[7, 1] = np.nan
    assert np.isnan(neighbors._max_speed2(vel))


def test_state_views_alias_the_engine_and_copies_do_not(rng):
    from diskpile.native import Engine

    st = random_state(rng, 10, 6, periodic_y=False)
    eng = Engine(st, ContactLaw(), dt=3.16e-7, gravity=10.0)
    view, copy = eng.state(copy=False), eng.state()
    np.testing.assert_array_equal(view.vel, copy.vel)
    np.testing.assert_array_equal(view.pos, copy.pos)
    eng.advance(5)
    assert np.array_equal(view.vel, eng.state().vel) and not np.array_equal(copy.vel, view.vel)
    # the positions leave the engine's frame: a new array, also for a view
    assert not np.array_equal(view.pos, eng.state().pos)


@pytest.mark.parametrize("periodic_y", [True, False])
def test_overlaps_match_the_plain_formula(rng, periodic_y):
    """contacts.overlaps (column gathers) against |x_j + s L - x_i| in one (P, 2) line."""
    from diskpile.contacts import overlaps
    from diskpile.native import Engine

    st = Engine(random_state(rng, 14, 10, periodic_y=periodic_y), ContactLaw(), dt=3.16e-7,
                gravity=10.0).state(copy=False)
    i, j = st.neighbors.pairs.T
    d = st.pos[j] + st.neighbors.shift * st.box.periods - st.pos[i]
    want = np.maximum(st.radius[i] + st.radius[j] - np.hypot(d[:, 0], d[:, 1]), 0.0)
    delta, base = overlaps(st)
    np.testing.assert_array_equal(delta, want)
    assert (want > 0).sum() > 20
    np.testing.assert_array_equal(base, 0.0 if periodic_y
                                  else np.maximum(st.radius - st.pos[:, 1], 0.0))


def _numpy_check(eng, rule):
    """The check of an engine's pile by the NumPy twins over its State."""
    from diskpile.diagnostics import diagnostics
    from diskpile.relax import rest_criteria

    st = eng.state()
    return diagnostics(st, eng.law, eng.gravity), rest_criteria(st, rule).as_dict()


@pytest.mark.parametrize("periodic_y", [True, False])
@pytest.mark.parametrize("law", LAWS)
def test_compiled_check_matches_numpy_twins(rng, periodic_y, law):
    """Engine.check (native.check.pile_sums, one pass) against diagnostics() and
    rest_criteria() over the State: floats to 1e-12 relative, counts exactly, on a moving
    pile with sliding contacts, rattlers and a fast-speed bound that splits the disks."""
    import dataclasses

    from diskpile.config import RelaxConfig
    from diskpile.native import Engine

    from diskpile.contacts import contacts_per_disk

    st = random_state(rng, 14, 10, periodic_y=periodic_y)
    small = np.arange(st.n) % 7 == 0             # loose disks: rattlers and their neighbours
    st = dataclasses.replace(st, radius=np.where(small, 0.8, 1.0) * st.radius)
    eng = Engine(st, law, dt=3.16e-6, gravity=(0.7, -10.0))
    eng.advance(40)
    st = eng.state()
    carrying = contacts_per_disk(st) >= 4
    speed = np.hypot(*st.vel[carrying].T)
    rule = RelaxConfig(rattler_contacts=4, max_speed=float(np.median(speed)))
    d, crit = eng.check(rule.rattler_contacts, rule.max_speed)
    rest = crit.as_dict()
    d0, rest0 = _numpy_check(eng, rule)
    assert d.step == d0.step == 40 and d.time == d0.time
    for name, want in dataclasses.asdict(d0).items():
        got = getattr(d, name)
        if isinstance(want, int):
            assert got == want, name
        else:
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-300, err_msg=name)
    assert set(rest) == set(rest0)
    for name, want in rest0.items():
        if isinstance(want, int):
            assert rest[name] == want, name
        else:
            np.testing.assert_allclose(rest[name], want, rtol=1e-12, err_msg=name)
    # the case is discriminating: every branch is taken
    assert d.sliding > 0 and d.contacts > 20 and rest["rattlers"] > 0
    assert 0 < rest["fast"] < rest["carrying"]
    assert (d.base_contacts > 0) == (not periodic_y) and (d.potential != 0) == (not periodic_y)


def test_compiled_check_without_contacts_is_nan_as_its_twins():
    """Disks apart: no force-carrying contact, so the unbalanced ratios and the carrying
    disks' criteria are NaN, as the NumPy twins give them."""
    from diskpile.config import RelaxConfig
    from diskpile.native import Engine
    from diskpile.state import disks

    pos = np.array([[0.01, 0.02], [0.03, 0.05], [0.05, 0.03]])
    eng = Engine(disks(Box(0.1), pos, np.full(3, 0.004), 10.6), ContactLaw(), dt=1e-5)
    eng.advance(10)
    d, crit = eng.check(2, 0.01)
    rest = crit.as_dict()
    d0, rest0 = _numpy_check(eng, RelaxConfig(rattler_contacts=2, max_speed=0.01))
    assert np.isnan(d.unbalanced) and np.isnan(d0.unbalanced) and d.contacts == 0
    assert rest["rattlers"] == rest0["rattlers"] == 3 and rest["carrying"] == 0
    for name in ("unbalanced", "max_speed", "kinetic_per_disk"):
        assert np.isnan(rest[name]) and np.isnan(rest0[name]), name
    np.testing.assert_allclose(rest["rattler_max_speed"], rest0["rattler_max_speed"],
                               rtol=1e-12)
    np.testing.assert_allclose(d.kinetic, d0.kinetic, rtol=1e-12)
