"""Plain NumPy twins of the numba kernels: slow, obvious, written from the formulas.

Every function here is independent of diskpile's kernels: all-pairs minimum-image search,
vectorised contact law, explicit velocity-Verlet step.
"""

from __future__ import annotations

import numpy as np


def all_pairs(pos, radius, width, height, cutoff_extra):
    """Pairs (i < j) closer than r_i + r_j + cutoff_extra, minimum image; set of tuples."""
    n = len(radius)
    i, j = np.triu_indices(n, 1)
    d = pos[j] - pos[i]
    d[:, 0] -= width * np.round(d[:, 0] / width)
    if height:
        d[:, 1] -= height * np.round(d[:, 1] / height)
    close = np.hypot(d[:, 0], d[:, 1]) < radius[i] + radius[j] + cutoff_extra
    return set(zip(i[close].tolist(), j[close].tolist()))


def forces(pos, vel, omega, radius, mass, xi_pairs, xi_base, width, height, gravity, law,
           dt):
    """Forces, torques and updated springs of all touching pairs, by brute force.

    Args:
        xi_pairs: dict {(i, j): xi} of spring elongations [m] (missing = 0).
        xi_base: (N,) base springs [m].
        gravity: (2,) [m/s^2].
        law: ContactLaw.

    Returns:
        (force (N, 2), torque (N,), new xi dict for touching pairs, fn dict, ft dict,
         new xi_base (N,), fn_base (N,), ft_base (N,)).
    """
    n = len(radius)
    force = mass[:, None] * np.asarray(gravity)[None, :]
    torque = np.zeros(n)
    i, j = np.triu_indices(n, 1)
    d = pos[j] - pos[i]
    d[:, 0] -= width * np.round(d[:, 0] / width)
    if height:
        d[:, 1] -= height * np.round(d[:, 1] / height)
    dist = np.hypot(d[:, 0], d[:, 1])
    touch = dist < radius[i] + radius[j]
    i, j, d, dist = i[touch], j[touch], d[touch], dist[touch]
    nrm = d / dist[:, None]
    tan = np.stack([-nrm[:, 1], nrm[:, 0]], axis=1)
    w = omega[i] * radius[i] + omega[j] * radius[j]
    g = vel[i] - vel[j] + w[:, None] * tan
    vn = np.sum(g * nrm, axis=1)
    vt = np.sum(g * tan, axis=1)
    meff = mass[i] * mass[j] / (mass[i] + mass[j])
    eta = 2 * law.damping_ratio_n * np.sqrt(law.kn * meff) if law.damping_ratio_n > 0 \
        else np.full(len(i), law.eta_n)
    fn, ft, xnew = _law(radius[i] + radius[j] - dist, vn, vt,
                        np.array([xi_pairs.get((a, b), 0.0) for a, b in zip(i, j)]),
                        eta, law.kn, law.kt, law.eta_t, law.mu, dt)
    fi = -fn[:, None] * nrm + ft[:, None] * tan
    np.add.at(force, i, fi)
    np.add.at(force, j, -fi)
    np.add.at(torque, i, radius[i] * ft)
    np.add.at(torque, j, radius[j] * ft)
    keys = list(zip(i.tolist(), j.tolist()))
    xi_b = np.zeros(n)
    fn_b = np.zeros(n)
    ft_b = np.zeros(n)
    if not height:
        b = radius - pos[:, 1] > 0
        eta_b = 2 * law.damping_ratio_n * np.sqrt(law.kn * mass[b]) \
            if law.damping_ratio_n > 0 else np.full(b.sum(), law.eta_n)
        fnb, ftb, xb = _law(radius[b] - pos[b, 1], -vel[b, 1], vel[b, 0] + omega[b] * radius[b],
                            xi_base[b], eta_b, law.kn, law.kt, law.eta_t, law.mu_base, dt)
        force[b, 0] += ftb
        force[b, 1] += fnb
        torque[b] += radius[b] * ftb
        xi_b[b], fn_b[b], ft_b[b] = xb, fnb, ftb
    return (force, torque, dict(zip(keys, xnew)), dict(zip(keys, fn)), dict(zip(keys, ft)),
            xi_b, fn_b, ft_b)


def _law(delta, vn, vt, xi, eta_n, kn, kt, eta_t, mu, dt):
    fn = np.maximum(kn * delta + eta_n * vn, 0.0)
    xnew = xi + vt * dt
    ft = -kt * xnew - eta_t * vt
    slide = np.abs(ft) > mu * fn
    ft = np.where(slide, np.sign(ft) * mu * fn, ft)
    xnew = np.where(slide, -(ft + eta_t * vt) / kt, xnew)
    return fn, ft, xnew


def release_positions(radii, floor, width, band, rng, max_tries=10_000):
    """diskpile.deposit.release_positions tested against every placed disk (its O(k^2)
    form before the cell test): the same draws, the same positions."""
    out = np.empty((len(radii), 2))
    for k, r in enumerate(radii):
        for _ in range(max_tries):
            x = rng.uniform(0.0, width)
            y = rng.uniform(floor + r, floor + band - r)
            dx = out[:k, 0] - x
            dx -= width * np.round(dx / width)
            if not np.any(dx**2 + (out[:k, 1] - y)**2 < (radii[:k] + r)**2):
                break
        else:
            raise RuntimeError("no room")
        out[k] = x, y
    return out
