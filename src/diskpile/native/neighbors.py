"""The native engine's Verlet neighbour list: an O(N) cell-list build, periodic in x (and
optionally y), and :class:`NeighborList`, the list's life cycle (skin sizing, rebuilds,
springs carried over, the step loops' index and pair arrays).

A pair (i, j), i < j, is listed when its centre distance is below ``r_i + r_j + skin``.
The list is valid as long as no disk has moved more than skin/2 since the build; the engine
checks that every step and rebuilds. The list is sorted by (i, j), so the order in which a
disk's contact forces are summed does not depend on when the list was built, and the
tangential-spring history is carried across rebuilds by merging on that key
(:func:`carry_history`).

Room: the Verlet neighbour list: the cell-list build and the list's life cycle. Imports
``native._jit``, ``native.layout``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from . import layout
from ._jit import jit, variant

#: the skin of a new neighbour list lasts about this many steps at the fastest disk's speed
#: (a 495-disk list builds in ~10 steps' time, so builds then cost ~2 %)
REBUILD_STEPS = 500


#: the margin, as a fraction of the period, kept on each side of the box inside the binade
#: of its frame (:func:`binade_frame`); a disk beyond it between two folds is folded
#: with rounding, which is allowed but makes that fold's timing matter again
MARGIN = 0.125


def binade_frame(period: float) -> tuple[float, float]:
    """The engine's coordinate frame for a periodic axis of period ``period`` [m] when its
    folds are exact (``Engine(folds="exact")``).

    The box [origin, origin + period) and a margin of MARGIN x period on each side lie in
    one binade [2^k, 2^(k+1)), where every double is a multiple of the same u = 2^(k-52),
    and the period is made a multiple of u (rounded to the nearest: a change of at most
    u/2, i.e. ~1e-16 of the period, none for the paper's 0.2 m). A fold x -> x - m period
    is then exact, and so is the separation x_j + s period - x_i of every listed pair:
    which image a disk is held in changes no rounding, so a trajectory does not depend on
    when the neighbour list was rebuilt (its skin).

    Returns:
        (period [m], origin [m]): the period, rounded, and the frame's x (or y) of the
        box's lower edge.
    """
    k = math.ceil(math.log2((1.0 + 2.0 * MARGIN) * period))
    u = 2.0 ** (k - 52)
    period = round(period / u) * u
    top = 2.0 ** k
    return period, top + 0.5 * (top - period)


def box_frame(period: float) -> tuple[float, float]:
    """The box's own coordinates for a periodic axis (``Engine(folds="rounded")``): the
    period [m] as it is and the origin 0 [m]; a fold up across 0 rounds."""
    return period, 0.0


#: the engine's frame of a periodic axis for each ``folds`` mode
FRAMES = {"rounded": box_frame, "exact": binade_frame}


@jit()
def fold(pos, image, width, height, ox=0.0, oy=0.0):
    """Fold positions into the box [ox, ox + width) x [oy, oy + height) in place, counting
    the periods into ``image``; exact in a :func:`binade_frame`.

    Args:
        pos: (N, 2) positions [m] in the engine's frame, modified in place.
        image: (N, 2) int64 image counts, modified in place.
        width: x period [m].
        height: y period [m], or 0 for a non-periodic y.
        ox, oy: the frame's origin [m] (default 0; oy unused for a non-periodic y).
    """
    for i in range(pos.shape[0]):
        k = np.floor((pos[i, 0] - ox) / width)
        if k != 0.0:
            pos[i, 0] -= k * width
            image[i, 0] += np.int64(k)
        if height > 0.0:
            k = np.floor((pos[i, 1] - oy) / height)
            if k != 0.0:
                pos[i, 1] -= k * height
                image[i, 1] += np.int64(k)


@jit()
def _sort_row(keys, b, c, lo, hi):
    """Insertion sort of rows lo..hi-1 of ``keys`` in place, ``b`` and ``c`` moved with
    them (rows are short)."""
    for p in range(lo + 1, hi):
        k, y, z = keys[p], b[p], c[p]
        q = p - 1
        while q >= lo and keys[q] > k:
            keys[q + 1], b[q + 1], c[q + 1] = keys[q], b[q], c[q]
            q -= 1
        keys[q + 1], b[q + 1], c[q + 1] = k, y, z


@jit()
def _wrap_cell(g, n):
    """(the cell index g of a row of n cells wrapped into [0, n), the image shift -1, 0 or
    1 it took); g lies in [-1, n]."""
    if g < 0:
        return g + n, -1
    if g >= n:
        return g - n, 1
    return g, 0


@jit()
def _bin(pos, radius, width, height, skins, ox, oy):
    """The disks binned into cells of side >= 2 r_max + max(skins) (``skins`` (N,) each
    disk's skin [m]), in cell order, the cells row by row (cell (gx, gy) is number
    gy nx + gx): (nx, ny, head (nx ny + 1) the first of each cell's disks, order (N,) their
    disk numbers, px, py, pr, ps (N,) their positions, radii and skins). Read in disk
    order, a neighbour's position was a cache miss (3x slower at 30,000 disks); copied,
    the search reads the disks cell by cell from contiguous memory."""
    n = pos.shape[0]
    rmax = radius.max()
    cell = 2.0 * rmax + skins.max()
    nx = int(np.floor(width / cell))
    if height > 0.0:
        ymin = oy
        ny = int(np.floor(height / cell))
    else:
        ymin = pos[:, 1].min()
        ny = int(np.floor((pos[:, 1].max() - ymin) / cell)) + 1
    cw = width / nx
    ch = height / ny if height > 0.0 else cell
    cid = np.empty(n, np.int64)
    head = np.zeros(nx * ny + 1, np.int64)
    for i in range(n):
        a = max(min(int((pos[i, 0] - ox) / cw), nx - 1), 0)
        b = max(min(int((pos[i, 1] - ymin) / ch), ny - 1), 0)
        cid[i] = b * nx + a
        head[cid[i] + 1] += 1
    for c in range(nx * ny):
        head[c + 1] += head[c]
    order = np.empty(n, np.int64)
    px = np.empty(n)
    py = np.empty(n)
    pr = np.empty(n)
    ps = np.empty(n)
    fill = head[:-1].copy()
    for i in range(n):
        q = fill[cid[i]]
        order[q] = i
        px[q] = pos[i, 0]
        py[q] = pos[i, 1]
        pr[q] = radius[i]
        ps[q] = skins[i]
        fill[cid[i]] += 1
    return nx, ny, head, order, px, py, pr, ps


def _search(nx, ny, head, order, px, py, pr, ps, width, height, capacity, bounds):
    """The pairs of the binned disks closer than r_i + r_j + (s_i + s_j) / 2 (``ps`` the
    binned skins), each once from its lower disk, searched cell by cell
    in ``len(bounds) - 1`` ranges of cells (one per thread; range t is cells bounds[t] ...
    bounds[t + 1] - 1): per range t, its pairs' (i, j, x shift, y shift) in rows
    t * capacity ... of ``found`` (nchunk capacity, 4) and their number in ``count[t]``
    (above ``capacity`` on overflow: nothing is written beyond). The cells go row by row,
    so in a pile numbered by x (``deposition.numbering``) the pairs come nearly in order of
    i, and their sort by i writes nearly in sequence (at 10^5 disks its scatter took 2.4 ms
    against 5.2 column by column)."""
    nchunk = len(bounds) - 1
    found = np.empty((nchunk * capacity, 4), np.int64)
    count = np.zeros(nchunk, np.int64)
    for t in prange(nchunk):
        base = t * capacity
        k = 0
        for c0 in range(bounds[t], bounds[t + 1]):
            gy0, gx0 = c0 // nx, c0 % nx
            for q in range(head[c0], head[c0 + 1]):
                i = order[q]
                xi, yi, ri, si = px[q], py[q], pr[q], ps[q]
                for dyc in range(-1, 2):
                    gy, sy = _wrap_cell(gy0 + dyc, ny)
                    if height <= 0.0 and sy != 0:       # y not periodic: no image cells
                        continue
                    for dxc in range(-1, 2):
                        gx, sx = _wrap_cell(gx0 + dxc, nx)
                        c = gy * nx + gx
                        for q2 in range(head[c], head[c + 1]):
                            j = order[q2]
                            if j <= i:
                                continue
                            dx = px[q2] + sx * width - xi
                            dy = py[q2] + sy * height - yi
                            cut = ri + pr[q2] + 0.5 * (si + ps[q2])
                            if dx * dx + dy * dy < cut * cut:
                                if k < capacity:
                                    found[base + k, 0] = i
                                    found[base + k, 1] = j
                                    found[base + k, 2] = sx
                                    found[base + k, 3] = sy
                                k += 1
        count[t] = k
    return found, count


def _sort_pairs(found, count, capacity, n, nchunk):
    """The found pairs in (i, j) order: (pairs (P, 2), shift (P, 2)), by a counting sort on
    i (the chunks read in order) and an insertion sort of each row on j (rows on
    threads). The result does not depend on the chunks: every pair is found once."""
    total = 0
    for t in range(nchunk):
        total += count[t]
    row = np.zeros(n + 1, np.int64)
    for t in range(nchunk):
        for p in range(t * capacity, t * capacity + count[t]):
            row[found[p, 0] + 1] += 1
    for k in range(n):
        row[k + 1] += row[k]
    pairs = np.empty((total, 2), np.int64)
    shift = np.empty((total, 2), np.int64)
    fill = row[:-1].copy()
    for t in range(nchunk):
        for p in range(t * capacity, t * capacity + count[t]):
            i = found[p, 0]
            r = fill[i]
            pairs[r, 0] = i
            pairs[r, 1] = found[p, 1]
            shift[r, 0] = found[p, 2]
            shift[r, 1] = found[p, 3]
            fill[i] += 1
    for i in prange(n):                 # each row by j, its shifts with it
        _sort_row(pairs[:, 1], shift[:, 0], shift[:, 1], row[i], row[i + 1])
    return pairs, shift


_search_serial = jit()(variant(_search, "_search_serial"))
_search_par = jit(parallel=True)(variant(_search, "_search_par"))
_sort_pairs_serial = jit()(variant(_sort_pairs, "_sort_pairs_serial"))
_sort_pairs_par = jit(parallel=True)(variant(_sort_pairs, "_sort_pairs_par"))


def _build_cells(pos, radius, width, height, skin, nchunk, origin):
    """Cell-list pair search on ``nchunk`` threads: (pairs, shift) sorted by (i, j), the
    same for any ``nchunk``."""
    nx, ny, head, order, px, py, pr, ps = _bin(pos, radius, width, height, skin,
                                               origin[0], origin[1])
    n = len(radius)
    # ranges of whole cells holding about n / nchunk disks each
    bounds = np.searchsorted(head, np.arange(nchunk + 1) * n // nchunk)
    bounds[-1] = nx * ny
    search, sort = (_search_par, _sort_pairs_par) if nchunk > 1 else \
        (_search_serial, _sort_pairs_serial)
    capacity = (8 * n) // nchunk + 16
    while True:
        found, count = search(nx, ny, head, order, px, py, pr, ps, width, height,
                              capacity, bounds)
        if count.max() <= capacity:
            return sort(found, count, capacity, n, nchunk)
        capacity = int(count.max()) + 16


@jit()
def _build_all_pairs(pos, radius, width, height, skin, capacity):
    """All-pairs search with minimum images (small boxes); same outputs as _build_cells."""
    n = pos.shape[0]
    pairs = np.empty((capacity, 2), np.int64)
    shift = np.empty((capacity, 2), np.int64)
    count = 0
    for i in range(n):
        for j in range(i + 1, n):
            dx = pos[j, 0] - pos[i, 0]
            sx = -np.round(dx / width)
            dx += sx * width
            dy = pos[j, 1] - pos[i, 1]
            sy = 0.0
            if height > 0.0:
                sy = -np.round(dy / height)
                dy += sy * height
            cut = radius[i] + radius[j] + skin
            if dx * dx + dy * dy < cut * cut:
                if count < capacity:
                    pairs[count, 0] = i
                    pairs[count, 1] = j
                    shift[count, 0] = np.int64(sx)
                    shift[count, 1] = np.int64(sy)
                count += 1
    return count, pairs, shift


def build(pos: np.ndarray, radius: np.ndarray, width: float, height: float, skin,
          nchunk: int = 1, origin=(0.0, 0.0)):
    """Build the Verlet list of folded positions.

    Args:
        pos: (N, 2) positions folded into the box [m], whose lower left corner is at
            ``origin`` (x, y) [m] (y unused for a non-periodic y).
        radius: (N,) radii [m].
        width: x period [m]; must exceed 2 (2 r_max + skin).
        height: y period [m], or 0 for a non-periodic y (base at y = 0).
        skin: Verlet skin [m], >= 0: one for every disk, or (N,) each disk's, a pair
            listed within r_i + r_j + (s_i + s_j) / 2 (the small-box search lists within
            the largest skin).
        nchunk: threads for the cell search and the row sorts (the list is the same for
            any number).

    Returns:
        (pairs (P, 2) int64 with i < j sorted by (i, j), shift (P, 2) int64).
    """
    skins = np.full(len(radius), float(skin)) if np.ndim(skin) == 0 else \
        np.asarray(skin, dtype=np.float64)
    skin = float(skins.max())
    cut = 2.0 * float(radius.max()) + skin
    for name, period in (("width", width), ("height", height)):
        if period > 0.0 and period <= 2.0 * cut:
            raise ValueError(f"box {name} {period:.6g} m must exceed twice the neighbour "
                             f"cut-off 2*(2*r_max + skin) = {2 * cut:.6g} m")
    if not (width < 3.0 * cut or (height > 0.0 and height < 3.0 * cut)):
        return _build_cells(pos, radius, float(width), float(height), skins, nchunk,
                            (float(origin[0]), float(origin[1])))
    capacity = 8 * len(radius) + 16
    while True:
        count, pairs, shift = _build_all_pairs(pos, radius, float(width), float(height),
                                               float(skin), capacity)
        if count <= capacity:
            return pairs[:count].copy(), shift[:count].copy()
        capacity = count + 16


@jit()
def carry_history(old_pairs, old_xi, new_pairs, n):
    """Tangential-spring history for a new list, taken from the old one by (i, j) key.

    Args:
        old_pairs: (P0, 2) int64 sorted by (i, j).
        old_xi: (P0,) spring elongations [m].
        new_pairs: (P1, 2) int64 sorted by (i, j).
        n: number of disks (the key is i * n + j).

    Returns:
        (P1,) elongations [m]: the old value for pairs present in both lists, else 0.
    """
    xi = np.zeros(new_pairs.shape[0])
    p = 0
    for q in range(new_pairs.shape[0]):
        key = new_pairs[q, 0] * n + new_pairs[q, 1]
        while p < old_pairs.shape[0] and old_pairs[p, 0] * n + old_pairs[p, 1] < key:
            p += 1
        if p < old_pairs.shape[0] and old_pairs[p, 0] * n + old_pairs[p, 1] == key:
            xi[q] = old_xi[p]
    return xi


@jit()
def _max_speed2(vel):
    """The largest squared speed [m^2/s^2] of velocities ``vel`` (N, 2) [m/s], 0 for none
    (NaN where one is NaN, as NumPy's max)."""
    top = 0.0
    for i in range(vel.shape[0]):
        s = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1]
        if s > top or s != s:
            top = s
    return top


class NeighborList:
    """The Verlet list of a running engine and the arrays the step loops take from it.

    Args:
        radius, mass: (N,) the disks' radii [m] and masses [kg] (the list keeps them).
        law: (8,) the contact law's parameter vector (the pairs' dashpots).
        width, height: the periods [m] (height 0: a base at y = 0).
        skin_max, skin_min: the largest and smallest skin [m]; each build sizes the skin
            to the fastest disk, ``2 * REBUILD_STEPS * v_max * dt`` within them, or with
            ``per_disk`` each disk's to its own speed (``2 * REBUILD_STEPS * v_i * dt``):
            a pair is listed within r_i + r_j + (s_i + s_j) / 2 and the list rebuilt when
            a disk has moved s_i / 2, so resting disks list few pairs beside falling ones.
            When the builds happen then depends on every disk's speed, so only exact
            folds (``Engine(folds="exact")``) keep the trajectory unchanged by it.
        origin: (2,) the lower left corner of the box in the engine's frame [m]
            (:func:`binade_frame`; y 0 for a non-periodic y).
        per_disk: size each disk's skin to its own speed (see above).

    Attributes:
        pairs, shift: (P, 2) int64, the listed pairs (i < j, sorted) and their images.
        ref: (N, 2) the positions [m] at the last build; skin: its (largest) skin [m];
        half: (N,) each disk's skin / 2 [m], the step loops' rebuild test.
        prs: the :class:`~diskpile.native.layout.PairState` (springs, forces, images).
        idx: the :class:`~diskpile.native.layout.PairIndex` for ``nchunk`` threads.
    """

    # each is None only until the first restore() or rebuild(), which Engine() makes
    pairs: np.ndarray
    shift: np.ndarray
    ref: np.ndarray
    half: np.ndarray
    prs: layout.PairState
    idx: layout.PairIndex

    def __init__(self, radius, mass, law, width: float, height: float, skin_max: float,
                 skin_min: float, origin=(0.0, 0.0), per_disk: bool = False):
        self.radius, self.mass, self.law = radius, mass, law
        self.per_disk = bool(per_disk)
        self.origin = np.array(origin, dtype=np.float64)
        self.width, self.height = float(width), float(height)
        self.skin_max, self.skin_min = float(skin_max), float(skin_min)
        self.pairs = self.shift = self.ref = self.half = self.prs = self.idx = None  # type: ignore[assignment]
        self.skin = self.skin_max

    def sized_skins(self, vel, dt: float) -> np.ndarray:
        """(N,) skins [m] for a list built now, each disk's sized to its own speed,
        ``2 * REBUILD_STEPS * v_i * dt`` within [skin_min, skin_max] (the largest where
        a speed is not finite)."""
        want = 2.0 * REBUILD_STEPS * dt * np.hypot(vel[:, 0], vel[:, 1])
        return np.where(np.isfinite(want), np.clip(want, self.skin_min, self.skin_max),
                        self.skin_max)

    def sized_skin(self, vel, dt: float) -> float:
        """The skin [m] for a list built now, for velocities ``vel`` (N, 2) [m/s] and time
        step ``dt`` [s]."""
        vmax = math.sqrt(_max_speed2(vel))
        want = 2.0 * REBUILD_STEPS * vmax * dt
        return float(min(self.skin_max, max(self.skin_min, want))) if math.isfinite(want) \
            else self.skin_max

    def restore(self, pairs, shift, xi, fn, ft, ref, skin: float, nchunk: int):
        """Take a saved list as it is (a State's, so that a run continues bit for bit),
        built with one skin ``skin`` [m] for every disk."""
        self.skin = float(skin)
        self.half = np.full(len(self.radius), 0.5 * self.skin)
        self.pairs, self.shift = pairs.copy(), shift.copy()
        self.set_pairs(xi, fn, ft)
        self.ref = ref.copy()
        self.index(nchunk)

    def rebuild(self, pos, image, vel, dt: float, nchunk: int, skin: float | None = None,
                carry=None):
        """Fold the positions ``pos`` (N, 2) [m] into the box (``image`` counts updated in
        place) and list the pairs anew, carrying the springs of the pairs listed before
        (or of ``carry`` = (pairs, springs) or (pairs, springs, fn, ft), an older list's,
        its forces too) (``skin`` [m] for every disk: default :meth:`sized_skin`, or each
        disk's :meth:`sized_skins` with ``per_disk``)."""
        if skin is None and self.per_disk:
            skins = self.sized_skins(vel, dt)
            self.skin = float(skins.max(initial=self.skin_min))
        else:
            self.skin = self.sized_skin(vel, dt) if skin is None else float(skin)
            skins = np.full(len(self.radius), self.skin)
        self.half = 0.5 * skins
        fold(pos, image, self.width, self.height, self.origin[0], self.origin[1])
        pairs, shift = build(pos, self.radius, self.width, self.height, skins, nchunk,
                             self.origin)
        if carry is None and self.pairs is not None:
            carry = self.pairs, self.prs.xi
        if carry is None:
            carried = [np.zeros(len(pairs))]
        else:
            carried = [carry_history(carry[0], a, pairs, len(self.radius)) for a in carry[1:]]
        self.pairs, self.shift = pairs, shift
        self.set_pairs(*carried)
        self.ref = pos.copy()
        self.index(nchunk)

    def set_pairs(self, xi, fn=0.0, ft=0.0):
        """The pair arrays of the current list: springs ``xi`` [m], forces [N] or zero."""
        self.prs = layout.pair_state(xi, self.shift, self.width, self.height, fn, ft)

    def index(self, nchunk: int):
        """The step loops' index of the current list for ``nchunk`` threads."""
        self.idx = layout.index(self.pairs, self.radius, self.mass, self.law, nchunk)
