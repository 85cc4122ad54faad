"""The estimators of the elastic constants (measure.elastic) on synthetic increments with a
known answer (measure.synthetic), on a real pile's geometry (seed 1 of the paper's
ensemble, tests/data/pile_seed1_before.npz)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from diskpile.measure import elastic, strain, synthetic
from diskpile.measure.tessellation import Tessellation

GEOMETRY = Path(__file__).parent / "data" / "pile_seed1_before.npz"
C22, NU = 1.0e4, 0.4
SLICE, MARGIN = 1.5, 1.5  # D_max, the analysis defaults


@pytest.fixture(scope="module")
def pile():
    """(pos, width, d_max, tessellation, Fields without increments, h) of the real pile."""
    g = np.load(GEOMETRY)
    pos, radius, width, d = g["pos"], g["radius"], float(g["width"]), float(g["d_max"])
    tess = Tessellation.from_points(pos, width, top_gap=float(np.max(pos[:, 1] + radius)
                                                              - pos[:, 1].max()))
    h = float(np.sum(tess.top_length * (pos[:, 1] + radius)) / tess.top_length.sum())
    y = pos[:, 1]
    w = SLICE * d
    centre = (np.arange(int(y.max() // w) + 1) + 0.5) * w
    interior = (centre >= MARGIN * d) & (centre <= h - MARGIN * d)
    inner = (y >= MARGIN * d) & (y <= h - MARGIN * d)
    zero = np.zeros(len(y))
    f = elastic.Fields(y=y, stress=np.zeros((len(y), 2)), cell_area=tess.area, e22=zero,
                       mesh_area=tess.mesh_area, uy=zero, inner=inner, slice_width=w,
                       interior=interior, d_max=d)
    return pos, width, d, tess, f, h


def truth(pile, gradient=0.0):
    _, _, d, _, _, h = pile
    # the paper's load: slope of dsigma22' = -0.069 per D_max for a 10 % reduction
    return synthetic.Truth(C22=C22, nu=NU, load=0.069 / d, h=h, gradient=gradient / d,
                           y_ref=0.5 * h)


def measure(pile, t, noise, seed):
    """(plain estimates, debiased estimates, jackknife errors) of one draw."""
    pos, width, d, tess, f0, _ = pile
    u, sig = synthetic.draw(pos, width, d, t, noise, seed, f0.inner)
    e22 = strain.symmetric(strain.delaunay_gradient(tess, u))[:, 1, 1]
    f = dataclasses.replace(f0, stress=sig, e22=e22, uy=u[:, 1])
    full, loo = elastic.replicates(f, pos[:, 0], width, elastic.column_count(width / d))
    err = elastic.jackknife(loo, full)
    return full, elastic.debias(full, err), err


NOISE_FREE = synthetic.Noise(smooth=0.0, white=0.0, stress_noise=0.0)
DRAWS = 200


def test_every_estimator_is_exact_without_noise(pile):
    full, _, _ = measure(pile, truth(pile), NOISE_FREE, 0)
    for key in ("C22", "C22_fig4_slope", "C22_reverse_regression", "C22_displacement_profile"):
        assert full[key] == pytest.approx(C22, rel=1e-3), key
    assert full["poisson_ratio"] == pytest.approx(NU, rel=1e-9)
    assert full["C12"] == pytest.approx(NU * C22, rel=1e-3)
    assert full["youngs_modulus"] == pytest.approx((1 - NU**2) * C22, rel=1e-3)
    assert full["compliance_22"] == pytest.approx(1 / C22, rel=1e-3)


@pytest.fixture(scope="module")
def draws(pile):
    """DRAWS draws with the noise measured on the paper's piles, uniform modulus."""
    t = truth(pile)
    return [measure(pile, t, synthetic.Noise(), seed) for seed in range(1, DRAWS + 1)]


def bias(draws, key, target, control_target):
    """Mean relative bias of ``key`` (debiased values) over the draws, with the linear
    part of its noise removed by the control variate S - S_true (S, the compliance, is
    linear in the strain noise and so unbiased): (mean, its standard error)."""
    x = np.array([d[1][key] / target - 1 + (d[0]["compliance_22"] - control_target)
                  / control_target for d in draws])
    return x.mean(), x.std(ddof=1) / np.sqrt(len(x))


def test_the_noise_is_the_measured_one(draws):
    """The synthetic noise has the statistics of the paper's piles (docs/precision.md):
    per-disk strain fluctuation ~0.5, one pile's C22 uncertain by ~15-25 %."""
    fluct = np.mean([d[0]["strain_fluctuation_robust"] for d in draws])
    scatter = np.std([d[0]["C22"] for d in draws]) / C22
    assert 0.4 < fluct < 0.65
    assert 0.12 < scatter < 0.3


def test_primary_estimator_is_unbiased_and_the_fig4_slope_is_not(draws):
    s = np.array([d[0]["compliance_22"] for d in draws]) * C22
    assert abs(s.mean() - 1) < 3 * s.std() / np.sqrt(len(s))
    for key, target in (("C22", C22), ("youngs_modulus", (1 - NU**2) * C22)):
        b, e = bias(draws, key, target, 1 / C22)
        assert abs(b) < 0.01 and e < 0.004, (key, b, e)
    # without the debiasing the ratio of slopes is biased by ~r^2 (+3 %)
    raw = np.mean([d[0]["C22"] for d in draws]) / C22 - 1
    assert raw > 0.015
    # the paper's Fig. 4 slope (stress regressed on the noisy slice strain): attenuated
    fig4 = np.array([d[0]["C22_fig4_slope"] for d in draws]) / C22 - 1
    assert fig4.mean() < -0.05 and fig4.mean() + 3 * fig4.std() / np.sqrt(DRAWS) < -0.05


def test_jackknife_errors_match_the_scatter_between_draws(draws):
    for key in ("C22", "poisson_ratio", "youngs_modulus"):
        vals = np.array([d[1][key] for d in draws])
        rms = np.sqrt(np.mean([d[2][key] ** 2 for d in draws]))
        assert 0.7 < rms / vals.std() < 1.3, key


def test_depth_varying_modulus(pile):
    """C22 falling by 3 % per D_max of height (stiffer at depth): the estimator recovers
    its noise-free value (the compliance of the slopes) without bias; that value is, to
    first order, C22(y_ref) / (1 + g (h - y_ref)), the local modulus near
    y* = 2 y_ref - h, not at mid-height (docs/precision.md)."""
    t = truth(pile, gradient=-0.03)
    target = measure(pile, t, NOISE_FREE, 0)[0]
    h = t.h
    # first order: dE22/dy at y_ref = S(y_ref) s (1 + g (h - y_ref)), g = C22'/C22
    first = C22 / (1 + t.gradient * (h - t.y_ref))
    assert target["C22"] == pytest.approx(first, rel=0.06)
    assert target["C22"] > 1.25 * C22
    runs = [measure(pile, t, synthetic.Noise(), seed) for seed in range(1, 121)]
    b, e = bias(runs, "C22", target["C22"], target["compliance_22"])
    assert abs(b) < 0.01 and e < 0.005
    fig4 = np.mean([r[0]["C22_fig4_slope"] for r in runs]) / target["C22_fig4_slope"] - 1
    assert fig4 < -0.04


def test_jackknife_of_a_mean_is_the_textbook_standard_error(rng):
    groups = rng.normal(3.0, 2.0, 9)
    full = {"m": groups.mean()}
    loo = [{"m": np.delete(groups, k).mean()} for k in range(9)]
    err = elastic.jackknife(loo, full)
    assert err["m"] == pytest.approx(groups.std(ddof=1) / 3, rel=1e-12)
    assert np.isnan(elastic.jackknife(loo[:1], full)["m"])


def test_debias_divides_out_the_second_order_bias():
    full = {"compliance_22": 2.0, "C22": 0.5, "C12": 0.2, "youngs_modulus": 0.4,
            "poisson_ratio": 0.4}
    out = elastic.debias(full, {"compliance_22": 0.2})
    assert out["C22"] == pytest.approx(0.5 * 0.99)
    assert out["youngs_modulus"] == pytest.approx(0.4 * 0.99)
    assert out["poisson_ratio"] == 0.4
    assert elastic.debias(full, {"compliance_22": float("nan")}) == full


def test_columns_and_column_count():
    x = np.array([-0.1, 0.0, 0.49, 0.5, 0.99, 1.0, 2.3])
    assert elastic.columns_of(x, 1.0, 2).tolist() == [1, 0, 0, 1, 1, 0, 0]
    assert elastic.column_count(25) == 4 and elastic.column_count(200) == 33
    assert elastic.column_count(5) == 2
