"""numba kernels: the per-contact law, the force loops and velocity-Verlet stepping.

Run loop of :func:`advance` (and of its multithreaded twin :func:`advance_parallel`)::

    for step in range(nsteps):
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick
        x += dt * v ; theta += dt * omega               # drift
        if some disk moved > skin/2 since the last build: return REBUILD (forces pending)
        F = m g + sum of contact forces ; tau = sum of r * ft       # forces at x(t+dt)
        v += dt/2 * F/m ; omega += dt/2 * tau/I          # half kick

The dashpots and the tangential-spring increment use the half-step velocities, so the
spring elongation grows by exactly the relative tangential displacement of the drift.
Both variants sum every disk's forces in the same order (gravity, then its pairs in list
order, then the base), so they give bit-identical trajectories for any thread count.

Parameter vector ``law`` (from :meth:`diskpile.law.ContactLaw.as_array`):
``kn, kt, eta_n, eta_t, mu, mu_base, zeta_n, 2*zeta_n*sqrt(kn)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

#: status codes returned by the step loops
OK, REBUILD, OVERLAP, NONFINITE = 0, 1, 2, 3
#: an overlap above this fraction of the smaller radius stops the run
MAX_OVERLAP = 0.05


@njit(cache=True, inline="always")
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
        (fn [N] >= 0, ft [N] on the first body along t, new xi [m], sliding flag).
    """
    fn = kn * delta + eta_n * vn
    if fn < 0.0:
        fn = 0.0
    xi_new = xi + vt * dt
    ft = -kt * xi_new - eta_t * vt
    cap = mu * fn
    sliding = False
    if abs(ft) > cap:
        ft = math.copysign(cap, ft)
        xi_new = -(ft + eta_t * vt) / kt
        sliding = True
    return fn, ft, xi_new, sliding


@njit(cache=True, inline="always")
def pair_eta(law, mi, mj):
    """Normal dashpot [kg/s] of a pair: constant, or 2 zeta sqrt(kn m_eff)."""
    if law[7] > 0.0:
        return law[7] * math.sqrt(mi * mj / (mi + mj))
    return law[2]


@njit(cache=True, inline="always")
def pair_force(p, pos, vel, omega, radius, mass, pairs, shift, width, height, law, dt,
               xi, fn_out, ft_out):
    """Force on disk i of listed pair p; updates xi[p], fn_out[p], ft_out[p].

    Returns:
        (fx, fy, ft, overlap ratio delta / min(r_i, r_j); fx = fy = ft = 0 when apart).
    """
    i = pairs[p, 0]
    j = pairs[p, 1]
    dx = pos[j, 0] + shift[p, 0] * width - pos[i, 0]
    dy = pos[j, 1] + shift[p, 1] * height - pos[i, 1]
    rs = radius[i] + radius[j]
    d2 = dx * dx + dy * dy
    if not d2 < rs * rs:
        xi[p] = 0.0
        fn_out[p] = 0.0
        ft_out[p] = 0.0
        return 0.0, 0.0, 0.0, 0.0
    d = math.sqrt(d2)
    nx = dx / d
    ny = dy / d
    w = omega[i] * radius[i] + omega[j] * radius[j]
    gx = vel[i, 0] - vel[j, 0] - w * ny
    gy = vel[i, 1] - vel[j, 1] + w * nx
    vn = gx * nx + gy * ny
    vt = -gx * ny + gy * nx
    fn, ft, xnew, _ = contact_law(rs - d, vn, vt, xi[p], pair_eta(law, mass[i], mass[j]),
                                  law[0], law[1], law[3], law[4], dt)
    xi[p] = xnew
    fn_out[p] = fn
    ft_out[p] = ft
    return -fn * nx - ft * ny, -fn * ny + ft * nx, ft, (rs - d) / min(radius[i], radius[j])


@njit(cache=True, inline="always")
def base_force(i, pos, vel, omega, radius, mass, law, dt, xi_base, fn_base, ft_base):
    """Force of the base (y = 0) on disk i; updates its spring and force records.

    Returns:
        (fx, fy, ft, overlap ratio delta / r).
    """
    delta = radius[i] - pos[i, 1]
    if not delta > 0.0:
        xi_base[i] = 0.0
        fn_base[i] = 0.0
        ft_base[i] = 0.0
        return 0.0, 0.0, 0.0, 0.0
    vt = vel[i, 0] + omega[i] * radius[i]
    eta = law[7] * math.sqrt(mass[i]) if law[7] > 0.0 else law[2]
    fn, ft, xnew, _ = contact_law(delta, -vel[i, 1], vt, xi_base[i], eta, law[0], law[1],
                                  law[3], law[5], dt)
    xi_base[i] = xnew
    fn_base[i] = fn
    ft_base[i] = ft
    return ft, fn, ft, delta / radius[i]


@njit(cache=True)
def _kick_drift(pos, vel, theta, omega, force, torque, mass, inertia, ref_pos, dt, half_skin):
    """Half kick and drift of every disk; True when one moved beyond half the skin."""
    rebuild = False
    h2 = half_skin * half_skin
    for i in range(pos.shape[0]):
        hm = 0.5 * dt / mass[i]
        vel[i, 0] += hm * force[i, 0]
        vel[i, 1] += hm * force[i, 1]
        omega[i] += 0.5 * dt * torque[i] / inertia[i]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        theta[i] += dt * omega[i]
        ex = pos[i, 0] - ref_pos[i, 0]
        ey = pos[i, 1] - ref_pos[i, 1]
        if ex * ex + ey * ey > h2:
            rebuild = True
    return rebuild


@njit(cache=True)
def _kick(vel, omega, force, torque, mass, inertia, dt):
    """Closing half kick; returns the first disk with a non-finite velocity, or -1."""
    bad = -1
    for i in range(vel.shape[0]):
        hm = 0.5 * dt / mass[i]
        vel[i, 0] += hm * force[i, 0]
        vel[i, 1] += hm * force[i, 1]
        omega[i] += 0.5 * dt * torque[i] / inertia[i]
        if bad < 0 and not (abs(vel[i, 0]) + abs(vel[i, 1]) + abs(omega[i]) < np.inf):
            bad = i
    return bad


@njit(cache=True)
def compute_forces(pos, vel, omega, radius, mass, force, torque, pairs, shift, xi,
                   fn, ft, xi_base, fn_base, ft_base, width, height, gravity, law, dt):
    """Total forces and torques at the current positions (serial scatter over pairs).

    Returns:
        (worst overlap ratio, index of the disk where it occurs).
    """
    n = pos.shape[0]
    for i in range(n):
        force[i, 0] = mass[i] * gravity[0]
        force[i, 1] = mass[i] * gravity[1]
        torque[i] = 0.0
    worst = 0.0
    worst_i = -1
    for p in range(pairs.shape[0]):
        fx, fy, f_t, ratio = pair_force(p, pos, vel, omega, radius, mass, pairs, shift,
                                        width, height, law, dt, xi, fn, ft)
        if ratio > 0.0:
            i = pairs[p, 0]
            j = pairs[p, 1]
            force[i, 0] += fx
            force[i, 1] += fy
            force[j, 0] -= fx
            force[j, 1] -= fy
            torque[i] += radius[i] * f_t
            torque[j] += radius[j] * f_t
            if ratio > worst:
                worst = ratio
                worst_i = i
    if height == 0.0:
        for i in range(n):
            fx, fy, f_t, ratio = base_force(i, pos, vel, omega, radius, mass, law, dt,
                                            xi_base, fn_base, ft_base)
            if ratio > 0.0:
                force[i, 0] += fx
                force[i, 1] += fy
                torque[i] += radius[i] * f_t
                if ratio > worst:
                    worst = ratio
                    worst_i = i
    return worst, worst_i


@njit(cache=True, parallel=True)
def compute_forces_parallel(pos, vel, omega, radius, mass, force, torque, pairs, shift, xi,
                            fn, ft, xi_base, fn_base, ft_base, width, height, gravity, law,
                            dt, start, entries, pfx, pfy, pft, pratio):
    """Twin of :func:`compute_forces`: pairs in parallel, then a race-free gather per disk
    over the CSR index (``start``, ``entries``) in the same summation order."""
    n = pos.shape[0]
    for p in prange(pairs.shape[0]):
        fx, fy, f_t, ratio = pair_force(p, pos, vel, omega, radius, mass, pairs, shift,
                                        width, height, law, dt, xi, fn, ft)
        pfx[p] = fx
        pfy[p] = fy
        pft[p] = f_t
        pratio[p] = ratio
    worst_disk = np.zeros(n)
    for i in prange(n):
        fxi = mass[i] * gravity[0]
        fyi = mass[i] * gravity[1]
        ti = 0.0
        wi = 0.0
        for q in range(start[i], start[i + 1]):
            e = entries[q]
            if e >= 0:
                if pratio[e] > 0.0:
                    fxi += pfx[e]
                    fyi += pfy[e]
                    ti += radius[i] * pft[e]
                    wi = max(wi, pratio[e])
            else:
                p = -e - 1
                if pratio[p] > 0.0:
                    fxi -= pfx[p]
                    fyi -= pfy[p]
                    ti += radius[i] * pft[p]
        if height == 0.0:
            bx, by, bt, ratio = base_force(i, pos, vel, omega, radius, mass, law, dt,
                                           xi_base, fn_base, ft_base)
            if ratio > 0.0:
                fxi += bx
                fyi += by
                ti += radius[i] * bt
                wi = max(wi, ratio)
        force[i, 0] = fxi
        force[i, 1] = fyi
        torque[i] = ti
        worst_disk[i] = wi
    worst_i = -1
    worst = 0.0
    for i in range(n):
        if worst_disk[i] > worst:
            worst = worst_disk[i]
            worst_i = i
    return worst, worst_i


@njit(cache=True)
def advance(pos, vel, theta, omega, force, torque, radius, mass, inertia, pairs, shift, xi,
            fn, ft, xi_base, fn_base, ft_base, ref_pos, width, height, gravity, law, dt,
            half_skin, nsteps, forces_pending):
    """Take up to ``nsteps`` velocity-Verlet steps (serial).

    Args:
        forces_pending: True when the last call returned REBUILD after its drift, so the
            step must be finished (forces + closing kick) before new steps start.

    Returns:
        (steps completed, status, disk index for OVERLAP/NONFINITE, worst overlap ratio).
        On REBUILD the returned count excludes the step whose drift is done and whose
        forces are pending.
    """
    done = 0
    while True:
        if forces_pending:
            worst, wi = compute_forces(pos, vel, omega, radius, mass, force, torque, pairs,
                                       shift, xi, fn, ft, xi_base, fn_base, ft_base, width,
                                       height, gravity, law, dt)
            bad = _kick(vel, omega, force, torque, mass, inertia, dt)
            done += 1
            if bad >= 0:
                return done, NONFINITE, bad, worst
            if worst > MAX_OVERLAP:
                return done, OVERLAP, wi, worst
        if done >= nsteps:
            return done, OK, -1, 0.0
        forces_pending = True
        if _kick_drift(pos, vel, theta, omega, force, torque, mass, inertia, ref_pos, dt,
                       half_skin):
            return done, REBUILD, -1, 0.0


@njit(cache=True)
def _first_true(flags):
    """Index of the first True in a boolean array, or -1 (a plain loop: parfors would turn
    ``any``/``argmax`` on booleans into a reduction numba cannot lower)."""
    for i in range(flags.shape[0]):
        if flags[i]:
            return i
    return -1


@njit(cache=True, parallel=True)
def _kick_drift_parallel(pos, vel, theta, omega, force, torque, mass, inertia, ref_pos, dt,
                         half_skin):
    """Parallel twin of :func:`_kick_drift`."""
    n = pos.shape[0]
    moved = np.zeros(n, np.bool_)
    h2 = half_skin * half_skin
    for i in prange(n):
        hm = 0.5 * dt / mass[i]
        vel[i, 0] += hm * force[i, 0]
        vel[i, 1] += hm * force[i, 1]
        omega[i] += 0.5 * dt * torque[i] / inertia[i]
        pos[i, 0] += dt * vel[i, 0]
        pos[i, 1] += dt * vel[i, 1]
        theta[i] += dt * omega[i]
        ex = pos[i, 0] - ref_pos[i, 0]
        ey = pos[i, 1] - ref_pos[i, 1]
        moved[i] = ex * ex + ey * ey > h2
    return _first_true(moved) >= 0


@njit(cache=True, parallel=True)
def _kick_parallel(vel, omega, force, torque, mass, inertia, dt):
    """Parallel twin of :func:`_kick`."""
    n = vel.shape[0]
    bad = np.zeros(n, np.bool_)
    for i in prange(n):
        hm = 0.5 * dt / mass[i]
        vel[i, 0] += hm * force[i, 0]
        vel[i, 1] += hm * force[i, 1]
        omega[i] += 0.5 * dt * torque[i] / inertia[i]
        bad[i] = not (abs(vel[i, 0]) + abs(vel[i, 1]) + abs(omega[i]) < np.inf)
    return _first_true(bad)


@njit(cache=True)
def advance_parallel(pos, vel, theta, omega, force, torque, radius, mass, inertia, pairs,
                     shift, xi, fn, ft, xi_base, fn_base, ft_base, ref_pos, width, height,
                     gravity, law, dt, half_skin, nsteps, forces_pending, start, entries,
                     pfx, pfy, pft, pratio):
    """Multithreaded twin of :func:`advance` (same arguments plus the CSR pair index and
    per-pair scratch arrays of length P); bit-identical results."""
    done = 0
    while True:
        if forces_pending:
            worst, wi = compute_forces_parallel(pos, vel, omega, radius, mass, force, torque,
                                                pairs, shift, xi, fn, ft, xi_base, fn_base,
                                                ft_base, width, height, gravity, law, dt,
                                                start, entries, pfx, pfy, pft, pratio)
            bad = _kick_parallel(vel, omega, force, torque, mass, inertia, dt)
            done += 1
            if bad >= 0:
                return done, NONFINITE, bad, worst
            if worst > MAX_OVERLAP:
                return done, OVERLAP, wi, worst
        if done >= nsteps:
            return done, OK, -1, 0.0
        forces_pending = True
        if _kick_drift_parallel(pos, vel, theta, omega, force, torque, mass, inertia,
                                ref_pos, dt, half_skin):
            return done, REBUILD, -1, 0.0
