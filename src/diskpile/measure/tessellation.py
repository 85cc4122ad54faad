"""Voronoi/Delaunay tessellation of disk centres in a pile periodic in x.

Geometry: N disk centres in a strip periodic in x with period ``width`` [m], a flat base
at y = 0 and a free top. Everything is derived from one ``scipy.spatial.Delaunay``
triangulation of an *extended* point set:

* **periodic images**: copies of the centres shifted by whole periods in x, for every
  centre within a margin ``mx`` of the strip ``0 <= x < width`` (as many columns as the
  margin needs, so very narrow boxes work too);
* **base closure**: mirror images of the centres about y = 0. The Voronoi diagram of a
  point set symmetric about a line has that line as a union of cell edges, so every
  real cell ends *exactly* on the base line (the edge between a disk and its own mirror
  image; its length is :attr:`Tessellation.base_length`);
* **top closure**: mirror images about the horizontal line y = :attr:`Tessellation.top`,
  a configurable gap above the highest centre (:meth:`Tessellation.from_points`) or
  above the top of the highest disk (:meth:`Tessellation.from_frame`, default gap 0: the
  line touches the highest disk). Cells of disks exposed to the free surface reach up to
  that line; they are flagged :attr:`Tessellation.surface` (their area depends on the
  chosen line), and cells on the base line are flagged :attr:`Tessellation.base`.

Only mirrors of centres within a margin ``my`` of the base or top line are added. The
margins start at four mean spacings and are doubled until every Delaunay triangle at a
real centre has its circumdisk inside the covered region, which makes every real cell
exact: the tessellated region is the rectangle ``width x top`` and the cell areas sum to
``width * top``.

The Voronoi quantities come from the triangulation with the cotangent (circumcentre)
formulas: in a triangle with angle theta_k at vertex k, the circumcentre lies at the
signed distance ``|e_k| cot(theta_k) / 2`` from the opposite edge e_k (negative for an
obtuse angle). The Voronoi edge dual to a Delaunay edge is the sum of these distances
over its two triangles, and the Voronoi area of vertex A inside triangle T is the
"kite" (A, midpoint AB, circumcentre, midpoint AC) with signed area
``(|AB|^2 cot(theta_C) + |AC|^2 cot(theta_B)) / 8``. The kites of A sum to its cell area
exactly; a kite is negative only next to an obtuse angle.

Triangles whose three vertices are disks (periodic images allowed) form the **disk
mesh**; triangles with a mirror vertex only close the cells at the base and the top.
:attr:`Tessellation.mesh_area` and :attr:`Tessellation.mesh_length` are the parts of
each cell and each Voronoi edge inside the disk mesh (equal to the full ones for
interior cells).

Periodic shifts are integers s relative to the positions *as given* (unwrapped): the
image of disk j seen from disk i is at ``pos[j] + s * (width, 0)``.

Room: the periodic Voronoi/Delaunay tessellation of a pile with a mirrored base. Imports
``errors``, ``frame``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.spatial import Delaunay

from ..errors import DiskpileError
from ..frame import Frame

#: kinds of points in the extended set
_REAL, _BASE_MIRROR, _TOP_MIRROR = 0, 1, 2
#: Voronoi edges shorter than this fraction of the mean spacing count as absent
_TOL = 1e-9


class TessellationError(DiskpileError, ValueError):
    """Points that cannot be tessellated (one line naming the problem)."""


@dataclass(frozen=True)
class Tessellation:
    """The periodic, closed Voronoi/Delaunay tessellation of N disk centres.

    Build it with :meth:`from_points` or :meth:`from_frame`; the boundary closure is
    described in the module docstring. E Voronoi neighbour pairs, T disk-mesh triangles.

    Attributes:
        width: x period [m] (float).
        top: height of the top closing line [m]; the tessellated region is
            ``[0, width) x [0, top]`` (float).
        pos: centres as given (unwrapped) [m] (ndarray, shape (N, 2)).
        area: Voronoi cell area [m^2]; sums to ``width * top`` (ndarray, shape (N,)).
        mesh_area: part of the cell inside the disk mesh, the sum of the cell's kites in
            :attr:`kite` [m^2] (ndarray, shape (N,)).
        base_length, top_length: length of the cell edge on the base line / on the top line (0 if
            none) [m] (ndarray, shape (N,)).
        pairs: Voronoi neighbours (i, j) among the disks, i < j (i == j only for a disk next to its
            own image in a box less than about two cells wide), each listed once; Delaunay edges
            whose Voronoi edge has zero length (cocircular points) are left out (ndarray of int64,
            shape (E, 2)). Neighbours across the base or top line are the boundary lengths below.
        shift: periodic shift s of j relative to i (module docstring)
            (ndarray of int64, shape (E,)).
        branch: centre-to-centre vector ``pos[j] + s * (width, 0) - pos[i]``
            [m] (ndarray, shape (E, 2)).
        length: length of the shared Voronoi edge [m] (ndarray, shape (E,)).
        mesh_length: part of that edge inside the disk mesh [m] (ndarray, shape (E,)).
        tri: disk-mesh triangles, counter-clockwise, each listed once
            (ndarray of int64, shape (T, 3)).
        tri_shift: periodic shift of each vertex (0 for the first vertex): the vertices are at
            ``pos[tri] + tri_shift[..., None] * (width, 0)``, consistent unwrapped coordinates
            (ndarray of int64, shape (T, 3)).
        tri_area: triangle areas [m^2] (ndarray, shape (T,)).
        kite: signed Voronoi area of each vertex's cell inside the triangle [m^2]; rows sum to
            :attr:`tri_area`, and per disk they sum to :attr:`mesh_area` (ndarray, shape (T, 3)).
    """

    width: float
    top: float
    pos: np.ndarray
    area: np.ndarray
    mesh_area: np.ndarray
    base_length: np.ndarray
    top_length: np.ndarray
    pairs: np.ndarray
    shift: np.ndarray
    branch: np.ndarray
    length: np.ndarray
    mesh_length: np.ndarray
    tri: np.ndarray
    tri_shift: np.ndarray
    tri_area: np.ndarray
    kite: np.ndarray

    @property
    def n(self) -> int:
        """Number of disks N."""
        return len(self.pos)

    @property
    def distance(self) -> np.ndarray:
        """(E,) centre-to-centre distance of each pair [m]."""
        return np.hypot(*self.branch.T)

    @property
    def normal(self) -> np.ndarray:
        """(E, 2) unit centre-line vector from i to j (outward normal of i's cell edge)."""
        return self.branch / self.distance[:, None]

    @property
    def surface(self) -> np.ndarray:
        """(N,) bool: the cell reaches the top closing line (free-surface cell)."""
        return self.top_length > 0

    @property
    def base(self) -> np.ndarray:
        """(N,) bool: the cell reaches the base line."""
        return self.base_length > 0

    @property
    def interior(self) -> np.ndarray:
        """(N,) bool: neither a surface nor a base cell (the whole cell is in the mesh)."""
        return ~(self.surface | self.base)

    @property
    def tri_surface(self) -> np.ndarray:
        """(T,) bool: a vertex of the triangle is a surface cell."""
        return self.surface[self.tri].any(axis=1)

    @property
    def tri_vertices(self) -> np.ndarray:
        """(T, 3, 2) vertex coordinates of the disk-mesh triangles [m]."""
        v = self.pos[self.tri].copy()
        v[..., 0] += self.tri_shift * self.width
        return v

    @classmethod
    def from_frame(cls, frame: Frame, top_gap: float = 0.0) -> "Tessellation":
        """Tessellate the disk centres of a Frame.

        Args:
            frame: the snapshot (its ``pos`` (N, 2) [m] and ``radius`` (N,) [m] are used).
            top_gap: gap [m] between the top of the highest disk, max(y + a), and the top closing
                line; 0 (default) puts the line on top of the highest disk (float, optional).

        Returns:
            The Tessellation.
        """
        highest = np.max(frame.pos[:, 1] + frame.radius)
        return cls.from_points(frame.pos, frame.width,
                               top_gap=highest + top_gap - frame.pos[:, 1].max())

    @classmethod
    def from_points(cls, pos, width: float, top_gap: float | None = None) -> "Tessellation":
        """Tessellate N points in the strip periodic in x above the base y = 0.

        Args:
            pos: centres [m], unwrapped or not in x; every y must be > 0 (array_like, shape (N, 2)).
            width: x period [m] (float).
            top_gap: gap [m] between the highest centre and the top closing line, > 0
                (float, optional). Default: half the mean spacing ``sqrt(width * max(y) / N)``.

        Returns:
            The Tessellation.

        Raises:
            TessellationError: for a non-positive width or gap, fewer than 3 points, non-finite
                values, points on or below the base, or coincident points.
        """
        pos = np.array(pos, dtype=float).reshape(-1, 2)
        n = len(pos)
        if not (np.isfinite(width) and width > 0):
            raise TessellationError(f"tessellation: width must be positive, got {width!r}")
        if n < 3 or not np.all(np.isfinite(pos)):
            raise TessellationError("tessellation: needs at least 3 finite points")
        if pos[:, 1].min() <= 0:
            raise TessellationError("tessellation: every point must lie above y = 0")
        spacing = np.sqrt(width * pos[:, 1].max() / n)
        gap = 0.5 * spacing if top_gap is None else float(top_gap)
        if not gap > 0:
            raise TessellationError(f"tessellation: top_gap must be > 0, got {top_gap!r}")
        top = pos[:, 1].max() + gap
        column = np.floor(pos[:, 0] / width).astype(np.int64)
        folded = np.stack([pos[:, 0] - column * width, pos[:, 1]], axis=1)
        margin = 4 * spacing
        while True:
            ext = _extended_points(folded, width, top, margin)
            simplices, ok = _triangulate(ext, n, width, top, margin)
            if ok:
                break
            margin *= 2
        return _assemble(pos, width, top, column, ext, simplices, _TOL * spacing)


@dataclass(frozen=True)
class _Extended:
    """The extended point set: xy (M, 2), source disk (M,), x column (M,), kind (M,).

    The first N rows are the folded disks themselves (column 0, kind _REAL)."""

    xy: np.ndarray
    src: np.ndarray
    col: np.ndarray
    kind: np.ndarray


def _extended_points(folded: np.ndarray, width: float, top: float,
                     margin: float) -> _Extended:
    """Disks, their periodic images within ``margin`` of the strip and the mirror images
    of those within ``margin`` of the base or the top line."""
    n = len(folded)
    ncol = int(np.ceil(margin / width))
    xys, srcs, cols = [folded], [np.arange(n)], [np.zeros(n, np.int64)]
    for k in (c for c in range(-ncol, ncol + 1) if c != 0):
        x = folded[:, 0] + k * width
        sel = np.flatnonzero((x >= -margin) & (x <= width + margin))
        xys.append(np.stack([x[sel], folded[sel, 1]], axis=1))
        srcs.append(sel)
        cols.append(np.full(len(sel), k, np.int64))
    xy, src, col = np.concatenate(xys), np.concatenate(srcs), np.concatenate(cols)
    base = np.flatnonzero(xy[:, 1] < margin)
    high = np.flatnonzero(top - xy[:, 1] < margin)
    mirrors = np.concatenate([xy[base] * [1, -1], np.stack([xy[high, 0],
                                                            2 * top - xy[high, 1]], 1)])
    kind = np.concatenate([np.full(len(xy), _REAL), np.full(len(base), _BASE_MIRROR),
                           np.full(len(high), _TOP_MIRROR)])
    return _Extended(np.concatenate([xy, mirrors]),
                     np.concatenate([src, src[base], src[high]]),
                     np.concatenate([col, col[base], col[high]]), kind)


def _triangulate(ext: _Extended, n: int, width: float, top: float, margin: float):
    """Delaunay triangles (S, 3) at the N disks, counter-clockwise, and whether they are
    exact: no disk is on the convex hull (its cell would be open) and every circumdisk
    lies inside the region the extended set covers."""
    dl = Delaunay(ext.xy)
    lost = dl.coplanar[:, 0][dl.coplanar[:, 0] < n] if len(dl.coplanar) else []
    if len(lost):
        raise TessellationError(f"tessellation: point {lost[0]} coincides with another")
    simplices = dl.simplices[np.any(dl.simplices < n, axis=1)]
    v = ext.xy[simplices]
    a, b = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    simplices[cross < 0] = simplices[cross < 0][:, [0, 2, 1]]
    # circumcentre relative to vertex 0 (a, b: the edges from it)
    aa, bb = (a * a).sum(1), (b * b).sum(1)
    c = np.stack([b[:, 1] * aa - a[:, 1] * bb, a[:, 0] * bb - b[:, 0] * aa], 1)
    c /= 2 * cross[:, None]
    r = np.hypot(*c.T)
    c += v[:, 0]
    inside = (c[:, 0] - r >= -margin) & (c[:, 0] + r <= width + margin)
    if margin < top:
        inside &= (c[:, 1] - r >= -margin) & (c[:, 1] + r <= top + margin)
    return simplices, bool(inside.all()) and not np.any(dl.convex_hull < n)


def _assemble(pos, width, top, column, ext: _Extended, simplices, tol) -> Tessellation:
    """Cell areas, neighbour pairs, boundary lengths and disk-mesh triangles (arrays
    read-only)."""
    n = len(pos)
    v = ext.xy[simplices]                                   # (S, 3, 2)
    e = np.roll(v, -1, axis=1) - v                          # e[:, k] = v[k+1] - v[k]
    cross = e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0]   # 2 x area, > 0
    # cot of the angle at vertex k, between v[k+1]-v[k] and v[k-1]-v[k]
    cot = -(e * np.roll(e, 1, axis=1)).sum(2) / cross[:, None]
    opp = np.roll(e, -1, axis=1)                            # v[k+2] - v[k+1], opposite k
    opp_sq = (opp * opp).sum(2)
    half = 0.5 * np.sqrt(opp_sq) * cot                      # circumcentre-to-edge distance
    kite = (np.roll(opp_sq * cot, -1, axis=1) + np.roll(opp_sq * cot, 1, axis=1)) / 8
    kind = ext.kind[simplices]
    mesh = np.all(kind == _REAL, axis=1)

    at_disk = simplices < n
    area = np.bincount(simplices[at_disk], kite[at_disk], minlength=n)
    mesh_area = np.bincount(simplices[at_disk & mesh[:, None]],
                            kite[at_disk & mesh[:, None]], minlength=n)

    # half-edges: edge opposite vertex k joins p = v[k+1] and q = v[k+2]
    p, q = np.roll(simplices, -1, axis=1).ravel(), np.roll(simplices, -2, axis=1).ravel()
    half, in_mesh = half.ravel(), np.repeat(mesh, 3)
    base_length, top_length = (_boundary_length(ext, p, q, half, n, k)
                               for k in (_BASE_MIRROR, _TOP_MIRROR))
    pairs, shift, length, mesh_length = _pairs(ext, column, p, q, half, in_mesh)
    branch = pos[pairs[:, 1]] - pos[pairs[:, 0]]
    branch[:, 0] += shift * width
    keep = np.maximum(np.abs(length), np.abs(mesh_length)) > tol
    canon = mesh & _canonical(ext, simplices)[1]
    tri = ext.src[simplices[canon]]
    tri_shift = ext.col[simplices[canon]] - column[tri]
    for a in (base_length, top_length):
        a[a <= tol] = 0.0
    tess = Tessellation(width=float(width), top=float(top), pos=pos, area=area,
                        mesh_area=mesh_area, base_length=base_length,
                        top_length=top_length, pairs=pairs[keep], shift=shift[keep],
                        branch=branch[keep], length=length[keep],
                        mesh_length=mesh_length[keep], tri=tri,
                        tri_shift=tri_shift - tri_shift[:, :1],
                        tri_area=0.5 * cross[canon], kite=kite[canon])
    for f in fields(tess):
        value = getattr(tess, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return tess


def _boundary_length(ext: _Extended, p, q, half, n, kind) -> np.ndarray:
    """(N,) length of the edge between each disk's cell and its own mirror of ``kind``."""
    own = np.zeros(len(p), bool)
    for a, b in ((p, q), (q, p)):
        own |= (a < n) & (ext.kind[b] == kind) & (ext.src[b] == a) & (ext.col[b] == 0)
    disk = np.where(p < n, p, q)[own]
    return np.bincount(disk, half[own], minlength=n)


def _canonical(ext: _Extended, idx: np.ndarray):
    """For rows of extended indices idx (R, k): the position (R,) of the smallest
    (disk, column) vertex, and (R,) bool, True for the one periodic copy of a pair or
    triangle that has this vertex in column 0."""
    span = 2 * np.abs(ext.col).max() + 1
    first = np.argmin(ext.src[idx] * span + ext.col[idx], axis=1)
    return first, ext.col[idx[np.arange(len(idx)), first]] == 0


def _pairs(ext: _Extended, column, p, q, half, in_mesh):
    """Unique disk-disk pairs (E, 2), shifts (E,), Voronoi lengths (E,), mesh parts (E,).

    The canonical copy has its smaller (disk, column) end first, so i <= j, and s > 0
    when i == j."""
    real = (ext.kind[p] == _REAL) & (ext.kind[q] == _REAL)
    ends = np.stack([p[real], q[real]], axis=1)
    first, canon = _canonical(ext, ends)
    ends = np.take_along_axis(ends, np.stack([first, 1 - first], axis=1), axis=1)
    ends, h, m = ends[canon], half[real][canon], in_mesh[real][canon]
    i, j = ext.src[ends[:, 0]], ext.src[ends[:, 1]]
    s = ext.col[ends[:, 1]] - column[j] - ext.col[ends[:, 0]] + column[i]
    n, smax = len(column), np.abs(s).max()
    key, inv = np.unique((i * n + j) * (2 * smax + 1) + s + smax, return_inverse=True)
    length = np.bincount(inv, h, minlength=len(key))
    mesh_length = np.bincount(inv, h * m, minlength=len(key))
    ij, s = np.divmod(key, 2 * smax + 1)
    return np.stack(np.divmod(ij, n), axis=1), s - smax, length, mesh_length
