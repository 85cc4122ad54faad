"""numba kernels: the per-contact law, the force loops and velocity-Verlet stepping.

Run loop of :func:`advance`::

    for step in range(nsteps):
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick
        x += dt * v ; theta += dt * omega               # drift; F, tau reset to m g, 0
        if some disk moved > skin/2 since the last build: return REBUILD (forces pending)
        F += sum of contact forces ; tau += sum of r * ft            # forces at x(t+dt)
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick (fused with the base)

Inside one call the closing half kick of a step, the opening half kick of the next (two
roundings, as two separate kicks would round them), its angle and position drift and the
skin test are taken together, disk by disk, in the disk loop, which also resets the
disk's force registers to its body force (gravity and any external force); only a call's
first step has a loop of its own for them. The call's last step, and a flagged one, store
the forces, so every call starts and ends at a step boundary.
The dashpots and the tangential-spring increment use the half-step velocities, so the
spring elongation grows by exactly the relative tangential displacement of the drift.
Each step computes every listed pair in one flat loop (its force on i into its own slots,
no scatter: LLVM vectorizes it, with gathers of the disks), then every disk sums its
forces in one fixed order: its body force, the reactions of its pairs (h < i, i) in list order,
its own pairs (i, j > i) in list order, the base. Disks live in one packed record per
disk (:data:`X` ...), pairs in flat arrays (:class:`Pairs`) with unsigned indices
(:class:`PairIndex`). The multithreaded path runs the same loops on equal slices of the
pairs and contiguous chunks of the disks, with the same arithmetic (:func:`pair_contact`,
:func:`contact_law`) and summation order, so it gives bit-identical trajectories for any
thread count.

Parameter vector ``law`` (from :meth:`diskpile.law.ContactLaw.as_array`):
``kn, kt, eta_n, eta_t, mu, mu_base, zeta_n, 2*zeta_n*sqrt(kn)``.
"""

from __future__ import annotations

import math
import types
from typing import NamedTuple

import numpy as np
from numba import prange

from ._jit import fma, jit

#: status codes returned by the step loops
OK, REBUILD, BAD = 0, 1, 2
#: where a step loop leaves the state (see :func:`advance`)
AT_STEP, PENDING = 0, 1
#: an overlap above this fraction of the smaller radius stops the run
MAX_OVERLAP = 0.05


@jit()
def contact_law(delta, vn, vt, xi, eta_n, kn, kt, eta_t, mu, dt):
    """Linear spring-dashpot normal force and Coulomb-capped tangential spring.

    Args:
        delta: overlap [m], > 0.
        vn: normal approach speed [m/s] (positive when closing).
        vt: tangential relative speed of the contact points [m/s].
        xi: tangential spring elongation before this step [m].
        eta_n, eta_t: dashpots [kg/s]; kn, kt: stiffnesses [N/m]; mu: friction [-];
        dt: time step [s].

    Returns:
        (fn [N] >= 0, ft [N] on the first body along t, new xi [m]).
    """
    fn = fma(kn, delta, eta_n * vn)
    if fn < 0.0:
        fn = 0.0
    xi_new = fma(vt, dt, xi)
    ev = eta_t * vt
    ft = fma(-kt, xi_new, -ev)
    cap = mu * fn
    if abs(ft) > cap:
        ft = math.copysign(cap, ft)
        xi_new = -(ft + ev) / kt
    return fn, ft, xi_new


def pair_dashpots(pairs, mass, law) -> np.ndarray:
    """(P,) normal dashpot [kg/s] of each pair (i, j) of ``pairs`` (P, 2): ``law``'s eta_n,
    or with a restitution coefficient (``law[7]`` > 0) law[7] * sqrt(reduced mass), in
    the rounding of the step loops, which take them from here (one load per pair instead
    of a branch on the damping mode and two gathers of the masses: 4 % of a step)."""
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    mass = np.asarray(mass, dtype=np.float64)
    coef = float(law[7])
    if coef > 0.0:
        mi, mj = mass[pairs[:, 0]], mass[pairs[:, 1]]
        return coef * np.sqrt(mi * mj / (mi + mj))
    return np.full(len(pairs), float(law[2]))


@jit()
def pair_contact(dx, dy, d2, rs, gx0, gy0, w, xi, kn, kt, eta_n, eta_t, mu, dt):
    """Contact of a touching pair (d2 < rs^2), scalars only.

    Args:
        dx, dy: separation x_j - x_i [m]; d2 = dx^2 + dy^2; rs = r_i + r_j [m].
        gx0, gy0: v_i - v_j [m/s]; w = omega_i r_i + omega_j r_j [m/s].
        xi: spring [m]; the rest as :func:`contact_law` (eta_n from :func:`pair_dashpots`).

    Returns:
        (fx, fy force on i [N], fn [N], ft [N], new xi [m], overlap [m]).
    """
    d = math.sqrt(d2)
    inv_d = d * (1.0 / d2)      # the division runs beside the square root, not after it
    nx = dx * inv_d
    ny = dy * inv_d
    # the contact points move apart at g + w (-ny, nx): projected on n the spin drops out,
    # projected on t = (-ny, nx) it adds w (|n| = 1)
    fn, ft, xi_new = contact_law(rs - d, fma(gx0, nx, gy0 * ny),
                                 fma(gy0, nx, fma(-gx0, ny, w)), xi, eta_n, kn, kt, eta_t,
                                 mu, dt)
    return -fma(fn, nx, ft * ny), fma(ft, nx, -fn * ny), fn, ft, xi_new, rs - d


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


#: columns of the packed disk record ``D`` (N, 8): position, velocity, angular velocity,
#: radius, and the half-kick factors (dt/2)/m, (dt/2)/I; and of the force record ``A``
#: (N, 4): force, torque, angle. A disk's kinematics sit in one 64-byte row, so the pair
#: loop gathers a neighbour from one cache line (measured 1.26x on the whole step against
#: separate (N, 2)/(N,) arrays), and a kick or drift touches two rows.
X, Y, VX, VY, W, R, KM, KI = range(8)
FX, FY, TQ, TH = range(4)
DISK_FIELDS, FORCE_FIELDS = 8, 4


class Pairs(NamedTuple):
    """The per-pair arrays of a neighbour list, each (P,) and its own allocation (the step
    loops are compiled with numba's ``noalias`` flag, :func:`diskpile._jit.jit`).

    Attributes:
        xi: tangential springs [m]; fn, ft: normal and tangential forces [N] (state).
        sx, sy: image offsets shift * period [m] added to x_j, y_j.
        fx, fy: force on i [N] of the last evaluation, zero for a pair not touching; over:
            int8, 1 where the overlap exceeded the flag limit (work arrays).
    """

    xi: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    sx: np.ndarray
    sy: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    over: np.ndarray


def kick_factors(dt, mass, inertia) -> tuple[np.ndarray, np.ndarray]:
    """(N,) half-kick factors (dt/2) * (1/m) [s/kg] and (dt/2) * (1/I) [s/(kg m^2)], rounded
    as the step loops once computed them."""
    half = 0.5 * float(dt)
    return half * (1.0 / np.asarray(mass)), half * (1.0 / np.asarray(inertia))


def pack_disks(pos, vel, omega, radius, mass, inertia, dt) -> np.ndarray:
    """The packed disk record (N, 8) from the separate arrays (see :data:`X` ...) for
    time step ``dt`` [s]."""
    d = np.zeros((len(radius), DISK_FIELDS))
    d[:, X:Y + 1] = pos
    d[:, VX:VY + 1] = vel
    d[:, W] = omega
    d[:, R] = radius
    d[:, KM], d[:, KI] = kick_factors(dt, mass, inertia)
    return d


class PairIndex(NamedTuple):
    """A neighbour list as the step loops take it (see :func:`index`).

    Attributes:
        pi, pj: (P,) uint32 disks of each pair, i < j, sorted by (i, j).
        row: (N+1,) uint64, the first pair of each disk i (its pairs (i, j > i)).
        trow: (N+1,) uint64 and tcol: (P,) uint32, the transposed list: the pairs
            ``tcol[trow[j]:trow[j+1]]`` are those (i < j, j), in list order.
        bounds: (nchunk+1,) uint32 disk chunks, one per thread (:func:`chunks`).
        rad_i, rad_j: (P,) radii [m] of each pair's disks, gathered once per list (two
            gathers fewer per pair in the vectorized pair loop: measured 3-5 % of a step).
        eta_p: (P,) normal dashpots [kg/s] (:func:`pair_dashpots`).

    Unsigned indices spare the loops NumPy's negative-index wraparound on every gather
    (measured ~8 % of a step).
    """

    pi: np.ndarray
    pj: np.ndarray
    row: np.ndarray
    trow: np.ndarray
    tcol: np.ndarray
    bounds: np.ndarray
    rad_i: np.ndarray
    rad_j: np.ndarray
    eta_p: np.ndarray


def pairs_of(xi, shift, width, height, fn=0.0, ft=0.0) -> Pairs:
    """The :class:`Pairs` of a list with springs ``xi`` (P,) [m] and periodic images
    ``shift`` (P, 2) int in a box of periods ``width``, ``height`` [m] (height 0: not
    periodic); forces ``fn``, ``ft`` (P,) [N], default zero."""
    npairs = len(xi)
    shift = np.asarray(shift).reshape(-1, 2)

    def column(value):
        return np.array(np.broadcast_to(np.asarray(value, dtype=np.float64), (npairs,)))

    return Pairs(column(xi), column(fn), column(ft), shift[:, 0] * float(width),
                 shift[:, 1] * float(height), np.zeros(npairs), np.zeros(npairs),
                 np.zeros(npairs, np.int8))


def index(pairs, radius, mass, law, nchunk) -> PairIndex:
    """The :class:`PairIndex` of an (i, j)-sorted list.

    Args:
        pairs: (P, 2) int, i < j, sorted by (i, j); radius, mass: (N,) disk radii [m]
            and masses [kg]; law: (8,) the contact law's parameter vector; nchunk: disk
            chunks (threads).
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    radius = np.asarray(radius, dtype=np.float64)
    n = len(radius)
    row = np.searchsorted(pairs[:, 0], np.arange(n + 1))
    tcol = np.argsort(pairs[:, 1], kind="stable")      # by j, each j's pairs in list order
    trow = np.searchsorted(pairs[tcol, 1], np.arange(n + 1))
    return PairIndex(np.ascontiguousarray(pairs[:, 0], dtype=np.uint32),
                     np.ascontiguousarray(pairs[:, 1], dtype=np.uint32),
                     row.astype(np.uint64), trow.astype(np.uint64), tcol.astype(np.uint32),
                     chunks(pairs, row, nchunk).astype(np.uint32), radius[pairs[:, 0]],
                     radius[pairs[:, 1]], pair_dashpots(pairs, mass, law))


def _advance(D, A, mass, pi, pj, row, trow, tcol, bounds, rad_i, rad_j, eta_p, xi, fn, ft,
             sx, sy, fx, fy, over, xi_base, fn_base, ft_base, ref_pos, height, body, law,
             dt, half_skin, lim, nsteps, phase):
    """The step loop, written once and compiled twice (serially and multithreaded).

    ``D`` and ``A`` are the flattened disk and force records (see :data:`X`), the pair
    arrays those of :class:`Pairs`; the kick factors are for ``dt``, and ``dt = 0``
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
       contact; its force is then complete, so the closing half kick follows at once. On
       the call's last step, or a flagged one, the forces are stored and the step ends at
       a boundary; on the others the next step's opening half kick, angle drift, drift
       and skin test follow and the registers are reset to the body forces (loop 2 reads no other
       disk, loop 1 of the next step reads the drifted positions).

    That is the summation order of a serial loop that scatters each pair's reaction
    onto j as it goes, whatever the chunking: serial and multithreaded runs are
    bit-identical, and so are a call of n steps and n calls of one step.
    """
    n = mass.shape[0]
    npairs = pi.shape[0]
    nchunk = bounds.shape[0] - 1
    kn, kt, eta_c, eta_t, mu, mu_b, coef = law[0], law[1], law[2], law[3], law[4], \
        law[5], law[7]
    kick = dt > 0.0
    h2 = half_skin * half_skin
    has_base = height == 0.0
    flag = np.zeros(nchunk, np.int64)
    done = 0
    if phase == AT_STEP:
        if nsteps <= 0:
            return done, OK, -1, phase
        for t in prange(nchunk):   # the opening half kick, the angle, body force; drift
            moved = False
            for i in range(bounds[t], bounds[t + 1]):
                a = DISK_FIELDS * i
                c = FORCE_FIELDS * i
                vx, vy, w = half_kick(D[a + KM], D[a + KI], A[c + FX], A[c + FY],
                                      A[c + TQ], D[a + VX], D[a + VY], D[a + W])
                D[a + VX] = vx
                D[a + VY] = vy
                D[a + W] = w
                A[c + TH] = fma(dt, w, A[c + TH])
                A[c + FX] = body[i, 0]
                A[c + FY] = body[i, 1]
                A[c + TQ] = 0.0
                D[a + X], D[a + Y], far = drift(D[a + X], D[a + Y], vx, vy, ref_pos[i, 0],
                                                ref_pos[i, 1], dt, h2)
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
                i = pi[p]
                j = pj[p]
                a = DISK_FIELDS * i
                b = DISK_FIELDS * j
                dx = D[b + X] + sx[p] - D[a + X]
                dy = D[b + Y] + sy[p] - D[a + Y]
                ri = rad_i[p]
                rj = rad_j[p]
                rs = ri + rj
                d2 = fma(dx, dx, dy * dy)
                f_x, f_y, f_n, f_t, xi_new, delta = pair_contact(
                    dx, dy, d2, rs, D[a + VX] - D[b + VX], D[a + VY] - D[b + VY],
                    fma(D[b + W], rj, D[a + W] * ri), xi[p], kn, kt,
                    eta_p[p], eta_t, mu, dt)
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
                    a = DISK_FIELDS * i
                    hit |= too_deep(D[a + R], D[a + Y])
            flag[t] = hit
        flagged = False
        for t in range(nchunk):
            flagged |= flag[t] != 0
        close = store or flagged
        for t in prange(nchunk):
            moved = False
            for i in range(bounds[t], bounds[t + 1]):
                a = DISK_FIELDS * i
                c = FORCE_FIELDS * i
                yi, ri = D[a + Y], D[a + R]
                vxi, vyi, wi = D[a + VX], D[a + VY], D[a + W]
                fxi, fyi, tqi = A[c + FX], A[c + FY], A[c + TQ]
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
                wri = wi * ri
                if has_base and delta > 0.0:
                    eta_n = coef * math.sqrt(mass[i]) if coef > 0.0 else eta_c
                    fnb, ftb, xi_base[i] = contact_law(delta, -vyi, vxi + wri, xi_base[i],
                                                       eta_n, kn, kt, eta_t, mu_b, dt)
                    fn_base[i] = fnb
                    ft_base[i] = ftb
                    fxi += ftb
                    fyi += fnb
                    tqi = fma(ri, ftb, tqi)
                else:
                    xi_base[i] = fn_base[i] = ft_base[i] = 0.0
                if kick:       # closing half kick
                    vxi, vyi, wi = half_kick(D[a + KM], D[a + KI], fxi, fyi, tqi, vxi, vyi,
                                             wi)
                if close:
                    A[c + FX] = fxi
                    A[c + FY] = fyi
                    A[c + TQ] = tqi
                else:          # the next step's opening half kick, with the same forces
                    vxi, vyi, wi = half_kick(D[a + KM], D[a + KI], fxi, fyi, tqi, vxi, vyi,
                                             wi)
                    A[c + TH] = fma(dt, wi, A[c + TH])
                    A[c + FX] = body[i, 0]
                    A[c + FY] = body[i, 1]
                    A[c + TQ] = 0.0
                if kick:
                    D[a + VX] = vxi
                    D[a + VY] = vyi
                    D[a + W] = wi
                if not close:  # and the drift
                    D[a + X], D[a + Y], far = drift(D[a + X], yi, vxi, vyi, ref_pos[i, 0],
                                                    ref_pos[i, 1], dt, h2)
                    moved |= far
            flag[t] = moved
        done += 1
        if flagged:
            first = n
            for p in range(npairs):          # the first flagged pair has the lowest i
                if over[p] != 0:
                    first = pi[p]
                    break
            for i in range(min(first, n) if has_base else 0):
                a = DISK_FIELDS * i
                if too_deep(D[a + R], D[a + Y]):
                    first = i
                    break
            return done, BAD, first, AT_STEP
        if close:
            return done, OK, -1, AT_STEP
        for t in range(nchunk):
            if flag[t] != 0:
                return done, REBUILD, -1, PENDING


def _variant(fn, name: str):
    """A copy of ``fn`` under another name. numba's on-disk cache names its files after a
    function's qualified name and line and does not tell jit options apart, so two
    variants compiled from one function would load each other's machine code (seen: the
    "serial" loop running multithreaded and the threaded one serially)."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__,
                              fn.__closure__)
    copy.__qualname__ = name
    copy.__doc__ = fn.__doc__
    return copy


_advance_serial = jit(noalias=True)(_variant(_advance, "_advance_serial"))
_advance_par = jit(parallel=True, noalias=True)(_variant(_advance, "_advance_par"))


def advance(D, A, mass, idx, prs, xi_base, fn_base, ft_base, ref_pos, height, body,
            law, dt, half_skin, lim, nsteps, phase, parallel):
    """Take up to ``nsteps`` velocity-Verlet steps.

    Args:
        D, A: (N, 8) disk and (N, 4) force records (:func:`pack_disks`, kick factors for
            ``dt``), updated in place; at a step boundary A holds the forces [N] and
            torques [N m] of the last evaluation; its last column is the angles [rad].
        mass: (N,) masses [kg].
        idx: the :class:`PairIndex` of the neighbour list; prs: its :class:`Pairs`
            (:func:`pairs_of`), springs and forces updated in place.
        xi_base, fn_base, ft_base: (N,) base springs [m] and forces [N].
        ref_pos: (N, 2) positions at the last build; half_skin: skin/2 [m].
        lim: a pair overlap above this [m] is flagged (:func:`overlap_limit`).
        height (0: base at y = 0) [m], law (8,), dt [s]: as named.
        body: (N, 2) body force of each disk [N]: gravity m g and any external force
            (:func:`body_forces`); the force registers start each step from it.
        phase: where the state stands, as the last call returned it: AT_STEP (a step
            boundary: full-step velocities, A holds forces) or PENDING (the last call
            returned REBUILD after a drift: A holds the body forces, the step's forces and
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
    return step_loop(D.reshape(-1), A.reshape(-1), mass, *idx, *prs, xi_base, fn_base,
                     ft_base, ref_pos, height, body, law, dt, half_skin, lim, nsteps,
                     phase)


def overlap_limit(radius) -> float:
    """The pair overlap [m] the step loops flag: MAX_OVERLAP of the smallest radius, a
    bound below MAX_OVERLAP of every pair's smaller radius that costs one comparison per
    pair. A flag is a candidate: the caller checks the exact per-pair limit."""
    return MAX_OVERLAP * float(np.min(radius)) if len(radius) else 0.0


def body_forces(mass, gravity, external=None) -> np.ndarray:
    """(N, 2) body force of each disk [N]: m g (``gravity`` (2,) [m/s^2], ``mass`` (N,)
    [kg]) plus ``external`` (N, 2) [N] where given (the product m g rounds as the step
    loops' own did, so runs without external forces keep their bits)."""
    body = np.column_stack([mass * gravity[0], mass * gravity[1]])
    return body if external is None else body + external


def reset_forces(A, body):
    """Reset the force record A (N, 4) to the body forces ``body`` (N, 2) [N] and zero
    torques."""
    A[:, FX] = body[:, 0]
    A[:, FY] = body[:, 1]
    A[:, TQ] = 0.0


def compute_forces(pos, vel, omega, radius, mass, inertia, force, torque, pairs, shift, xi,
                   fn, ft, xi_base, fn_base, ft_base, width, height, gravity, law, dt,
                   nchunk=1):
    """Total forces and torques at the current positions, then the closing half kick of
    dt/2 (the second half of a step of :func:`advance`), on separate arrays (packed and
    unpacked here). With ``dt = 0`` it only evaluates the forces (springs
    and velocities unchanged). ``nchunk > 1`` runs the multithreaded loop on that many
    chunks.

    Returns:
        The first flagged disk (an overlap over :func:`overlap_limit`), or -1.
    """
    n = len(radius)
    D = pack_disks(pos, vel, omega, radius, mass, inertia, dt)
    A = np.zeros((n, FORCE_FIELDS))
    body = body_forces(np.asarray(mass, dtype=np.float64), gravity)
    reset_forces(A, body)
    prs = pairs_of(xi, shift, width, height, fn, ft)
    idx = index(pairs, radius, mass, law, nchunk)
    # own copies of the arrays the loops write (they are compiled noalias: a caller's two
    # views of one buffer must not reach them)
    base = [np.array(b, dtype=np.float64) for b in (xi_base, fn_base, ft_base)]
    done, status, disk, _ = advance(D, A, mass, idx, prs, *base, pos, height, body, law,
                                    dt, 0.0, overlap_limit(radius), 0, PENDING, nchunk > 1)
    xi_base[:], fn_base[:], ft_base[:] = base
    xi[:], fn[:], ft[:] = prs.xi, prs.fn, prs.ft
    vel[:] = D[:, VX:VY + 1]
    omega[:] = D[:, W]
    force[:] = A[:, FX:FY + 1]
    torque[:] = A[:, TQ]
    return disk


@jit()
def chunks(pairs, row, nchunk):
    """Split N disks into ``nchunk`` contiguous chunks of about equal work for the disk
    loop of :func:`_advance`, which reads each pair twice (at its i and at its j) and
    does some work per disk.

    Args:
        pairs: (P, 2) int64 sorted by (i, j); row: (N+1,) first pair of each disk i.

    Returns:
        bounds (nchunk+1,), the first disk of each chunk and N.
    """
    n = row.shape[0] - 1
    npairs = pairs.shape[0]
    bounds = np.empty(nchunk + 1, np.int64)
    bounds[0] = 0
    bounds[nchunk] = n
    below = np.zeros(n + 1, np.int64)      # below[k]: pairs whose j < k
    for p in range(npairs):
        below[pairs[p, 1] + 1] += 1
    for k in range(n):
        below[k + 1] += below[k]
    total = 2.0 * npairs + n
    k = 0
    for t in range(1, nchunk):
        target = total * t / nchunk
        while k < n and row[k] + below[k] + k < target:
            k += 1
        bounds[t] = k
    return bounds
