"""The data layout of the native engine: the packed per-disk records and the per-pair
arrays the step loops run on, built from a State's arrays.

Room: the packed per-disk records and per-pair arrays the step loop runs on. Imports
``native._jit``, ``native.contact``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._jit import jit
from .contact import pair_dashpots


#: columns of the kinematics record ``kin`` (N, 8): position, velocity, angular velocity,
#: radius, and the half-kick factors (dt/2)/m, (dt/2)/I; and of the accumulator record
#: ``acc`` (N, 4): force, torque and angle, what each step writes. A disk's kinematics sit
#: in one 64-byte row, so the pair loop gathers a neighbour from one cache line (measured
#: 1.26x on the whole step against separate (N, 2)/(N,) arrays), and a kick or drift
#: touches two rows. The angle sits with the accumulators, not the kinematics, because
#: nothing but the disk's own drift reads it: in ``kin`` it would take a ninth column
#: out of the cache line the pair loop gathers.
X, Y, VX, VY, W, R, KM, KI = range(8)
FX, FY, TQ, TH = range(4)
KIN_FIELDS, ACC_FIELDS = 8, 4


class PairState(NamedTuple):
    """The per-pair arrays of a neighbour list, each (P,) and its own allocation (the step
    loops are compiled with numba's ``noalias`` flag, :func:`diskpile.native._jit.jit`).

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
    d = np.zeros((len(radius), KIN_FIELDS))
    d[:, X:Y + 1] = pos
    d[:, VX:VY + 1] = vel
    d[:, W] = omega
    d[:, R] = radius
    d[:, KM], d[:, KI] = kick_factors(dt, mass, inertia)
    return d


class PairIndex(NamedTuple):
    """A neighbour list as the step loops take it (see :func:`index`).

    Attributes:
        pair_i, pair_j: (P,) uint32 disks of each pair, i < j, sorted by (i, j).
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

    pair_i: np.ndarray
    pair_j: np.ndarray
    row: np.ndarray
    trow: np.ndarray
    tcol: np.ndarray
    bounds: np.ndarray
    rad_i: np.ndarray
    rad_j: np.ndarray
    eta_p: np.ndarray


def pair_state(xi, shift, width, height, fn=0.0, ft=0.0) -> PairState:
    """The :class:`PairState` of a list with springs ``xi`` (P,) [m] and periodic images
    ``shift`` (P, 2) int in a box of periods ``width``, ``height`` [m] (height 0: not
    periodic); forces ``fn``, ``ft`` (P,) [N], or one value for all, default zero."""
    prs = PairState(*_pair_arrays(np.asarray(xi, dtype=np.float64),
                                  np.asarray(shift, dtype=np.int64).reshape(-1, 2),
                                  float(width), float(height)))
    prs.fn[:] = fn
    prs.ft[:] = ft
    return prs


@jit()
def _pair_arrays(xi, shift, width, height):
    """The fields of :func:`pair_state`'s PairState with zero forces, each a new array,
    in one compiled call (NumPy's copies took ~60 us of a 495-disk list's rebuild)."""
    npairs = xi.shape[0]
    sx = np.empty(npairs)
    sy = np.empty(npairs)
    for p in range(npairs):
        sx[p] = shift[p, 0] * width
        sy[p] = shift[p, 1] * height
    return (xi.copy(), np.zeros(npairs), np.zeros(npairs), sx, sy, np.zeros(npairs),
            np.zeros(npairs), np.zeros(npairs, np.int8))


def index(pairs, radius, mass, law, nchunk) -> PairIndex:
    """The :class:`PairIndex` of an (i, j)-sorted list.

    Args:
        pairs: (P, 2) int, i < j, sorted by (i, j); radius, mass: (N,) disk radii [m]
            and masses [kg]; law: (8,) the contact law's parameter vector; nchunk: disk
            chunks (threads).
    """
    return PairIndex(*_index(np.asarray(pairs, dtype=np.int64).reshape(-1, 2),
                             np.asarray(radius, dtype=np.float64),
                             np.asarray(mass, dtype=np.float64),
                             np.asarray(law, dtype=np.float64), int(nchunk)))


@jit()
def _index(pairs, radius, mass, law, nchunk):
    """The fields of :func:`index`'s PairIndex, in one compiled call (in NumPy its
    conversions and gathers were ~45 us of a 495-disk list's ~200 us rebuild)."""
    npairs = pairs.shape[0]
    row, trow, tcol = _csr(pairs, radius.shape[0])
    pair_i = np.empty(npairs, np.uint32)
    pair_j = np.empty(npairs, np.uint32)
    rad_i = np.empty(npairs)
    rad_j = np.empty(npairs)
    for p in range(npairs):
        pair_i[p] = pairs[p, 0]
        pair_j[p] = pairs[p, 1]
        rad_i[p] = radius[pairs[p, 0]]
        rad_j[p] = radius[pairs[p, 1]]
    return (pair_i, pair_j, row.astype(np.uint64), trow.astype(np.uint64),
            tcol.astype(np.uint32), chunks(row, trow, nchunk).astype(np.uint32), rad_i,
            rad_j, pair_dashpots(pairs, mass, law))


def body_forces(mass, gravity, external=None) -> np.ndarray:
    """(N, 2) body force of each disk [N]: m g (``gravity`` (2,) [m/s^2], ``mass`` (N,)
    [kg]) plus ``external`` (N, 2) [N] where given (the product m g rounds as the step
    loops' own did, so runs without external forces keep their bits)."""
    body = np.column_stack([mass * gravity[0], mass * gravity[1]])
    return body if external is None else body + external


def reset_forces(acc, body):
    """Reset the accumulator record ``acc`` (N, 4) to the body forces ``body`` (N, 2) [N] and zero
    torques."""
    acc[:, FX] = body[:, 0]
    acc[:, FY] = body[:, 1]
    acc[:, TQ] = 0.0


@jit()
def _csr(pairs, n):
    """(row, trow, tcol) of an (i, j)-sorted list of ``n`` disks (int64): row[k] the first
    pair of disk k as i, trow[k] the first of its pairs as j in ``tcol``, the pairs ordered
    by j, each j's in list order (a counting sort: O(P), where a stable argsort and two
    searches cost O(P log P), 40 % of a rebuild at 30,000 disks)."""
    npairs = pairs.shape[0]
    row = np.zeros(n + 1, np.int64)
    trow = np.zeros(n + 1, np.int64)
    for p in range(npairs):
        row[pairs[p, 0] + 1] += 1
        trow[pairs[p, 1] + 1] += 1
    for k in range(n):
        row[k + 1] += row[k]
        trow[k + 1] += trow[k]
    tcol = np.empty(npairs, np.int64)
    fill = trow[:-1].copy()
    for p in range(npairs):
        j = pairs[p, 1]
        tcol[fill[j]] = p
        fill[j] += 1
    return row, trow, tcol


@jit()
def chunks(row, trow, nchunk):
    """Split N disks into ``nchunk`` contiguous chunks of about equal work for the disk
    loop of :func:`_advance`, which reads each pair twice (at its i and at its j) and
    does some work per disk.

    Args:
        row: (N+1,) first pair of each disk as i; trow: (N+1,) pairs whose j lies below
            each disk (:func:`_csr`).

    Returns:
        bounds (nchunk+1,), the first disk of each chunk and N.
    """
    n = row.shape[0] - 1
    npairs = row[n]
    bounds = np.empty(nchunk + 1, np.int64)
    bounds[0] = 0
    bounds[nchunk] = n
    total = 2.0 * npairs + n
    k = 0
    for t in range(1, nchunk):
        target = total * t / nchunk
        while k < n and row[k] + trow[k] + k < target:
            k += 1
        bounds[t] = k
    return bounds
