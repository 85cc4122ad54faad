"""Contact geometry and contact states of a State, in one place for every caller: the
overlaps of the listed pairs and of the base, the force-carrying contacts per disk, the
Coulomb-limit test, the unbalanced-force ratio, and the periodic search for near pairs
(the one outside the engine's own Verlet list).

Room: contact geometry and contact states of a State or contact arrays, one implementation
each (overlaps, contacts per disk, the Coulomb-limit test, the unbalanced ratio, the
periodic near-pair search). Imports ``state``.
"""

from __future__ import annotations

import numpy as np

from .state import State

#: a contact slides (is at the Coulomb limit) when |ft| >= SLIDING mu fn: within 0.1 % of
#: the cap, which the engine's tangential spring reaches only up to its rounding and a
#: foreign engine's dump up to its printed digits
SLIDING = 1.0 - 1e-3


def at_coulomb_limit(fn, ft, mu) -> np.ndarray:
    """Boolean mask of contacts carrying a normal force ``fn`` [N] > 0 with a tangential
    force ``ft`` [N] at the Coulomb cap ``mu`` fn (``mu`` [-] a number or per contact)
    within :data:`SLIDING`."""
    fn = np.asarray(fn)
    return (fn > 0) & (np.abs(ft) >= SLIDING * (np.asarray(mu) * fn))


def sliding(fn, ft, base, mu: float, mu_base: float) -> np.ndarray:
    """:func:`at_coulomb_limit` of contacts (C,) with friction ``mu`` between disks and
    ``mu_base`` where ``base`` (C,) bool is True (a Frame's ``fn``, ``ft``, ``base``)."""
    return at_coulomb_limit(fn, ft, np.where(base, mu_base, mu))


def overlaps(state: State) -> tuple[np.ndarray, np.ndarray]:
    """Overlaps [m] of the listed pairs (P,) and of each disk with the base (N,) (0 where
    apart)."""
    nb = state.neighbors
    assert nb is not None                       # a stepped State has its list
    i, j = nb.pairs[:, 0], nb.pairs[:, 1]
    w, h = state.box.periods
    # gathers from contiguous columns: a (P, 2) fancy index, or one of an engine's strided
    # view, was 3-8x slower (18 ms at 200,000 pairs)
    x, y = np.ascontiguousarray(state.pos[:, 0]), np.ascontiguousarray(state.pos[:, 1])
    dx = x[j] + nb.shift[:, 0] * w - x[i]
    dy = y[j] + nb.shift[:, 1] * h - y[i]
    delta = np.maximum(state.radius[i] + state.radius[j] - np.hypot(dx, dy), 0.0)
    if state.box.has_base:
        base = np.maximum(state.radius - state.pos[:, 1], 0.0)
    else:
        base = np.zeros(state.n)
    return delta, base


def contacts_per_disk(state: State) -> np.ndarray:
    """(N,) number of force-carrying contacts (fn > 0) of each disk, base included."""
    c = state.contacts
    assert c is not None and state.neighbors is not None    # a stepped State has both
    pairs = state.neighbors.pairs[c.fn > 0]
    return np.bincount(pairs.ravel(), minlength=state.n) + (c.fn_base > 0)


def contact_force_magnitudes(state: State) -> np.ndarray:
    """|f| [N] of every force-carrying contact (fn > 0), the pairs' then the base's."""
    c = state.contacts
    assert c is not None                        # a stepped State has its forces
    return np.concatenate([np.hypot(c.fn, c.ft)[c.fn > 0],
                           np.hypot(c.fn_base, c.ft_base)[c.fn_base > 0]])


def unbalanced(state: State, disks: np.ndarray | None = None,
               fmag: np.ndarray | None = None) -> float:
    """Mean |net force| over ``disks`` (a boolean (N,) mask, default all) divided by the
    mean |contact force| of the force-carrying contacts [-] (``fmag``: their
    :func:`contact_force_magnitudes` when the caller has them); NaN without such disks or
    contacts."""
    fmag = contact_force_magnitudes(state) if fmag is None else fmag
    net = np.hypot(state.force[:, 0], state.force[:, 1])
    if disks is not None:
        net = net[disks]
    if not net.size or not fmag.size or not np.mean(fmag) > 0:
        return float("nan")
    return float(np.mean(net) / np.mean(fmag))


def near_pairs(pos: np.ndarray, radius: np.ndarray, width: float, max_gap: float):
    """Disk pairs whose surface gap is at most ``max_gap`` (nearest periodic image in x).

    Candidates come from a ``scipy.spatial.cKDTree`` of the centres folded into [0, W),
    queried against their periodic images.

    Args:
        pos: (N, 2) disk centres [m]; radius: (N,) radii [m]; width: the x period [m].
        max_gap: largest gap [m] to keep (may be negative).

    Returns:
        (i, j, gap): the pairs (P,) int64, each once (i < j, or i == j for a disk near its
        own image in a box narrower than about two diameters), and their gaps
        ``|x_j + s W - x_i| - a_i - a_j`` (P,) [m].
    """
    from scipy.spatial import cKDTree

    w = width
    xy = np.stack([np.mod(pos[:, 0], w), pos[:, 1]], axis=1)
    a = radius
    cutoff = 2 * a.max() + max(max_gap, 0.0)
    tree = cKDTree(xy)
    ncol = int(np.ceil(cutoff / w))
    out_i, out_j, out_g = [], [], []
    for s in range(0, ncol + 1):
        image = cKDTree(xy + [s * w, 0.0])
        sdm = tree.sparse_distance_matrix(image, cutoff, output_type="ndarray")
        ii, jj = sdm["i"].astype(np.int64), sdm["j"].astype(np.int64)
        # sparse_distance_matrix drops zero distances; none occur for distinct disks
        d = np.hypot(*(xy[jj] + [s * w, 0.0] - xy[ii]).T)
        sel = (ii < jj) if s == 0 else np.ones(len(ii), bool)
        g = d - a[ii] - a[jj]
        sel &= g <= max_gap
        out_i.append(ii[sel])
        out_j.append(jj[sel])
        out_g.append(g[sel])
    i, j, g = (np.concatenate(v) for v in (out_i, out_j, out_g))
    # a pair can be near at two shifts only in a box narrower than ~2 cutoffs: keep the
    # smallest gap per pair
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    order = np.lexsort((g, hi, lo))
    lo, hi, g = lo[order], hi[order], g[order]
    first = np.ones(len(lo), bool)
    first[1:] = (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])
    return lo[first], hi[first], g[first]
