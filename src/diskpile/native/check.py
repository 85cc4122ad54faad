"""The protocol's check of a running pile, compiled: the whole-pile diagnostics and the rest
criteria in one pass over the engine's own arrays.

A protocol checks its pile every ``relax.check_every`` steps. Done in NumPy over a State
(:func:`diskpile.diagnostics.diagnostics` and :func:`diskpile.relax.rest_criteria`, the
twins this kernel is tested against) a check of 10^5 disks took 33-36 ms against ~100 ms
for its 49 steps, and of the paper's 495 disks 0.44 ms against 1 ms: some forty array
passes and temporaries. :func:`pile_sums` makes one pass over the listed pairs and one
over the disks: 3.1 ms and 0.03 ms. Its sums run in list and disk order, NumPy's pairwise,
so the two agree to rounding (the tests: 1e-12 relative), not to the bit, and it takes
lengths as square roots of sums of squares (NumPy's ``hypot`` guards against overflow at
4x the cost); the counts agree exactly.

Room: the per-check reductions over the engine's arrays, beside the step loops. Imports
``native._jit``, ``native.layout``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .layout import FX, FY, R, VX, VY, W, X, Y

#: the entries of :func:`pile_sums`' output, in order
FIELDS = ("kinetic", "elastic", "potential", "max_speed", "unbalanced", "contacts",
          "base_contacts", "sliding", "unbalanced_carrying", "max_speed_carrying",
          "kinetic_per_disk", "rattlers", "rattler_max_speed", "force_contacts", "fast",
          "carrying")


@jit()
def _touching(delta, xi, fn, ft, mu, sliding):
    """A touching contact's share of the sums: (delta^2 [m^2], xi^2 [m^2], 1 if it is at
    the Coulomb limit, else 0)."""
    return delta * delta, xi * xi, 1 if fn > 0.0 and abs(ft) >= sliding * (mu * fn) else 0


@jit()
def pile_sums(kin, acc, image, mass, inertia, pairs, shift, xi, fn, ft, xi_base, fn_base,
              ft_base, width, height, origin, law, gvec, sliding, rattler_contacts,
              fast_speed):
    """The diagnostics and rest criteria of the engine's pile, shape (len(FIELDS),).

    Args:
        kin, acc: the engine's disk records (N, KIN_FIELDS) and (N, ACC_FIELDS)
            (:mod:`~diskpile.native.layout`): positions folded into the box [m] (in the
            engine's frame: ``origin`` (2,) is the box's lower left corner), velocities
            [m/s], spins [rad/s], radii [m]; net forces [N] of the last step.
        image: (N, 2) int64 periods crossed; mass [kg], inertia [kg m^2]: (N,).
        pairs, shift: (P, 2) int64 listed pairs and their image shifts.
        xi, fn, ft: (P,) the pairs' springs [m] and forces [N]; xi_base, fn_base, ft_base:
            (N,) the base's.
        width: x period [m]; height: y period [m], or 0 with a base at y = 0.
        law: (8,) :meth:`~diskpile.law.ContactLaw.as_array`; gvec: (2,) gravity [m/s^2].
        sliding: the Coulomb-limit fraction (:data:`diskpile.contacts.SLIDING`) [-].
        rattler_contacts: force-carrying contacts below which a disk is a rattler.
        fast_speed: the rest rule's ``max_speed`` [m/s] (counted in ``fast``).

    Returns:
        (16,) float64 in the order of :data:`FIELDS`: kinetic, elastic and potential
        energy [J] and the largest speed [m/s] of all disks, the unbalanced ratio over all
        disks [-], touching contacts (base included), of which base, and of which at the
        Coulomb limit; over the force-carrying disks: the unbalanced ratio, the largest
        speed, the mean kinetic energy [J] (NaN without such disks or contacts); the
        rattlers and their largest speed (0 without), the force-carrying contacts (fn > 0,
        base included), the carrying disks at or above ``fast_speed``, and the carrying
        disks.
    """
    n = kin.shape[0]
    kn, kt, mu, mu_base = law[0], law[1], law[4], law[5]
    base = height <= 0.0
    k = np.zeros(n, np.int64)               # force-carrying contacts per disk
    d2 = xi2 = fsum = 0.0
    touch = nbase = slide = nforce = 0
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        dx = kin[j, X] + shift[p, 0] * width - kin[i, X]
        dy = kin[j, Y] + shift[p, 1] * height - kin[i, Y]
        delta = kin[i, R] + kin[j, R] - math.sqrt(dx * dx + dy * dy)
        if delta > 0.0:
            touch += 1
            a2, b2, c = _touching(delta, xi[p], fn[p], ft[p], mu, sliding)
            d2, xi2, slide = d2 + a2, xi2 + b2, slide + c
        if fn[p] > 0.0:
            k[i] += 1
            k[j] += 1
            fsum += math.sqrt(fn[p] * fn[p] + ft[p] * ft[p])
            nforce += 1
    trans = rot = pot = smax = net_all = 0.0
    net_c = kin_c = smax_c = smax_r = 0.0
    carrying = rattlers = fast = 0
    for a in range(n):
        if base:
            db = kin[a, R] - kin[a, Y]
            if db > 0.0:
                nbase += 1
                a2, b2, c = _touching(db, xi_base[a], fn_base[a], ft_base[a], mu_base, sliding)
                d2, xi2, slide = d2 + a2, xi2 + b2, slide + c
            pot -= mass[a] * ((kin[a, X] - origin[0] + image[a, 0] * width) * gvec[0]
                              + kin[a, Y] * gvec[1])
        if fn_base[a] > 0.0:
            k[a] += 1
            fsum += math.sqrt(fn_base[a] * fn_base[a] + ft_base[a] * ft_base[a])
            nforce += 1
        vx, vy, w = kin[a, VX], kin[a, VY], kin[a, W]
        trans += mass[a] * (vx * vx + vy * vy)
        rot += inertia[a] * w * w
        speed = math.sqrt(vx * vx + vy * vy)
        smax = max(smax, speed)
        net = math.sqrt(acc[a, FX] * acc[a, FX] + acc[a, FY] * acc[a, FY])
        net_all += net
        if k[a] < rattler_contacts:
            rattlers += 1
            smax_r = max(smax_r, speed)
        else:
            carrying += 1
            net_c += net
            smax_c = max(smax_c, speed)
            kin_c += 0.5 * (mass[a] * speed * speed + inertia[a] * w * w)
            if speed >= fast_speed:
                fast += 1
    out = np.full(16, np.nan)
    out[0] = 0.5 * (trans + rot)
    out[1] = 0.5 * (kn * d2 + kt * xi2)
    out[2] = pot
    out[3] = smax
    fmean = fsum / nforce if nforce else 0.0
    if n and fmean > 0.0:
        out[4] = net_all / n / fmean
    out[5], out[6], out[7] = touch + nbase, nbase, slide
    if carrying and nforce:
        out[9], out[10] = smax_c, kin_c / carrying
        if fmean > 0.0:
            out[8] = net_c / carrying / fmean
    out[11], out[12], out[13] = rattlers, smax_r, nforce
    out[14], out[15] = fast, carrying
    return out
