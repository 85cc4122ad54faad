"""Tessellation: closed periodic Voronoi cells, neighbour pairs, disk-mesh triangles."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Voronoi

from diskpile.frame import Frame
from diskpile.measure.tessellation import Tessellation, TessellationError

WIDTH = 0.2
R_SMALL, R_LARGE = 0.0038, 0.0040


def rsa_pile(seed: int = 7, n: int = 500, height: float = 0.27) -> Frame:
    """A disordered bidisperse pile (radii 3.8/4.0 mm) by random sequential addition of
    non-overlapping disks in a periodic box 0.2 m wide, base at y = 0; no contacts.
    Positions are unwrapped by random whole periods to exercise the periodic shifts."""
    rng = np.random.default_rng(seed)
    radius = np.where(rng.random(n) < 0.5, R_SMALL, R_LARGE)
    pos = np.empty((n, 2))
    placed = 0
    while placed < n:
        a = radius[placed]
        p = np.array([rng.uniform(0, WIDTH), rng.uniform(a, height - a)])
        d = pos[:placed] - p
        d[:, 0] -= WIDTH * np.round(d[:, 0] / WIDTH)
        if np.all(np.hypot(*d.T) > radius[:placed] + a):
            pos[placed] = p
            placed += 1
    pos[:, 0] += WIDTH * rng.integers(-2, 3, n)
    empty = np.zeros(0)
    return Frame.from_arrays(WIDTH, pos, radius, 1e-4 * np.ones(n), empty, empty,
                             np.zeros((0, 2)), empty, empty, 9.81)


@pytest.fixture(scope="module")
def pile() -> Frame:
    return rsa_pile()


@pytest.fixture(scope="module")
def tess(pile) -> Tessellation:
    return Tessellation.from_frame(pile)


def _boundary_sum(t: Tessellation) -> np.ndarray:
    """(N, 2) sum of n l over each closed cell boundary (must vanish)."""
    nl = t.normal * t.length[:, None]
    s = np.zeros((t.n, 2))
    np.add.at(s, t.pairs[:, 0], nl)
    np.add.at(s, t.pairs[:, 1], -nl)
    s[:, 1] += t.top_length - t.base_length
    return s


def test_areas_sum_to_the_closed_strip(pile, tess):
    assert tess.top == pytest.approx(np.max(pile.pos[:, 1] + pile.radius), rel=1e-15)
    assert abs(tess.area.sum() / (WIDTH * tess.top) - 1) < 1e-10
    assert tess.area.min() > 0
    assert tess.base_length.sum() == pytest.approx(WIDTH, rel=1e-10)
    assert tess.top_length.sum() == pytest.approx(WIDTH, rel=1e-10)
    assert np.all(tess.mesh_area <= tess.area * (1 + 1e-12))
    inner = tess.interior
    assert inner.sum() > 300
    np.testing.assert_allclose(tess.mesh_area[inner], tess.area[inner], rtol=1e-10)
    assert np.abs(_boundary_sum(tess)).max() < 1e-12 * WIDTH
    gap = Tessellation.from_frame(pile, top_gap=0.01)
    assert gap.top == pytest.approx(tess.top + 0.01)
    assert abs(gap.area.sum() / (WIDTH * gap.top) - 1) < 1e-10


def test_pairs_unique_and_canonical(tess):
    i, j = tess.pairs.T
    assert np.all(i < j)
    keys = {(a, b, s) for a, b, s in zip(i, j, tess.shift)}
    assert len(keys) == len(i)
    assert np.all(tess.length > 0)
    assert np.all(np.abs(tess.branch[:, 0]) < WIDTH / 2)
    np.testing.assert_allclose(np.hypot(*tess.normal.T), 1, atol=1e-14)
    inner = tess.interior[i] & tess.interior[j]
    np.testing.assert_allclose(tess.mesh_length[inner], tess.length[inner], rtol=1e-10)
    # the neighbour relation is symmetric: each disk's degree counted from both ends
    degree = np.bincount(i, minlength=tess.n) + np.bincount(j, minlength=tess.n)
    assert degree.min() >= 3 and degree[tess.interior].mean() == pytest.approx(6, abs=0.3)


def test_positions_unwrapped_by_whole_periods_give_the_same_cells(pile, tess):
    folded = pile.pos.copy()
    folded[:, 0] %= WIDTH
    other = Tessellation.from_points(folded, WIDTH, top_gap=tess.top - folded[:, 1].max())
    np.testing.assert_allclose(other.area, tess.area, rtol=1e-10)
    np.testing.assert_array_equal(other.pairs, tess.pairs)
    np.testing.assert_allclose(other.branch, tess.branch, rtol=0, atol=1e-14)
    np.testing.assert_allclose(other.length, tess.length, rtol=0, atol=1e-14)


def _scipy_voronoi(pos, width, top):
    """Independent cells: scipy Voronoi on three periodic columns, all mirrored about
    y = 0 and y = top. Returns areas (N,), {(i, j, s): length}, base (N,), top (N,)."""
    n = len(pos)
    col = np.floor(pos[:, 0] / width).astype(int)
    folded = pos - np.stack([col * width, np.zeros(n)], 1)
    cols = [0, -1, 1]
    tiles = [folded + [k * width, 0] for k in cols]
    real = np.concatenate(tiles)
    pts = np.concatenate([real, real * [1, -1], real * [1, -1] + [0, 2 * top]])
    vor = Voronoi(pts)
    area = np.empty(n)
    for a in range(n):
        region = vor.regions[vor.point_region[a]]
        assert -1 not in region
        x, y = vor.vertices[region].T
        area[a] = 0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1)))
    lengths, base, high = {}, np.zeros(n), np.zeros(n)
    for (p, q), verts in zip(vor.ridge_points, vor.ridge_vertices):
        if -1 in verts:
            continue
        ell = np.hypot(*(vor.vertices[verts[0]] - vor.vertices[verts[1]]))
        for a, b in ((p, q), (q, p)):
            if a >= n:
                continue
            kind, rest = divmod(b, 3 * n)
            k, src = divmod(rest, n)
            if kind == 0:
                i, j, s = a, src, cols[k] - col[src] + col[a]
                if i < j:
                    lengths[(i, j, s)] = ell
            elif src == a and k == 0:
                (base if kind == 1 else high)[a] = ell
    return area, lengths, base, high


def test_against_scipy_voronoi_on_a_tiled_copy(pile, tess):
    area, lengths, base, high = _scipy_voronoi(pile.pos, WIDTH, tess.top)
    np.testing.assert_allclose(tess.area, area, rtol=1e-9)
    np.testing.assert_allclose(tess.base_length, base, rtol=0, atol=1e-12)
    np.testing.assert_allclose(tess.top_length, high, rtol=0, atol=1e-12)
    ours = {(a, b, s): ell for (a, b), s, ell in zip(tess.pairs, tess.shift, tess.length)}
    theirs = {k: v for k, v in lengths.items() if v > 1e-12}
    assert ours.keys() == theirs.keys()
    np.testing.assert_allclose([ours[k] for k in theirs], list(theirs.values()),
                               rtol=0, atol=1e-12)


def test_hexagonal_lattice():
    d, nx, ny = 0.008, 12, 10
    h = np.sqrt(3) / 2 * d
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny))
    pos = np.stack([((gx + 0.5 * (gy % 2)) * d).ravel(), ((gy + 0.5) * h).ravel()], 1)
    t = Tessellation.from_points(pos, nx * d, top_gap=0.5 * h)
    assert t.top == pytest.approx(ny * h)
    assert abs(t.area.sum() / (nx * d * ny * h) - 1) < 1e-12
    inner = t.interior
    assert inner.sum() == nx * (ny - 2)
    np.testing.assert_allclose(t.area[inner], np.sqrt(3) / 2 * d ** 2, rtol=1e-12)
    both = inner[t.pairs[:, 0]] & inner[t.pairs[:, 1]]
    np.testing.assert_allclose(t.length[both], d / np.sqrt(3), rtol=1e-12)
    np.testing.assert_allclose(t.distance[both], d, rtol=1e-12)
    degree = np.bincount(t.pairs.ravel(), minlength=t.n)
    assert np.all(degree[inner] == 6)
    np.testing.assert_allclose(t.tri_area, np.sqrt(3) / 4 * d ** 2, rtol=1e-12)
    np.testing.assert_allclose(t.kite, np.sqrt(3) / 12 * d ** 2, rtol=1e-12)


def test_mesh_triangles_are_consistent(tess):
    v = tess.tri_vertices
    assert np.all(tess.tri_shift[:, 0] == 0)
    a, b = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]
    np.testing.assert_allclose(0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), tess.tri_area,
                               rtol=1e-10)
    assert tess.tri_area.min() > 0
    np.testing.assert_allclose(tess.kite.sum(1), tess.tri_area, rtol=1e-10)
    per_disk = np.bincount(tess.tri.ravel(), tess.kite.ravel(), minlength=tess.n)
    np.testing.assert_allclose(per_disk, tess.mesh_area, rtol=1e-10, atol=1e-18)
    assert len({tuple(r) for r in np.sort(tess.tri, 1)}) >= len(tess.tri) - 2
    assert np.all(np.abs(v[..., 0] - v[:, :1, 0]) < WIDTH / 2)
    top = tess.tri_surface
    assert top.any() and not top.all()


def _kite_by_shoelace(x):
    """Signed area of (A, mid AB, circumcentre, mid AC) for each vertex A of x (3, 2)."""
    m = np.array([x[1] - x[0], x[2] - x[0]])
    o = x[0] + np.linalg.solve(m, 0.5 * (m * m).sum(1))
    out = []
    for k in range(3):
        a, b, c = x[k], x[(k + 1) % 3], x[(k + 2) % 3]
        q = np.array([a, (a + b) / 2, o, (a + c) / 2])
        out.append(0.5 * (np.dot(q[:, 0], np.roll(q[:, 1], -1))
                          - np.dot(q[:, 1], np.roll(q[:, 0], -1))))
    return np.array(out)


@pytest.mark.parametrize("shape", ["equilateral", "obtuse"])
def test_three_disk_cell_kites_by_hand(shape):
    s = 0.008
    if shape == "equilateral":
        x = np.array([[0.1, 0.03], [0.1 + s, 0.03], [0.1 + s / 2, 0.03 + 3 ** 0.5 / 2 * s]])
    else:   # obtuse at the third vertex: its circumcentre lies outside the triangle
        x = np.array([[0.1, 0.03], [0.1 + 4 * s, 0.03], [0.1 + s, 0.03 + s]])
    t = Tessellation.from_points(x, 1.0, top_gap=0.02)
    assert len(t.tri) == 1
    order = t.tri[0]
    kites = _kite_by_shoelace(x[order])
    np.testing.assert_allclose(t.kite[0], kites, rtol=1e-12)
    np.testing.assert_allclose(t.mesh_area[order], kites, rtol=1e-12)
    if shape == "equilateral":
        np.testing.assert_allclose(t.kite[0], np.sqrt(3) / 12 * s ** 2, rtol=1e-12)
        inside = t.shift == 0          # the long cells also touch their own images
        np.testing.assert_allclose(t.mesh_length[inside], s / (2 * np.sqrt(3)), rtol=1e-12)
        assert inside.sum() == 3 and np.all(t.mesh_length[~inside] == 0)
    else:
        assert kites.min() < 0 < kites.sum()
    assert abs(t.area.sum() / t.top - 1) < 1e-10


def test_bad_inputs_raise():
    pts = np.array([[0.1, 0.1], [0.2, 0.1], [0.15, 0.2]])
    with pytest.raises(TessellationError, match="width"):
        Tessellation.from_points(pts, 0.0)
    with pytest.raises(TessellationError, match="above"):
        Tessellation.from_points(pts * [1, 0], 1.0)
    with pytest.raises(TessellationError, match="top_gap"):
        Tessellation.from_points(pts, 1.0, top_gap=0.0)
    with pytest.raises(TessellationError, match="coincides"):
        Tessellation.from_points(np.vstack([pts, pts[:1]]), 1.0)
