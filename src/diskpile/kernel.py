"""numba kernels: the per-contact law, the force loops and velocity-Verlet stepping.

Run loop of :func:`advance`::

    for step in range(nsteps):
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick
        x += dt * v ; theta += dt * omega               # drift
        if some disk moved > skin/2 since the last build: return REBUILD (forces pending)
        F = m g + sum of contact forces ; tau = sum of r * ft       # forces at x(t+dt)
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick (fused with the base)

The dashpots and the tangential-spring increment use the half-step velocities, so the
spring elongation grows by exactly the relative tangential displacement of the drift.
Every disk sums its forces in one fixed order: gravity, its pairs in list order, the base.
The serial path scatters each pair's force as it is computed; the multithreaded path
computes all pairs first (pairs are independent) and then gathers per disk through a CSR
index (disks are independent), in the same order. Both share the per-contact arithmetic
(:func:`pair_contact`, :func:`contact_law`), so they give bit-identical trajectories for
any thread count.

Parameter vector ``law`` (from :meth:`diskpile.law.ContactLaw.as_array`):
``kn, kt, eta_n, eta_t, mu, mu_base, zeta_n, 2*zeta_n*sqrt(kn)``.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import prange

from ._jit import jit

#: status codes returned by the step loops
OK, REBUILD, BAD = 0, 1, 2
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
    fn = kn * delta + eta_n * vn
    if fn < 0.0:
        fn = 0.0
    xi_new = xi + vt * dt
    ft = -kt * xi_new - eta_t * vt
    cap = mu * fn
    if abs(ft) > cap:
        ft = math.copysign(cap, ft)
        xi_new = -(ft + eta_t * vt) / kt
    return fn, ft, xi_new


@jit()
def pair_contact(dx, dy, d2, rs, gx0, gy0, w, mi, mj, xi, kn, kt, eta_c, eta_t, mu, coef,
                 dt):
    """Contact of a touching pair (d2 < rs^2), scalars only.

    Args:
        dx, dy: separation x_j - x_i [m]; d2 = dx^2 + dy^2; rs = r_i + r_j [m].
        gx0, gy0: v_i - v_j [m/s]; w = omega_i r_i + omega_j r_j [m/s].
        mi, mj: masses [kg] (used when coef > 0: eta_n = coef * sqrt(mi mj / (mi + mj))).
        xi: spring [m]; the rest as :func:`contact_law`, eta_c the constant eta_n.

    Returns:
        (fx, fy force on i [N], fn [N], ft [N], new xi [m], overlap [m]).
    """
    d = math.sqrt(d2)
    inv_d = 1.0 / d
    nx = dx * inv_d
    ny = dy * inv_d
    gx = gx0 - w * ny
    gy = gy0 + w * nx
    eta_n = coef * math.sqrt(mi * mj / (mi + mj)) if coef > 0.0 else eta_c
    fn, ft, xi_new = contact_law(rs - d, gx * nx + gy * ny, gy * nx - gx * ny, xi, eta_n,
                                 kn, kt, eta_t, mu, dt)
    return -fn * nx - ft * ny, -fn * ny + ft * nx, fn, ft, xi_new, rs - d


def _advance(pos, vel, theta, omega, force, torque, radius, mass, inv_mass, inv_inertia,
             pairs, row, shift, xi, fn, ft, xi_base, fn_base, ft_base, ref_pos, width,
             height, gravity, law, dt, half_skin, nsteps, forces_pending, bounds,
             cross_start, cross, pfx, pfy, touch):
    """The step loop, written once and compiled twice (serially and multithreaded).

    Disks are split into contiguous chunks ``bounds[t]:bounds[t+1]``, one per thread (one
    chunk when serial). Each step is three loops over chunks:

    1. half kick and drift of the chunk's disks, noting whether one moved skin/2;
    2. each chunk's disks set to gravity, plus the *cross* pairs ``cross[cross_start[t]:
       cross_start[t+1]]`` (i in an earlier chunk, j in chunk t, in list order): each is
       computed once here, its force applied to j, and stored in (pfx, pfy, touch) for i;
    3. the rows of the (i, j)-sorted list of the chunk's disks in order: each pair's force
       summed into i's registers and scattered onto j (pairs with j beyond the chunk come
       from step 2); once its row is done a disk's force is complete (its lower pairs came
       earlier), so its base contact and closing half kick follow at once.

    So every disk sums gravity, its pairs in list order, then the base, whatever the
    chunking: serial and multithreaded runs are bit-identical. Within a step, loop 3
    writes only the chunk's own disks and reads the velocities of its own disks, which
    are kicked only after every pair reading them is done.
    """
    n = pos.shape[0]
    nchunk = bounds.shape[0] - 1
    kn, kt, eta_c, eta_t, mu, mu_b, coef = law[0], law[1], law[2], law[3], law[4], \
        law[5], law[7]
    half_dt = 0.5 * dt
    h2 = half_skin * half_skin
    gx = gravity[0]
    gy = gravity[1]
    has_base = height == 0.0
    flag = np.zeros(nchunk, np.int64)
    done = 0
    while True:
        if forces_pending:
            for t in prange(nchunk):
                for k in range(bounds[t], bounds[t + 1]):
                    force[k, 0] = mass[k] * gx
                    force[k, 1] = mass[k] * gy
                    torque[k] = 0.0
                for q in range(cross_start[t], cross_start[t + 1]):
                    p = cross[q]
                    i = pairs[p, 0]
                    j = pairs[p, 1]
                    dx = pos[j, 0] + shift[p, 0] * width - pos[i, 0]
                    dy = pos[j, 1] + shift[p, 1] * height - pos[i, 1]
                    ri = radius[i]
                    rs = ri + radius[j]
                    d2 = dx * dx + dy * dy
                    if not d2 < rs * rs:
                        xi[p] = fn[p] = ft[p] = 0.0
                        touch[p] = 0
                        continue
                    fx, fy, fn[p], f_t, xi[p], delta = pair_contact(
                        dx, dy, d2, rs, vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1],
                        omega[i] * ri + omega[j] * radius[j], mass[i], mass[j], xi[p], kn,
                        kt, eta_c, eta_t, mu, coef, dt)
                    ft[p] = f_t
                    pfx[p] = fx
                    pfy[p] = fy
                    force[j, 0] -= fx
                    force[j, 1] -= fy
                    torque[j] += radius[j] * f_t
                    touch[p] = 2 if delta > MAX_OVERLAP * min(ri, radius[j]) else 1
            for t in prange(nchunk):
                hi = bounds[t + 1]
                first = n
                for i in range(bounds[t], hi):
                    xi_, yi, ri, mi = pos[i, 0], pos[i, 1], radius[i], mass[i]
                    vxi, vyi, wri = vel[i, 0], vel[i, 1], omega[i] * radius[i]
                    fxi, fyi, tqi = force[i, 0], force[i, 1], torque[i]
                    bad = False
                    for p in range(row[i], row[i + 1]):
                        j = pairs[p, 1]
                        if j >= hi:
                            c = touch[p]
                            if c != 0:
                                fxi += pfx[p]
                                fyi += pfy[p]
                                tqi += ri * ft[p]
                                bad |= c == 2
                            continue
                        dx = pos[j, 0] + shift[p, 0] * width - xi_
                        dy = pos[j, 1] + shift[p, 1] * height - yi
                        rs = ri + radius[j]
                        d2 = dx * dx + dy * dy
                        if not d2 < rs * rs:
                            xi[p] = fn[p] = ft[p] = 0.0
                            continue
                        fx, fy, fn[p], f_t, xi[p], delta = pair_contact(
                            dx, dy, d2, rs, vxi - vel[j, 0], vyi - vel[j, 1],
                            wri + omega[j] * radius[j], mi, mass[j], xi[p], kn, kt, eta_c,
                            eta_t, mu, coef, dt)
                        ft[p] = f_t
                        fxi += fx
                        fyi += fy
                        tqi += ri * f_t
                        force[j, 0] -= fx
                        force[j, 1] -= fy
                        torque[j] += radius[j] * f_t
                        bad |= delta > MAX_OVERLAP * min(ri, radius[j])
                    # the base (a wall at y = 0), after all pairs
                    delta = ri - yi
                    if has_base and delta > 0.0:
                        eta_n = coef * math.sqrt(mi) if coef > 0.0 else eta_c
                        fnb, ftb, xi_base[i] = contact_law(delta, -vyi, vxi + wri,
                                                           xi_base[i], eta_n, kn, kt, eta_t,
                                                           mu_b, dt)
                        fn_base[i] = fnb
                        ft_base[i] = ftb
                        fxi += ftb
                        fyi += fnb
                        tqi += ri * ftb
                        bad |= delta > MAX_OVERLAP * ri
                    else:
                        xi_base[i] = fn_base[i] = ft_base[i] = 0.0
                    force[i, 0] = fxi
                    force[i, 1] = fyi
                    torque[i] = tqi
                    # closing half kick
                    vx = vxi + half_dt * inv_mass[i] * fxi
                    vy = vyi + half_dt * inv_mass[i] * fyi
                    w = omega[i] + half_dt * inv_inertia[i] * tqi
                    vel[i, 0] = vx
                    vel[i, 1] = vy
                    omega[i] = w
                    bad |= not abs(vx) + abs(vy) + abs(w) < np.inf
                    if bad and first == n:
                        first = i
                flag[t] = first
            done += 1
            for t in range(nchunk):
                if flag[t] < n:
                    return done, BAD, flag[t]
        if done >= nsteps:
            return done, OK, -1
        forces_pending = True
        for t in prange(nchunk):
            moved = 0
            for i in range(bounds[t], bounds[t + 1]):
                vx = vel[i, 0] + half_dt * inv_mass[i] * force[i, 0]
                vy = vel[i, 1] + half_dt * inv_mass[i] * force[i, 1]
                omega[i] += half_dt * inv_inertia[i] * torque[i]
                vel[i, 0] = vx
                vel[i, 1] = vy
                x = pos[i, 0] + dt * vx
                y = pos[i, 1] + dt * vy
                pos[i, 0] = x
                pos[i, 1] = y
                theta[i] += dt * omega[i]
                ex = x - ref_pos[i, 0]
                ey = y - ref_pos[i, 1]
                if ex * ex + ey * ey > h2:
                    moved = 1
            flag[t] = moved
        for t in range(nchunk):
            if flag[t] != 0:
                return done, REBUILD, -1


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


_advance_serial = jit()(_variant(_advance, "_advance_serial"))
_advance_par = jit(parallel=True)(_variant(_advance, "_advance_par"))


def advance(pos, vel, theta, omega, force, torque, radius, mass, inv_mass, inv_inertia, pairs,
            row, shift, xi, fn, ft, xi_base, fn_base, ft_base, ref_pos, width, height, gravity,
            law, dt, half_skin, nsteps, forces_pending, bounds, cross_start, cross, pfx, pfy,
            touch, parallel):
    """Take up to ``nsteps`` velocity-Verlet steps.

    Args:
        pos, vel, theta, omega, force, torque: (N, 2) / (N,) disk arrays, updated in place.
        radius, mass, inv_mass, inv_inertia: (N,) r [m], m [kg], 1/m, 1/I.
        pairs, row, shift: the (i, j)-sorted list, its row starts (N+1,) and images.
        xi, fn, ft; xi_base, fn_base, ft_base: pair and base springs and forces.
        ref_pos: (N, 2) positions at the last build; half_skin: skin/2 [m].
        width, height (0: base at y = 0), gravity (2,), law (8,), dt: as named.
        forces_pending: True when the last call returned REBUILD after its drift, so the
            step must be finished (forces + closing kick) before new steps start.
        bounds, cross_start, cross: the chunking of :func:`chunks`;
        pfx, pfy, touch: (P,) float, float, int8 work arrays.
        parallel: run the chunks on threads. The choice is made here, in Python: a
            compiled caller of the multithreaded variant would start numba's worker
            threads even for serial runs, and they were seen to burn a second core.

    Returns:
        (steps completed, status OK/REBUILD/BAD, the flagged disk for BAD or -1): BAD for
        an overlap above MAX_OVERLAP of the smaller radius (flagging the pair's i) or a
        non-finite velocity; the first such disk. On REBUILD the count excludes the step
        whose drift is done and whose forces are pending.
    """
    step_loop = _advance_par if parallel else _advance_serial
    return step_loop(pos, vel, theta, omega, force, torque, radius, mass, inv_mass,
                     inv_inertia, pairs, row, shift, xi, fn, ft, xi_base, fn_base, ft_base,
                     ref_pos, width, height, gravity, law, dt, half_skin, nsteps,
                     forces_pending, bounds, cross_start, cross, pfx, pfy, touch)


def compute_forces(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force, torque,
                   pairs, row, shift, xi, fn, ft, xi_base, fn_base, ft_base, width, height,
                   gravity, law, dt, bounds, cross_start, cross, pfx, pfy, touch, parallel):
    """Total forces and torques at the current positions, then the closing half kick of
    dt/2 (the second half of a step of :func:`advance`). With ``dt = 0`` it only evaluates
    the forces (springs and velocities unchanged).

    Returns:
        The first flagged disk (overlap over the limit or non-finite velocity), or -1.
    """
    done, status, disk = advance(pos, vel, pos[:0, 0].copy(), omega, force, torque, radius,
                                 mass, inv_mass, inv_inertia, pairs, row, shift, xi, fn, ft,
                                 xi_base, fn_base, ft_base, pos, width, height, gravity, law,
                                 dt, 0.0, 0, True, bounds, cross_start, cross, pfx, pfy,
                                 touch, parallel)
    return disk


@jit()
def chunks(pairs, row, nchunk):
    """Split N disks into ``nchunk`` contiguous chunks of about equal work, and list the
    cross pairs of each (i in an earlier chunk, j in it), in list order.

    Args:
        pairs: (P, 2) int64 sorted by (i, j); row: (N+1,) first pair of each disk i.

    Returns:
        (bounds (nchunk+1,), cross_start (nchunk+1,), cross (C,) pair indices).
    """
    n = row.shape[0] - 1
    npairs = pairs.shape[0]
    bounds = np.empty(nchunk + 1, np.int64)
    bounds[0] = 0
    bounds[nchunk] = n
    total = 2.0 * npairs + n
    k = 0
    for t in range(1, nchunk):
        target = total * t / nchunk
        while k < n and 2.0 * row[k] + k < target:
            k += 1
        bounds[t] = k
    owner = np.empty(n, np.int64)
    for t in range(nchunk):
        for i in range(bounds[t], bounds[t + 1]):
            owner[i] = t
    cross_start = np.zeros(nchunk + 1, np.int64)
    for p in range(npairs):
        if owner[pairs[p, 0]] != owner[pairs[p, 1]]:
            cross_start[owner[pairs[p, 1]] + 1] += 1
    for t in range(nchunk):
        cross_start[t + 1] += cross_start[t]
    fill = cross_start[:-1].copy()
    cross = np.empty(cross_start[nchunk], np.int64)
    for p in range(npairs):
        t = owner[pairs[p, 1]]
        if owner[pairs[p, 0]] != t:
            cross[fill[t]] = p
            fill[t] += 1
    return bounds, cross_start, cross
