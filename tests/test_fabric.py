"""Structure measurements: area fraction, coordination, contact angles, fabric."""

from __future__ import annotations

import json

import numpy as np
import pytest

from diskpile.frame import Frame
from diskpile.contacts import near_pairs
from diskpile.measure import coordination as co
from diskpile.measure import fabric as fb
from diskpile.measure.tessellation import Tessellation

A = 0.004           # lattice disk radius [m]
D = 2 * A


def lattice_frame(kind: str, ncol: int = 8, nrow: int = 8, shift_periods: bool = True):
    """A lattice of equal touching disks (radius A) periodic in x, bottom row touching the
    base; contacts between lattice neighbours (zero overlap up to round-off) and with the
    base, fn = 1 N. Positions are unwrapped by random whole periods."""
    if kind == "hex":
        dy = D * np.sqrt(3) / 2
        x = lambda r, c: (c + 0.5 * (r % 2)) * D  # noqa: E731
        up = lambda r, c: [c - 1 + r % 2, c + r % 2]  # noqa: E731
    else:
        dy = D
        x = lambda r, c: c * D  # noqa: E731
        up = lambda r, c: [c]  # noqa: E731
    width = ncol * D
    idx = lambda r, c: r * ncol + c % ncol  # noqa: E731
    pos = np.array([[x(r, c), A + r * dy] for r in range(nrow) for c in range(ncol)])
    ii, jj = [], []
    for r in range(nrow):
        for c in range(ncol):
            ii.append(idx(r, c)), jj.append(idx(r, c + 1))
            if r + 1 < nrow:
                for cu in up(r, c):
                    ii.append(idx(r, c)), jj.append(idx(r + 1, cu))
    for c in range(ncol):
        ii.append(idx(0, c)), jj.append(-1)
    ii, jj = np.array(ii), np.array(jj)
    if shift_periods:
        pos[:, 0] += width * np.random.default_rng(1).integers(-2, 3, len(pos))
    d = pos[np.maximum(jj, 0)] - pos[ii]
    d[:, 0] -= width * np.round(d[:, 0] / width)
    base = jj < 0
    d[base] = [0.0, -1.0]
    normal = d / np.hypot(*d.T)[:, None]
    n, c = len(pos), len(ii)
    return Frame.from_arrays(width, pos, np.full(n, A), np.full(n, 1e-4), ii, jj, normal,
                             np.ones(c), np.zeros(c), 9.81)


@pytest.fixture(scope="module")
def hexagonal():
    return lattice_frame("hex")


@pytest.fixture(scope="module")
def square():
    return lattice_frame("square")


def mass_in_bins(hist, angles):
    """Fraction of the histogram weight in the bins centred on ``angles`` [rad]."""
    k = np.round(np.asarray(angles) / hist.bin_width).astype(int) % len(hist.centers)
    return hist.weight[k].sum() / hist.weight.sum()


# ----------------------------------------------------------------- hexagonal lattice


def test_hexagonal_coordination(hexagonal):
    s = fb.structure(hexagonal)
    nrow, ncol = 8, 8
    c = s.contacts
    assert c.n_pairs == ncol * (3 * nrow - 2) and c.n_base == ncol
    assert c.k_disk == pytest.approx(2 * (3 * nrow - 2) / nrow, abs=1e-12)
    assert c.k == pytest.approx((2 * (3 * nrow - 2) + 1) / nrow, abs=1e-12)
    assert c.k_interior == 6.0 and c.n_rattlers == 0 and c.k_nonrattler == c.k
    assert s.n_interior == ncol * (nrow - 2)
    # the interior disks have exactly 6 contacts; geometric counts equal the force network
    assert np.all(c.z[Tessellation.from_frame(hexagonal).interior] == 6)
    for g in s.gap:
        assert (g.n_pairs, g.n_base, g.k_interior) == (c.n_pairs, c.n_base, 6.0)


def test_hexagonal_area_fraction(hexagonal):
    s = fb.structure(hexagonal)
    assert s.area_fraction_voronoi_interior == pytest.approx(np.pi / (2 * np.sqrt(3)),
                                                             abs=1e-9)
    h = 2 * A + 7 * D * np.sqrt(3) / 2
    assert s.height == pytest.approx(h, rel=1e-12)
    assert s.area_fraction_bulk == pytest.approx(64 * np.pi * A ** 2 / (8 * D * h),
                                                 rel=1e-12)
    # all cells: the tessellated area is width x (highest disk top) = width x h here
    assert s.area_fraction_voronoi == pytest.approx(s.area_fraction_bulk, rel=1e-9)


def test_hexagonal_fabric_and_angles(hexagonal):
    f = fb.fabric(hexagonal, "interior")
    assert f.n == 6 * 48
    np.testing.assert_allclose(f.tensor, np.eye(2) / 2, rtol=0, atol=1e-12)
    assert abs(f.anisotropy) < 1e-12
    assert f.order6 == pytest.approx(1.0, abs=1e-12)
    assert f.order4 < 1e-12 and f.order2 < 1e-12
    # over all contacts the counts per direction are 8 rows x 8 horizontal, 7 x 8 each
    # diagonal: F = w0 e_x e_x + w1 (n60 n60 + n120 n120)
    w0, w1 = 8 / 22, 7 / 22
    expect = np.array([[w0 + w1 / 2, 0], [0, 1.5 * w1]])
    np.testing.assert_allclose(fb.fabric(hexagonal).tensor, expect, atol=1e-12)
    assert fb.fabric(hexagonal).order6 == pytest.approx(1.0, abs=1e-12)
    for region in ("all", "interior"):
        h = fb.contact_histogram(hexagonal, region=region)
        assert mass_in_bins(h, [0, np.pi / 3, 2 * np.pi / 3]) == pytest.approx(1, abs=1e-15)
        assert np.count_nonzero(h.weight) == 3
    h = fb.contact_histogram(hexagonal, region="interior")
    np.testing.assert_allclose(h.density[[0, 12, 24]], 36 / np.pi / 3, rtol=1e-12)


# -------------------------------------------------------------------- square lattice


def test_square_lattice(square):
    s = fb.structure(square)
    assert s.contacts.k_interior == 4.0
    assert s.area_fraction_voronoi_interior == pytest.approx(np.pi / 4, abs=1e-9)
    f = s.fabric_interior
    np.testing.assert_allclose(f.tensor, np.eye(2) / 2, rtol=0, atol=1e-12)
    assert f.order4 == pytest.approx(1.0, abs=1e-12) and f.order6 < 1e-12
    h = s.histogram
    assert mass_in_bins(h, [0, np.pi / 2]) == pytest.approx(1.0, abs=1e-15)
    assert np.count_nonzero(h.weight) == 2
    # 8 rows x 8 horizontal, 7 x 8 vertical contacts
    assert h.weight[0] / h.weight[18] == pytest.approx(8 / 7, rel=1e-12)
    # with the base contacts the vertical bin gains 8
    hb = fb.contact_histogram(square, include_base=True)
    assert hb.weight[18] - h.weight[18] == 8
    for g in s.gap:   # diagonal neighbours are 0.41 D apart: never counted
        assert g.k_interior == 4.0 and g.n_pairs == s.contacts.n_pairs


# ------------------------------------------------------------------- gap tolerance


def test_gap_tolerance_counts():
    """Disks in a row on the base with known gaps (in D_max = 8 mm); one pair across
    the periodic boundary; one disk lifted off the base by a known gap."""
    width = 0.2
    gaps = [0.0, 0.005, 0.015, 0.035, 0.2]     # between consecutive disks, in D_max
    radius = np.array([0.004, 0.0038, 0.004, 0.0038, 0.004, 0.0038])
    lift = np.array([0.0, 0.0, 0.008, 0.03, 0.0, 0.5]) * D     # base gaps in D_max
    y = radius + lift
    x = [0.05]
    for k, g in enumerate(gaps):
        dy = y[k + 1] - y[k]
        x.append(x[-1] + np.sqrt((radius[k] + radius[k + 1] + g * D) ** 2 - dy ** 2))
    # last disk near the periodic boundary, paired with disk 0 through it: gap 0.012 D
    x = np.array(x)
    dy = y[5] - y[0]
    x[-1] = 0.05 - np.sqrt((radius[0] + radius[5] + 0.012 * D) ** 2 - dy ** 2) + width
    pos = np.stack([x + width * np.array([0, 1, -1, 0, 2, 0]), y], axis=1)
    frame = Frame.from_arrays(width, pos, radius, np.full(6, 1e-4), [], [],
                              np.zeros((0, 2)), [], [], 9.81)
    i, j, gap = near_pairs(frame.pos, frame.radius, frame.width, 0.1 * D)
    order = np.argsort(gap)
    np.testing.assert_allclose(gap[order] / D, [0.0, 0.005, 0.012, 0.015, 0.035],
                               atol=1e-12)
    pairs = {(int(a), int(b)) for a, b in zip(i, j)}
    assert pairs == {(0, 1), (1, 2), (0, 5), (2, 3), (3, 4)}
    out = co.gap_coordination(frame, (0.0, 0.01, 0.02, 0.05))
    assert [g.n_pairs for g in out] == [1, 2, 4, 5]
    assert [g.n_base for g in out] == [3, 4, 4, 5]
    assert [g.gap_tol_m for g in out] == pytest.approx([0, 0.01 * D, 0.02 * D, 0.05 * D])
    assert out[1].k == pytest.approx((2 * 2 + 4) / 6)
    assert out[1].k_disk == pytest.approx(2 * 2 / 6)
    # at 0.01 D: z = [2, 3, 2, 0, 1, 0] -> rattlers 3, 4, 5; kept: pairs (0,1),(1,2) and
    # base contacts of 0, 1, 2
    assert out[1].n_rattlers == 3
    assert out[1].k_nonrattler == pytest.approx((2 * 2 + 3) / 3)
    assert out[1].k_disk_nonrattler == pytest.approx(4 / 3)
    np.testing.assert_array_equal(out[1].z, [2, 3, 2, 0, 1, 0])


def test_force_network_ignores_zero_force():
    frame = lattice_frame("square", 4, 3)
    fn = frame.fn.copy()
    fn[:4] = 0.0
    f2 = Frame.from_arrays(frame.width, frame.pos, frame.radius, frame.mass, frame.i,
                           frame.j, frame.normal, fn, frame.ft, 9.81)
    assert co.force_coordination(f2).n_pairs == co.force_coordination(frame).n_pairs - 4
    assert fb.contact_histogram(f2).n == fb.contact_histogram(frame).n - 8


# -------------------------------------------------------------- statistics, by hand


def test_random_normals_isotropic():
    rng = np.random.default_rng(2024)
    m = 200_000
    phi = rng.uniform(0, 2 * np.pi, m)
    f = fb.fabric_from_normals(np.stack([np.cos(phi), np.sin(phi)], axis=1))
    # lambda1 - lambda2 = |<exp(2 i phi)>|; m |z|^2 is ~ Exp(1) for isotropic normals,
    # so P(anisotropy > 2 sqrt(t / m)) = exp(-t); t = 25: 1e-11
    bound = 2 * np.sqrt(25 / m)
    assert f.anisotropy < bound and f.order2 < bound / 2
    assert f.anisotropy == pytest.approx(2 * f.order2, rel=1e-9)
    assert f.order6 < bound / 2
    assert np.trace(f.tensor) == pytest.approx(1.0, abs=1e-12)
    # a known anisotropy: density (1 + a cos 2(phi - theta)) / pi by rejection sampling
    a, theta = 0.4, 0.7
    cand = rng.uniform(0, np.pi, 3 * m)
    keep = rng.uniform(0, 1 + a, 3 * m) < 1 + a * np.cos(2 * (cand - theta))
    phi = cand[keep]
    f = fb.fabric_from_normals(np.stack([np.cos(phi), np.sin(phi)], axis=1))
    # sd of 2 <cos 2(phi - theta)> is below 2 sqrt(1/(2 m)): allow 6 sd
    assert f.anisotropy == pytest.approx(a, abs=6 * 2 * np.sqrt(0.5 / len(phi)))
    assert f.direction == pytest.approx(theta, abs=0.02)


def test_histogram_normalisation_by_hand():
    rng = np.random.default_rng(5)
    angles = rng.uniform(-4, 7, 1000)
    w = rng.uniform(0, 2, 1000)
    for bins, weights in ((36, None), (7, w), (1, None)):
        h = fb.angle_histogram(angles, bins, weights)
        width = np.pi / bins
        assert np.sum(h.density) * width == pytest.approx(1.0, abs=1e-12)
        # by hand: shift by half a bin, fold into [0, pi), plain numpy histogram
        folded = np.mod(np.mod(angles, np.pi) + width / 2, np.pi)
        ww = np.ones_like(angles) if weights is None else weights
        ref, _ = np.histogram(folded, bins=bins, range=(0, np.pi), weights=ww)
        np.testing.assert_allclose(h.weight, ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(h.density, ref / ref.sum() / width, rtol=1e-12)
        np.testing.assert_allclose(h.centers, np.arange(bins) * width, atol=1e-15)
        np.testing.assert_allclose(h.edges[:-1] + width / 2, h.centers, atol=1e-15)
    # angles exactly at 0 and pi (and pi - tiny) share bin 0
    h = fb.angle_histogram([0.0, np.pi, np.pi - 1e-12, 2 * np.pi / 3], 6)
    np.testing.assert_array_equal(h.weight, [3, 0, 0, 0, 1, 0])
    np.testing.assert_allclose(fb.fold_angle([[-1.0, 0.0], [0.0, -1.0], [1, -1e-17]]),
                               [0.0, np.pi / 2, 0.0], atol=1e-15)


def test_errors():
    with pytest.raises(fb.FabricError):
        fb.angle_histogram([0.1], 0)
    with pytest.raises(fb.FabricError):
        fb.fabric(lattice_frame("square", 4, 3), region="bulk")
    assert np.isnan(fb.fabric_from_normals(np.zeros((0, 2))).anisotropy)


# ------------------------------------------------------------------- reference pile


def test_reference_pile_in_physical_ranges(reference):
    frame = Frame.from_state(reference.stages["before"].state, 10.0)
    s = fb.structure(frame)
    c = s.contacts
    assert 2 < c.k < 6 and 2 < c.k_disk < 6
    assert c.n_pairs + c.n_base == len(frame.i)
    assert 0.6 < s.area_fraction_bulk < 0.95
    assert 0.6 < s.area_fraction_voronoi < 0.95
    assert 0.6 < s.area_fraction_voronoi_interior < 0.95
    ks = [g.k for g in s.gap]
    assert all(2 < k < 6.5 for k in ks) and ks == sorted(ks)
    # every force-carrying contact overlaps, so it is a geometric contact at tol = 0
    assert s.gap[0].n_pairs >= c.n_pairs and s.gap[0].n_base >= c.n_base
    assert np.sum(s.histogram.density) * s.histogram.bin_width == pytest.approx(1.0)
    assert 0 <= s.fabric.anisotropy < 1 and 0 <= s.fabric.order6 <= 1
    d = s.as_dict()
    json.dumps(d, allow_nan=True)
    assert d["height_m"] == s.height and len(d["gap"]) == 4
    assert d["fabric"]["direction_rad"] == s.fabric.direction
