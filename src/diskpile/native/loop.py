"""The step loop of the native engine: velocity-Verlet stepping with the force loops.

Run loop of :func:`advance`::

    for step in range(nsteps):
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick
        x += dt * v ; theta += dt * omega               # drift; F, tau reset to m g, 0
        if some disk moved > skin/2 since the last build: return REBUILD (forces pending)
        F += sum of contact forces ; tau += sum of r * ft            # forces at x(t+dt)
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick (fused with the base)

Inside one call the closing half kick of a step, the opening half kick of the next (two
roundings, as two separate kicks would round them), its angle and position drift and the
skin test are taken together in one straight-line pass over the disks, which also resets
their force registers to the body force (gravity and any external force); only a call's
first step has a loop of its own for them. The call's last step, and a flagged one, take
the closing kick alone and keep the forces, so every call starts and ends at a step
boundary.
The dashpots and the tangential-spring increment use the half-step velocities, so the
spring elongation grows by exactly the relative tangential displacement of the drift.
Each step computes every listed pair in one flat loop (its force on i into its own slots,
no scatter: LLVM vectorizes it, with gathers of the disks), then every disk sums its
forces in one fixed order: its body force, the reactions of its pairs (h < i, i) in list
order, its own pairs (i, j > i) in list order, the base; then the kicks and drift pass
follows (straight-line code that LLVM vectorizes across the disks). Disks live in two
packed records per disk, pairs in flat arrays with unsigned indices
(:mod:`diskpile.native.layout`). The
multithreaded path runs the same loops on equal slices of the pairs and contiguous chunks
of the disks, with the same arithmetic (:func:`pair_contact`, :func:`contact_law`) and
summation order, so it gives bit-identical trajectories for any thread count.

Parameter vector ``law`` (from :meth:`diskpile.law.ContactLaw.as_array`):
``kn, kt, eta_n, eta_t, mu, mu_base, zeta_n, 2*zeta_n*sqrt(kn)``.

Room: the numba step loop and its scalar helpers. Imports ``native._jit``,
``native.contact``, ``native.layout``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from ._jit import fma, jit, variant
from .contact import MAX_OVERLAP, contact_law, pair_contact
from .layout import ACC_FIELDS, FX, FY, KI, KIN_FIELDS, KM, R, TH, TQ, VX, VY, W, X, Y

#: status codes returned by the step loops
OK, REBUILD, BAD = 0, 1, 2
#: where a step loop leaves the state (see :func:`advance`)
AT_STEP, PENDING = 0, 1


@jit()
def drift(x, y, vx, vy, rx, ry, dt, h2):
    """One disk's drift, scalars only.

    Args:
        x, y: position [m]; vx, vy: velocity [m/s]; rx, ry: position at the last build
            of the neighbour list [m]; dt: time step [s]; h2: (skin/2)^2 [m^2].

    Returns:
        (x + dt vx, y + dt vy, whether that is farther than skin/2 from (rx, ry)); a
        non-finite position (NaN) is always farther (not <=), so it asks for the rebuild
        where the engine checks for non-finite values.
    """
    x = fma(dt, vx, x)
    y = fma(dt, vy, y)
    ex = x - rx
    ey = y - ry
    return x, y, not ex * ex + ey * ey <= h2


@jit()
def half_kick(km, ki, fx, fy, tq, vx, vy, w):
    """Velocities (vx, vy) [m/s] and spin w [rad/s] after a half kick with force (fx, fy)
    [N] and torque tq [N m]; km = (dt/2)/m, ki = (dt/2)/I (the kick factors)."""
    return fma(km, fx, vx), fma(km, fy, vy), fma(ki, tq, w)


@jit()
def too_deep(r, y):
    """Whether a disk of radius r [m] at height y [m] overlaps the base by more than
    MAX_OVERLAP of its radius."""
    return r - y > MAX_OVERLAP * r


def _advance(kin, acc, mass, pair_i, pair_j, row, trow, tcol, bounds, rad_i, rad_j, eta_p, xi,
             fn, ft, sx, sy, fx, fy, over, xi_base, fn_base, ft_base, ref_pos, height, body, law,
             dt, half_skin, lim, nsteps, phase):
    """The step loop, written once and compiled twice (serially and multithreaded).

    ``kin`` and ``acc`` are the flattened kinematics and accumulator records, ``ref_pos``
    and ``body`` flattened (N, 2) arrays (x0, y0, x1, ...: a 2-D array's row stride is
    known only at run time, and LLVM does not vectorize the kick loop over it), the pair
    arrays those of a :class:`~diskpile.native.layout.PairState`
    (:mod:`diskpile.native.layout`); the kick factors are for ``dt``, and ``dt = 0``
    evaluates forces without kicks or drift. Disks are split into contiguous chunks
    ``bounds[t]:bounds[t+1]``, one per thread (one chunk when serial). A call that starts
    at a step boundary (AT_STEP) first takes the opening half kick, angle drift and drift
    of every disk, resets the force registers to the body forces and tests the skin. Then each
    step is two loops:

    1. every pair, the list in equal slices over the threads: its contact force on i
       (zero when not touching), forces, spring and overlap flag, each pair written to
       its own slots only (a flat loop without scatter, so that LLVM vectorizes it with
       gathers of the disks); and each chunk's disks tested for a base overlap;
    2. each chunk's disks in order: a disk sums its body force, the reactions of its pairs
       (h < i, i) in list order, its own pairs (i, j > i) in list order, then its base
       contact, into its force registers; then, over the same chunk, on the call's last
       step or a flagged one the closing half kick alone (the forces stay stored and the
       step ends at a boundary), on the others the closing half kick, the next step's
       opening one, the angle, the drift and skin test, and the registers reset to the
       body forces: straight-line code, which LLVM vectorizes 4-wide across the disks
       (measured against the fused loop of one pass, the same bits: 0.975-0.995 of a step
       at 495 disks, 0.997 at 10^4 on one thread, 0.938-0.967 on two). Loop 2 reads no
       other disk; loop 1 of the next step reads the drifted positions.

    That is the summation order of a serial loop that scatters each pair's reaction
    onto j as it goes, whatever the chunking: serial and multithreaded runs are
    bit-identical, and so are a call of n steps and n calls of one step.
    """
    n = mass.shape[0]
    npairs = pair_i.shape[0]
    nchunk = bounds.shape[0] - 1
    kn, kt, eta_c, eta_t, mu, mu_b, coef = law[0], law[1], law[2], law[3], law[4], \
        law[5], law[7]
    kick = dt > 0.0
    # a restitution law has a dashpot per pair; otherwise the constant eta_n (the value
    # eta_p holds then) is used instead (LLVM's vector loop then reads eta_p with a
    # masked load, vmaskmovpd, its mask off): measured 2 % of a step faster
    per_pair = coef > 0.0
    has_base = height == 0.0
    flag = np.zeros(nchunk, np.int64)
    done = 0
    if phase == AT_STEP:
        if nsteps <= 0:
            return done, OK, -1, phase
        for t in prange(nchunk):   # the opening half kick, the angle, body force; drift
            moved = False
            for i in range(bounds[t], bounds[t + 1]):
                a = KIN_FIELDS * i
                c = ACC_FIELDS * i
                vx, vy, w = half_kick(kin[a + KM], kin[a + KI], acc[c + FX], acc[c + FY],
                                      acc[c + TQ], kin[a + VX], kin[a + VY], kin[a + W])
                kin[a + VX] = vx
                kin[a + VY] = vy
                kin[a + W] = w
                acc[c + TH] = fma(dt, w, acc[c + TH])
                acc[c + FX] = body[2 * i]
                acc[c + FY] = body[2 * i + 1]
                acc[c + TQ] = 0.0
                kin[a + X], kin[a + Y], far = drift(kin[a + X], kin[a + Y], vx, vy,
                                                ref_pos[2 * i], ref_pos[2 * i + 1], dt,
                                                half_skin[i] * half_skin[i])
                moved |= far
            flag[t] = moved
        for t in range(nchunk):
            if flag[t] != 0:
                return done, REBUILD, -1, PENDING
    while True:
        # the forces of the drifted positions; the last step of the call stores them and
        # closes the step, the others take the next step's opening kick and drift too
        store = not kick or done + 1 >= nsteps
        for t in prange(nchunk):       # the pairs in equal slices, one per thread
            hit = False
            # unsigned bounds: a signed index would take NumPy's negative-index
            # wraparound, which keeps LLVM from vectorizing the loop
            for p in range(np.uint64(npairs * t // nchunk),
                           np.uint64(npairs * (t + 1) // nchunk)):
                i = pair_i[p]
                j = pair_j[p]
                a = KIN_FIELDS * i
                b = KIN_FIELDS * j
                dx = kin[b + X] + sx[p] - kin[a + X]
                dy = kin[b + Y] + sy[p] - kin[a + Y]
                ri = rad_i[p]
                rj = rad_j[p]
                rs = ri + rj
                d2 = fma(dx, dx, dy * dy)
                f_x, f_y, f_n, f_t, xi_new, delta = pair_contact(
                    dx, dy, d2, rs, kin[a + VX] - kin[b + VX], kin[a + VY] - kin[b + VY],
                    fma(kin[b + W], rj, kin[a + W] * ri), xi[p], kn, kt,
                    eta_p[p] if per_pair else eta_c, eta_t, mu, dt)
                touching = d2 < rs * rs      # computed for all, kept for these
                fx[p] = f_x if touching else 0.0
                fy[p] = f_y if touching else 0.0
                fn[p] = f_n if touching else 0.0
                ft[p] = f_t if touching else 0.0
                xi[p] = xi_new if touching else 0.0
                o = touching & (delta > lim)
                over[p] = o
                hit |= o
            if has_base:
                for i in range(bounds[t], bounds[t + 1]):
                    a = KIN_FIELDS * i
                    hit |= too_deep(kin[a + R], kin[a + Y])
            flag[t] = hit
        flagged = False
        for t in range(nchunk):
            flagged |= flag[t] != 0
        close = store or flagged
        for t in prange(nchunk):
            lo = np.uint64(bounds[t])
            hi = np.uint64(bounds[t + 1])
            for i in range(lo, hi):        # each disk's force: its sums, then the base
                a = np.uint64(KIN_FIELDS) * i
                c = np.uint64(ACC_FIELDS) * i
                yi, ri = kin[a + Y], kin[a + R]
                fxi, fyi, tqi = acc[c + FX], acc[c + FY], acc[c + TQ]
                for k in range(trow[i], trow[i + 1]):    # pairs (h, i): the reactions
                    p = tcol[k]
                    fxi -= fx[p]
                    fyi -= fy[p]
                    tqi = fma(ri, ft[p], tqi)
                for p in range(row[i], row[i + 1]):      # pairs (i, j)
                    fxi += fx[p]
                    fyi += fy[p]
                    tqi = fma(ri, ft[p], tqi)
                # the base (a wall at y = 0), after all pairs
                delta = ri - yi
                if has_base and delta > 0.0:
                    eta_n = coef * math.sqrt(mass[i]) if coef > 0.0 else eta_c
                    fnb, ftb, xi_base[i] = contact_law(delta, -kin[a + VY],
                                                       kin[a + VX] + kin[a + W] * ri,
                                                       xi_base[i], eta_n, kn, kt, eta_t,
                                                       mu_b, dt)
                    fn_base[i] = fnb
                    ft_base[i] = ftb
                    fxi += ftb
                    fyi += fnb
                    tqi = fma(ri, ftb, tqi)
                else:
                    xi_base[i] = fn_base[i] = ft_base[i] = 0.0
                acc[c + FX] = fxi
                acc[c + FY] = fyi
                acc[c + TQ] = tqi
            moved = False
            if not close:
                # the closing half kick, the next step's opening one with the same forces,
                # its angle and drift, the registers reset: straight-line code, which LLVM
                # vectorizes across the disks (kin, acc, body and ref_pos flat arrays)
                for i in range(lo, hi):
                    a = np.uint64(KIN_FIELDS) * i
                    c = np.uint64(ACC_FIELDS) * i
                    b = np.uint64(2) * i
                    km, ki = kin[a + KM], kin[a + KI]
                    fxi, fyi, tqi = acc[c + FX], acc[c + FY], acc[c + TQ]
                    vxi, vyi, wi = half_kick(km, ki, fxi, fyi, tqi, kin[a + VX], kin[a + VY],
                                             kin[a + W])
                    vxi, vyi, wi = half_kick(km, ki, fxi, fyi, tqi, vxi, vyi, wi)
                    acc[c + TH] = fma(dt, wi, acc[c + TH])
                    acc[c + FX] = body[b]
                    acc[c + FY] = body[b + 1]
                    acc[c + TQ] = 0.0
                    kin[a + VX] = vxi
                    kin[a + VY] = vyi
                    kin[a + W] = wi
                    kin[a + X], kin[a + Y], far = drift(kin[a + X], kin[a + Y], vxi, vyi,
                                                        ref_pos[b], ref_pos[b + 1], dt,
                                                        half_skin[i] * half_skin[i])
                    moved |= far
            elif kick:         # the call's last step, or a flagged one: the closing kick
                for i in range(lo, hi):
                    a = np.uint64(KIN_FIELDS) * i
                    c = np.uint64(ACC_FIELDS) * i
                    kin[a + VX], kin[a + VY], kin[a + W] = half_kick(
                        kin[a + KM], kin[a + KI], acc[c + FX], acc[c + FY], acc[c + TQ],
                        kin[a + VX], kin[a + VY], kin[a + W])
            flag[t] = moved
        done += 1
        if flagged:
            first = n
            for p in range(npairs):          # the first flagged pair has the lowest i
                if over[p] != 0:
                    first = pair_i[p]
                    break
            for i in range(min(first, n) if has_base else 0):
                a = KIN_FIELDS * i
                if too_deep(kin[a + R], kin[a + Y]):
                    first = i
                    break
            return done, BAD, first, AT_STEP
        if close:
            return done, OK, -1, AT_STEP
        for t in range(nchunk):
            if flag[t] != 0:
                return done, REBUILD, -1, PENDING


_advance_serial = jit(noalias=True)(variant(_advance, "_advance_serial"))
_advance_par = jit(parallel=True, noalias=True)(variant(_advance, "_advance_par"))


def advance(kin, acc, mass, idx, prs, xi_base, fn_base, ft_base, ref_pos, height, body,
            law, dt, half_skin, lim, nsteps, phase, parallel):
    """Take up to ``nsteps`` velocity-Verlet steps.

    Args:
        kin, acc: (N, 8) kinematics and (N, 4) accumulator records
            (:func:`~diskpile.native.layout.pack_disks`, kick factors for ``dt``), updated
            in place; at a step boundary acc holds the forces [N] and
            torques [N m] of the last evaluation; its last column is the angles [rad].
        mass: (N,) masses [kg].
        idx: the :class:`~diskpile.native.layout.PairIndex` of the neighbour list; prs: its
            :class:`~diskpile.native.layout.PairState`, springs and forces updated in place.
        xi_base, fn_base, ft_base: (N,) base springs [m] and forces [N].
        ref_pos: (N, 2) positions at the last build; half_skin: (N,) each disk's skin/2
            [m] (the list's ``half``): a disk farther than that from ref_pos asks for a
            rebuild.
        lim: a pair overlap above this [m] is flagged
            (:func:`~diskpile.native.contact.overlap_limit`).
        height (0: base at y = 0) [m], law (8,), dt [s]: as named.
        body: (N, 2) body force of each disk [N]: gravity m g and any external force
            (:func:`~diskpile.native.layout.body_forces`); the force registers start each
            step from it.
        phase: where the state stands, as the last call returned it: AT_STEP (a step
            boundary: full-step velocities, acc holds forces) or PENDING (the last call
            returned REBUILD after a drift: acc holds the body forces, the step's forces and
            closing kick are due before new steps start; with ``nsteps = 0`` the call
            only finishes that step, or with dt = 0 evaluates the forces at rest).
        parallel: run the chunks on threads. The choice is made here, in Python: a
            compiled caller of the multithreaded variant would start numba's worker
            threads even for serial runs, and they were seen to burn a second core.

    Returns:
        (steps completed, status OK/REBUILD/BAD, the flagged disk for BAD or -1, the
        phase to pass to the next call): BAD, at the boundary after the step, for a pair
        overlap above ``lim`` (flagging the pair's i) or a base overlap above
        MAX_OVERLAP of the radius, the first such disk. A non-finite position is never
        within the skin: it ends the call as REBUILD, so the caller checks for
        non-finite values before it rebuilds. On REBUILD the count excludes the step
        whose drift is done and whose forces are pending. OK and BAD always end at a
        step boundary (AT_STEP).
    """
    step_loop = _advance_par if parallel else _advance_serial
    return step_loop(kin.reshape(-1), acc.reshape(-1), mass, *idx, *prs, xi_base, fn_base,
                     ft_base, ref_pos.reshape(-1), height, body.reshape(-1), law, dt,
                     half_skin, lim, nsteps, phase)
