"""The contact law of the native engine: the linear spring-dashpot normal force and the
Coulomb-capped tangential spring of one contact, scalars only, and the per-pair dashpots.

Room: the contact law of one contact, scalars only, as the step loop inlines it. Imports
``native._jit``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import fma, jit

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


@jit()
def pair_dashpots(pairs, mass, law):
    """(P,) normal dashpot [kg/s] of each pair (i, j) of ``pairs`` (P, 2) int64: ``law``'s
    eta_n, or with a restitution coefficient (``law[7]`` > 0) law[7] * sqrt(reduced mass),
    in the rounding of the step loops. With a restitution coefficient the pair loop takes
    them from here (one load per pair instead of two gathers of the masses and a square
    root: 4 % of a step); without one it uses eta_n itself, the value held here then."""
    npairs = pairs.shape[0]
    eta = np.empty(npairs)
    coef = law[7]
    for p in range(npairs):
        if coef > 0.0:
            mi, mj = mass[pairs[p, 0]], mass[pairs[p, 1]]
            eta[p] = coef * math.sqrt(mi * mj / (mi + mj))
        else:
            eta[p] = law[2]
    return eta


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


def overlap_limit(radius) -> float:
    """The pair overlap [m] the step loops flag: MAX_OVERLAP of the smallest radius, a
    bound below MAX_OVERLAP of every pair's smaller radius that costs one comparison per
    pair. A flag is a candidate: the caller checks the exact per-pair limit."""
    return MAX_OVERLAP * float(np.min(radius)) if len(radius) else 0.0
