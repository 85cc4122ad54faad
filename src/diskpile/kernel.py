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


def _pairs_to_arrays(pos, vel, omega, radius, mass, pairs, shift, width, height, law, dt,
                     xi, fn, ft, pfx, pfy, over):
    """Multithreaded path, step 1 (pairs independent): each pair's force on its i into
    (pfx, pfy); ``over[p]`` True when the overlap exceeds MAX_OVERLAP of the smaller
    radius. ft[p] is the tangential force (each disk's torque is its radius times it)."""
    kn, kt, eta_c, eta_t, mu, coef = law[0], law[1], law[2], law[3], law[4], law[7]
    for p in prange(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        dx = pos[j, 0] + shift[p, 0] * width - pos[i, 0]
        dy = pos[j, 1] + shift[p, 1] * height - pos[i, 1]
        rs = radius[i] + radius[j]
        d2 = dx * dx + dy * dy
        if d2 < rs * rs:
            pfx[p], pfy[p], fn[p], ft[p], xi[p], delta = pair_contact(
                dx, dy, d2, rs, vel[i, 0] - vel[j, 0], vel[i, 1] - vel[j, 1],
                omega[i] * radius[i] + omega[j] * radius[j], mass[i], mass[j], xi[p], kn, kt,
                eta_c, eta_t, mu, coef, dt)
            over[p] = delta > MAX_OVERLAP * min(radius[i], radius[j])
        else:
            xi[p] = fn[p] = ft[p] = pfx[p] = pfy[p] = 0.0
            over[p] = False


@jit(parallel=True)
def _gather(radius, mass, force, torque, start, entries, pfx, pfy, ft, over, gravity,
            flags):
    """Multithreaded path, step 2 (disks independent): gravity plus each disk's pairs in
    list order through the CSR index; ``flags[i]`` marks an i-side pair over the limit."""
    for i in prange(radius.shape[0]):
        fx = mass[i] * gravity[0]
        fy = mass[i] * gravity[1]
        tq = 0.0
        bad = False
        for q in range(start[i], start[i + 1]):
            e = entries[q]
            if e >= 0:
                fx += pfx[e]
                fy += pfy[e]
                tq += radius[i] * ft[e]
                bad |= over[e]
            else:
                fx -= pfx[-e - 1]
                fy -= pfy[-e - 1]
                tq += radius[i] * ft[-e - 1]
        force[i, 0] = fx
        force[i, 1] = fy
        torque[i] = tq
        flags[i] = bad


@jit()
def _scatter(pos, vel, omega, radius, mass, force, torque, pairs, row, shift, width, height,
             law, dt, xi, fn, ft, gravity, flags):
    """Serial path: gravity, then the pairs of each disk i (rows of the (i, j)-sorted list,
    ``row[i]:row[i+1]``) summed into registers and scattered onto their j. Disk k then
    sums gravity, its pairs with smaller i, then its own pairs: the list order of
    :func:`_gather`. ``flags`` as there."""
    kn, kt, eta_c, eta_t, mu, coef = law[0], law[1], law[2], law[3], law[4], law[7]
    for i in range(pos.shape[0]):
        force[i, 0] = mass[i] * gravity[0]
        force[i, 1] = mass[i] * gravity[1]
        torque[i] = 0.0
        flags[i] = False
    for i in range(pos.shape[0]):
        if row[i] == row[i + 1]:
            continue
        xi_, yi, ri, mi = pos[i, 0], pos[i, 1], radius[i], mass[i]
        vxi, vyi, wri = vel[i, 0], vel[i, 1], omega[i] * radius[i]
        fxi, fyi, tqi = force[i, 0], force[i, 1], torque[i]
        bad = False
        for p in range(row[i], row[i + 1]):
            j = pairs[p, 1]
            dx = pos[j, 0] + shift[p, 0] * width - xi_
            dy = pos[j, 1] + shift[p, 1] * height - yi
            rs = ri + radius[j]
            d2 = dx * dx + dy * dy
            if not d2 < rs * rs:
                xi[p] = fn[p] = ft[p] = 0.0
                continue
            fx, fy, fn[p], f_t, xi[p], delta = pair_contact(
                dx, dy, d2, rs, vxi - vel[j, 0], vyi - vel[j, 1], wri + omega[j] * radius[j],
                mi, mass[j], xi[p], kn, kt, eta_c, eta_t, mu, coef, dt)
            ft[p] = f_t
            fxi += fx
            fyi += fy
            tqi += ri * f_t
            force[j, 0] -= fx
            force[j, 1] -= fy
            torque[j] += radius[j] * f_t
            bad |= delta > MAX_OVERLAP * min(ri, radius[j])
        force[i, 0] = fxi
        force[i, 1] = fyi
        torque[i] = tqi
        flags[i] = bad


def _base_kick(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force, torque, height,
               law, dt, xi_base, fn_base, ft_base, flags):
    """Both paths, last step (disks independent): the base contact (when ``height == 0``)
    added to each disk's force, then the closing half kick. ``flags[i]`` is raised for a
    base overlap over the limit or a non-finite velocity."""
    kn, kt, eta_c, eta_t, mu, coef = law[0], law[1], law[2], law[3], law[5], law[7]
    half_dt = 0.5 * dt
    for i in prange(pos.shape[0]):
        delta = radius[i] - pos[i, 1]
        if height == 0.0 and delta > 0.0:
            eta_n = coef * math.sqrt(mass[i]) if coef > 0.0 else eta_c
            fn, ft, xi_base[i] = contact_law(delta, -vel[i, 1],
                                             vel[i, 0] + omega[i] * radius[i], xi_base[i],
                                             eta_n, kn, kt, eta_t, mu, dt)
            fn_base[i] = fn
            ft_base[i] = ft
            force[i, 0] += ft
            force[i, 1] += fn
            torque[i] += radius[i] * ft
            if delta > MAX_OVERLAP * radius[i]:
                flags[i] = True
        else:
            xi_base[i] = fn_base[i] = ft_base[i] = 0.0
        vel[i, 0] += half_dt * inv_mass[i] * force[i, 0]
        vel[i, 1] += half_dt * inv_mass[i] * force[i, 1]
        omega[i] += half_dt * inv_inertia[i] * torque[i]
        if not abs(vel[i, 0]) + abs(vel[i, 1]) + abs(omega[i]) < np.inf:
            flags[i] = True


def _kick_drift(pos, vel, theta, omega, force, torque, inv_mass, inv_inertia, ref_pos, dt,
                half_skin, moved):
    """Half kick and drift of every disk; ``moved[i]`` is True when disk i is now more than
    half the skin away from its position at the last neighbour build."""
    h2 = half_skin * half_skin
    half_dt = 0.5 * dt
    for i in prange(pos.shape[0]):
        vel[i, 0] += half_dt * inv_mass[i] * force[i, 0]
        vel[i, 1] += half_dt * inv_mass[i] * force[i, 1]
        omega[i] += half_dt * inv_inertia[i] * torque[i]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        theta[i] += dt * omega[i]
        ex = pos[i, 0] - ref_pos[i, 0]
        ey = pos[i, 1] - ref_pos[i, 1]
        moved[i] = ex * ex + ey * ey > h2


# Loops over independent items are written once and compiled twice: serially (prange then
# runs as range) and multithreaded.
pairs_to_arrays = jit(parallel=True)(_pairs_to_arrays)
base_kick, base_kick_par = jit()(_base_kick), jit(parallel=True)(_base_kick)
kick_drift, kick_drift_par = jit()(_kick_drift), jit(parallel=True)(_kick_drift)


@jit()
def _first_true(flags):
    """Index of the first True in a boolean array, or -1."""
    for i in range(flags.shape[0]):
        if flags[i]:
            return i
    return -1


@jit()
def compute_forces(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force, torque,
                   pairs, row, shift, xi, fn, ft, xi_base, fn_base, ft_base, width, height,
                   gravity, law, dt, start, entries, scratch, flags, parallel):
    """Total forces and torques at the current positions, then the closing half kick of
    dt/2. With ``dt = 0`` it only evaluates the forces (springs and velocities unchanged).

    Args:
        inv_mass, inv_inertia: (N,) 1/m [1/kg] and 1/I [1/(kg m^2)].
        row: (N+1,) first pair of each disk i in the (i, j)-sorted list.
        start, entries: the CSR pair index of :func:`diskpile.neighbors.disk_pair_index`.
        scratch: (2, P) float64 work array; flags: (N,) bool, and (P,) bool in ``over``.
        parallel: use the multithreaded loops.

    Returns:
        The first flagged disk (overlap over the limit or non-finite velocity), or -1.
    """
    if parallel:
        over = np.empty(pairs.shape[0], np.bool_)
        pairs_to_arrays(pos, vel, omega, radius, mass, pairs, shift, width, height, law, dt,
                        xi, fn, ft, scratch[0], scratch[1], over)
        _gather(radius, mass, force, torque, start, entries, scratch[0], scratch[1], ft,
                over, gravity, flags)
        base_kick_par(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force, torque,
                      height, law, dt, xi_base, fn_base, ft_base, flags)
    else:
        _scatter(pos, vel, omega, radius, mass, force, torque, pairs, row, shift, width,
                 height, law, dt, xi, fn, ft, gravity, flags)
        base_kick(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force, torque, height,
                  law, dt, xi_base, fn_base, ft_base, flags)
    return _first_true(flags)


@jit()
def advance(pos, vel, theta, omega, force, torque, radius, mass, inv_mass, inv_inertia, pairs,
            row, shift, xi, fn, ft, xi_base, fn_base, ft_base, ref_pos, width, height, gravity,
            law, dt, half_skin, nsteps, forces_pending, start, entries, scratch, parallel):
    """Take up to ``nsteps`` velocity-Verlet steps.

    Args:
        forces_pending: True when the last call returned REBUILD after its drift, so the
            step must be finished (forces + closing kick) before new steps start.
        inv_mass, inv_inertia, row, start, entries, scratch, parallel: as for
            :func:`compute_forces`.

    Returns:
        (steps completed, status OK/REBUILD/BAD, the flagged disk for BAD or -1). On
        REBUILD the count excludes the step whose drift is done and whose forces are
        pending.
    """
    flags = np.zeros(pos.shape[0], np.bool_)
    done = 0
    while True:
        if forces_pending:
            bad = compute_forces(pos, vel, omega, radius, mass, inv_mass, inv_inertia, force,
                                 torque, pairs, row, shift, xi, fn, ft, xi_base, fn_base,
                                 ft_base, width, height, gravity, law, dt, start, entries,
                                 scratch, flags, parallel)
            done += 1
            if bad >= 0:
                return done, BAD, bad
        if done >= nsteps:
            return done, OK, -1
        forces_pending = True
        if parallel:
            kick_drift_par(pos, vel, theta, omega, force, torque, inv_mass, inv_inertia,
                           ref_pos, dt, half_skin, flags)
        else:
            kick_drift(pos, vel, theta, omega, force, torque, inv_mass, inv_inertia, ref_pos,
                       dt, half_skin, flags)
        if _first_true(flags) >= 0:
            return done, REBUILD, -1
