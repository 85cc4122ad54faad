"""Ordered lattice piles (deposition.method "hex" and "square"): the lattice geometry, its
start in static equilibrium, the whole protocol on small lattices (the order survives),
the configuration's one-line errors, the analysis of a hex pile and the closed-form Voigt
moduli of the hexagonal lattice."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from diskpile import config, lattice
from diskpile.analysis import analyse
from diskpile.box import Box
from diskpile.config import ConfigError
from diskpile.diagnostics import diagnostics
from diskpile.native import Engine
from diskpile.protocol import Experiment
from diskpile.contacts import SLIDING, contacts_per_disk
from diskpile.state import disks
from diskpile.theory import moduli

from conftest import SMALL

D = 0.008
R = D / 2
#: rows of the test piles: the hex pile is tall enough for the analysis' interior fits
ROWS = {"hex": 12, "square": 6}
PER_ROW = 10


def lattice_cfg(kind: str, rows: int, **deposition) -> config.RunConfig:
    """configs/small.toml (10 D wide, dt 3.16e-6, check_every 500, hold_time 0.005)
    with equal 8 mm disks in ``rows`` rows of a ``kind`` lattice."""
    cfg = config.load(SMALL)
    return dataclasses.replace(
        cfg, particles=dataclasses.replace(cfg.particles, n=PER_ROW * rows, diameters=(D,),
                                           fractions=(1.0,)),
        deposition=dataclasses.replace(cfg.deposition, method=kind, **deposition))


def pair_distances(pos, period):
    """(N, N) centre distances with the periodic minimum image in x (inf on the diagonal)."""
    d = pos[:, None, :] - pos[None, :, :]
    d[..., 0] -= period * np.round(d[..., 0] / period)
    dist = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(dist, np.inf)
    return dist


# -- geometry ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", lattice.KINDS)
def test_positions_are_the_lattice(kind):
    c, rows = 2e-4, 6
    n = PER_ROW * rows
    pos, radius = lattice.positions(kind, n, D, PER_ROW * D, c)
    geo = lattice.geometry(kind, n, D, PER_ROW * D, c)
    a = D / (1 + c)
    assert pos.shape == (n, 2) and radius.shape == (n,) and np.all(radius == R)
    assert (geo.per_row, geo.rows) == (PER_ROW, rows)
    assert geo.spacing == pytest.approx(a, rel=1e-15)
    assert geo.period == pytest.approx(PER_ROW * D / (1 + c), rel=1e-15)
    assert np.all((pos[:, 0] >= 0) & (pos[:, 0] < geo.period))
    grid = pos.reshape(rows, PER_ROW, 2)
    # exact spacing along each row, one height per row, and the row closes on itself
    np.testing.assert_allclose(np.diff(grid[..., 0], axis=1), a, rtol=1e-12)
    assert np.all(grid[..., 1] == grid[:, :1, 1])
    wrap = grid[:, 0, 0] + geo.period - grid[:, -1, 0]
    np.testing.assert_allclose(wrap, a, rtol=1e-12)
    # rows: hex shifted by a/2 every other row, oblique contacts just touching; square
    # stacked straight, vertical contacts just touching
    dy = np.diff(grid[:, 0, 1])
    if kind == "hex":
        np.testing.assert_allclose(grid[1::2, :, 0] - grid[0::2, :, 0], a / 2, rtol=1e-12)
        np.testing.assert_allclose(dy, math.sqrt(D**2 - a**2 / 4), rtol=1e-12)
    else:
        np.testing.assert_allclose(grid[:, :, 0] - grid[:1, :, 0], 0.0, atol=1e-18)
        np.testing.assert_allclose(dy, D, rtol=1e-12)
    # the bottom row rests on the base; no overlap beyond the compression, and each disk
    # has its lattice's neighbours at contact (periodic images included)
    assert np.all(grid[0, :, 1] == R)
    dist = pair_distances(pos, geo.period)
    assert dist.min() == pytest.approx(a, rel=1e-12)
    touching = np.sum(dist <= D * (1 + 1e-12), axis=1).reshape(rows, PER_ROW)
    inner = 6 if kind == "hex" else 4
    assert np.all(touching[1:-1] == inner)
    assert np.all(touching[[0, -1]] == (4 if kind == "hex" else 3))


def test_an_uncompressed_hex_lattice_is_perfect():
    """c = 0: every contact of a touching lattice has length d, rows d sqrt(3)/2 apart."""
    pos, _ = lattice.positions("hex", 40, D, 10 * D, 0.0)
    np.testing.assert_allclose(np.diff(pos[::10, 1]), D * math.sqrt(3) / 2, rtol=1e-13)
    dist = pair_distances(pos, 10 * D)
    assert dist.min() == pytest.approx(D, rel=1e-13)


@pytest.mark.parametrize("kind", lattice.KINDS)
def test_a_built_lattice_starts_in_static_equilibrium(kind):
    """lattice.build's overlaps carry the weight: forces balance at step 0, and the in-row
    contacts carry the prestress kn (d - a)."""
    cfg = lattice_cfg(kind, 6)
    box, pos, radius, geo = lattice.build(cfg)
    assert box.width == geo.period and box.has_base
    st = disks(box, pos, radius, cfg.particles.areal_density)
    eng = Engine(st, cfg.contact_law(), dt=cfg.integration.dt, gravity=cfg.gravity.g)
    s = eng.state()
    d = diagnostics(s, cfg.contact_law(), cfg.gravity.g)
    assert d.unbalanced < 1e-10
    assert s.contacts.fn_base.sum() == pytest.approx(s.mass.sum() * cfg.gravity.g, rel=1e-10)
    i, j = s.neighbors.pairs.T
    same_row = (geo.row[i] == geo.row[j]) & (s.contacts.fn > 0)
    assert same_row.sum() == geo.n
    np.testing.assert_allclose(s.contacts.fn[same_row], cfg.contact.kn * (D - geo.spacing),
                               rtol=1e-9)


@pytest.mark.parametrize("kind", lattice.KINDS)
def test_a_kicked_lattice_keeps_its_order(kind):
    """Random velocities of 3 mm/s (a kinetic energy ~100 times the elastic energy of the
    weight) die out without a disk leaving its site: the lattice, square included (held
    by its tangential springs), is stable, not a mechanism."""
    cfg = lattice_cfg(kind, 6)
    box, pos, radius, _ = lattice.build(cfg)
    vel = np.random.default_rng(1).normal(0, 3e-3, pos.shape)
    st = disks(box, pos, radius, cfg.particles.areal_density, vel=vel)
    eng = Engine(st, cfg.contact_law(), dt=cfg.integration.dt, gravity=cfg.gravity.g)
    eng.advance(40_000)
    s = eng.state()
    d = diagnostics(s, cfg.contact_law(), cfg.gravity.g)
    u = s.unwrapped - pos
    assert np.abs(u - u.mean(axis=0)).max() < 1e-3 * D
    assert d.max_speed < 1e-4 and d.sliding == 0


def test_geometry_refuses_partial_rows_and_fractional_widths():
    with pytest.raises(ValueError, match="whole rows of 10"):
        lattice.positions("hex", 55, D, 10 * D, 2e-4)
    with pytest.raises(ValueError, match="not a whole number"):
        lattice.positions("square", 60, D, 10.5 * D, 2e-4)
    with pytest.raises(ValueError, match="lattice kind"):
        lattice.positions("random", 60, D, 10 * D, 2e-4)
    with pytest.raises(ValueError, match="sag"):
        lattice.positions("hex", 60, D, 10 * D, 2e-4, sag=-1.0)


# -- configuration -------------------------------------------------------------------------
def one_line(err) -> str:
    msg = str(err.value)
    assert "\n" not in msg
    return msg


def test_the_default_method_is_the_random_deposition():
    dep = config.RunConfig().deposition
    assert dep.method == "random" and dep.lattice_compression == 2e-4
    cfg = lattice_cfg("square", 6, lattice_compression=1e-3)
    assert config.loads(config.dumps(cfg)) == cfg


@pytest.mark.parametrize("text, key", [
    ('[deposition]\nmethod = "triangular"', "deposition.method"),
    ("[deposition]\nlattice_compression = -1e-4", "deposition.lattice_compression"),
    ("[deposition]\nlattice_compression = 0.05", "deposition.lattice_compression"),
])
def test_bad_lattice_keys_give_one_line_errors(text, key):
    with pytest.raises(ConfigError) as err:
        config.loads(text)
    assert one_line(err).startswith(key)


@pytest.mark.parametrize("change, key", [
    ({"particles": {"n": 60}}, "deposition.method"),                       # bidisperse
    ({"particles": {"n": 60, "diameters": [0.0076, 0.008], "fractions": [1.0, 0.0]}},
     "box.width_dmax"),            # 10 D_max is 10.53 disks of 7.6 mm
    ({"particles": {"n": 55, "diameters": [0.008], "fractions": [1.0]}}, "particles.n"),
    ({"particles": {"n": 60, "diameters": [0.008], "fractions": [1.0]},
      "box": {"width_dmax": 10.4}}, "box.width_dmax"),
])
def test_a_lattice_that_cannot_be_built_gives_a_one_line_error(change, key, tmp_path):
    cfg = config.from_dict({"deposition": {"method": "hex"}, **change})
    with pytest.raises(ConfigError) as err:
        lattice.build(cfg)
    assert one_line(err).startswith(key)
    with pytest.raises(ConfigError, match=key):
        Experiment(cfg, tmp_path / "x", quiet=True).run()


def test_one_species_of_several_is_a_lattice():
    cfg = config.from_dict({"deposition": {"method": "hex"}, "particles": {
        "n": 60, "diameters": [0.0076, 0.008], "fractions": [0.0, 1.0]}, "box": {
        "width_dmax": 10.0}})
    assert lattice.diameter(cfg) == 0.008
    assert lattice.build(cfg)[3].per_row == 10


# -- the protocol --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def piles(tmp_path_factory):
    """kind -> (configuration, run) of the lattice piles through the whole protocol, each
    run once when a test first asks for it."""
    cache = {}

    def get(kind):
        if kind not in cache:
            cfg = lattice_cfg(kind, ROWS[kind])
            out = tmp_path_factory.mktemp(kind)
            cache[kind] = cfg, Experiment(cfg, out, quiet=True).run()
        return cache[kind]
    return get


@pytest.fixture(params=lattice.KINDS)
def pile(request, piles):
    """(kind, configuration, run) of a lattice pile through the whole protocol."""
    return (request.param, *piles(request.param))


def test_a_lattice_pile_runs_the_whole_protocol_to_rest(pile):
    kind, cfg, run = pile
    assert run.status == "complete"
    assert list(run.stages) == ["deposited", "before", "after"]
    res = run.progress["results"]
    assert res["deposit"]["status"] == "done" and res["deposit"]["layers"] == 1
    assert (res["deposit"]["lattice"], res["deposit"]["lattice_rows"],
            res["deposit"]["lattice_per_row"]) == (kind, ROWS[kind], PER_ROW)
    assert res["relax"]["status"] == res["relax_after"]["status"] == "at_rest"
    assert run.stages["after"].attrs["gravity"] == pytest.approx(0.9 * cfg.gravity.g)
    assert run.progress["layer"] == 1
    for name in run.stages:
        assert run.stages[name].state.box.width == pytest.approx(10 * D / (1 + 2e-4),
                                                                 rel=1e-15)


@pytest.mark.parametrize("stage", ["before", "after"])
def test_the_lattice_survives_at_rest(pile, stage):
    """Each disk within 1e-3 d of its lattice site moved by its row's uniform settlement;
    coordination 6 (hex) or 4 (square) inside, every in-row contact carrying the
    prestress, no contact sliding."""
    kind, cfg, run = pile
    s = run.stages[stage].state
    geo = lattice.geometry(kind, s.n, D, cfg.box_width, cfg.deposition.lattice_compression)
    site, _ = lattice.positions(kind, s.n, D, cfg.box_width, geo.compression)
    u = s.unwrapped - site
    settle = np.array([u[geo.row == j, 1].mean() for j in range(geo.rows)])
    assert np.all(settle < 0) and np.all(np.abs(settle) < 0.02 * D)
    u[:, 1] -= settle[geo.row]
    assert np.abs(u).max() < 1e-3 * D
    k = contacts_per_disk(s).reshape(geo.rows, PER_ROW)       # base included
    if kind == "hex":
        assert np.all(k[1:-1] == 6) and np.all(k[0] == 5) and np.all(k[-1] == 4)
    else:
        assert np.all(k[:-1] == 4) and np.all(k[-1] == 3)
    c = s.contacts
    i, j = s.neighbors.pairs.T
    in_row = (geo.row[i] == geo.row[j]) & (c.fn > 0)
    assert in_row.sum() == s.n
    assert np.all(c.fn[in_row] > 0.5 * cfg.contact.kn * (D - geo.spacing))
    law = cfg.contact_law()
    assert not np.any((c.fn > 0) & (np.abs(c.ft) >= SLIDING * law.mu * c.fn))
    assert not np.any((c.fn_base > 0) & (np.abs(c.ft_base) >= SLIDING * law.mu_base
                                         * c.fn_base))


def test_the_analysis_measures_a_hex_pile(piles):
    """analyse() runs on the hex pile; the response is elastic, no contact opens, closes
    or slides. (The DEM moduli against the lattice's Voigt tensor: a later test.)"""
    _, run = piles("hex")
    res, rows = analyse(run.path)
    assert res["elastic_response"] is True and res["warnings"] == []
    assert res["opened"] == res["closed"] == res["sliding_after"] == 0
    for key in ("poisson_ratio", "C22", "youngs_modulus", "poisson_ratio_frozen_network",
                "C22_frozen_network"):
        assert math.isfinite(res[key]), key
    assert len(rows) >= 3


# -- Voigt moduli of the hexagonal lattice -------------------------------------------------
def test_the_voigt_tensor_of_a_hex_lattice_is_the_closed_form():
    kn, kt = 1.27e4, 2.54e3
    branch, area = lattice.unit_cell_contacts("hex", D)
    C = moduli.voigt_tensor(branch, area, kn, kt)
    scale = C[0, 0, 0, 0]
    assert C[0, 0, 0, 0] == pytest.approx(C[1, 1, 1, 1], rel=1e-12)
    assert C[0, 0, 1, 1] + 2 * C[0, 1, 0, 1] == pytest.approx(C[0, 0, 0, 0], rel=1e-12)
    assert abs(C[0, 0, 0, 1]) < 1e-12 * scale and abs(C[1, 1, 0, 1]) < 1e-12 * scale
    hv = lattice.hex_voigt(kn, kt)
    lam, mu = math.sqrt(3) * (kn - kt) / 4, math.sqrt(3) * (kn + kt) / 4
    assert (hv.lam, hv.G) == pytest.approx((lam, mu), rel=1e-15)
    assert C[0, 0, 1, 1] == pytest.approx(lam, rel=1e-12)
    assert C[0, 1, 0, 1] == pytest.approx(mu, rel=1e-12)
    assert C[1, 1, 1, 1] == pytest.approx(hv.M, rel=1e-12)
    assert hv.nu == pytest.approx((kn - kt) / (3 * kn + kt), rel=1e-14)
    # the isotropic mean-strain formula with X = (1/A) sum L^2 = 2 sqrt(3)
    v = moduli.voigt(2 * math.sqrt(3), kn, kt)
    assert (v.K, v.G) == pytest.approx((hv.K, hv.G), rel=1e-14)


def test_the_voigt_tensor_of_the_built_lattice_is_the_closed_form():
    """The contacts of lattice.positions (c = 0, an even number of rows made periodic in
    y) give the same tensor as the unit cell."""
    kn, kt, rows = 1.27e4, 2.54e3, 6
    pos, _ = lattice.positions("hex", PER_ROW * rows, D, PER_ROW * D, 0.0)
    height = rows * D * math.sqrt(3) / 2
    box = Box(PER_ROW * D, height)
    sep = box.min_image(pos[None, :, :] - pos[:, None, :])
    i, j = np.nonzero(np.triu(np.hypot(sep[..., 0], sep[..., 1]) < D * (1 + 1e-9), 1))
    assert len(i) == 3 * len(pos)
    C = moduli.voigt_tensor(sep[i, j], box.width * height, kn, kt)
    hv = lattice.hex_voigt(kn, kt)
    assert C[1, 1, 1, 1] == pytest.approx(hv.M, rel=1e-12)
    assert C[0, 0, 1, 1] == pytest.approx(hv.lam, rel=1e-12)
    assert C[0, 1, 0, 1] == pytest.approx(hv.G, rel=1e-12)
