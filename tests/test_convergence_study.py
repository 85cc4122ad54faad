"""The convergence study's pure functions (studies/convergence.py) on synthetic piles: no
simulation runs here."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from diskpile import config

_PATH = Path(__file__).resolve().parent.parent / "studies" / "convergence.py"
_spec = importlib.util.spec_from_file_location("convergence_study", _PATH)
conv = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(conv)


def _piles(n, mean, std, seed, key="youngs_modulus", **extra):
    """{seed: results} of n piles with ``key`` drawn from N(mean, std), seeds 1..n."""
    draws = np.random.default_rng(seed).normal(mean, std, n)
    return {str(s): {key: float(v), "elastic_response": True, **extra}
            for s, v in zip(range(1, n + 1), draws)}


def test_width_config_scales_the_paper_pile_at_its_height():
    base = config.load(_PATH.parent.parent / "configs" / "paper.toml")
    for w, n in zip((25, 50, 100, 200), (495, 990, 1980, 3960)):
        cfg = conv.width_config(base, w)
        assert (cfg.particles.n, cfg.box.width_dmax, cfg.deposition.per_layer) == (n, w, w)
        assert cfg.particles.n / cfg.deposition.per_layer == pytest.approx(19.8)
        assert cfg.contact == base.contact and cfg.particles.diameters == base.particles.diameters
    assert [conv.default_seeds(w) for w in (25, 50, 100, 200)] == [64, 32, 16, 8]


def test_stats_match_numpy_and_sem_is_undefined_below_two():
    vals = np.random.default_rng(3).normal(5.0, 2.0, 40)
    s = conv.stats(vals)
    assert s["n"] == 40
    assert s["mean"] == pytest.approx(vals.mean(), rel=1e-14)
    assert s["std"] == pytest.approx(vals.std(ddof=1), rel=1e-14)
    assert s["sem"] == pytest.approx(vals.std(ddof=1) / math.sqrt(40), rel=1e-14)
    one = conv.stats([7.0])
    assert one == {"mean": 7.0, "std": None, "sem": None, "n": 1}
    assert conv.stats([]) == {"mean": None, "std": None, "sem": None, "n": 0}
    assert conv.fmt_pm(one) == "7 +- undefined (n = 1)"
    assert conv.fmt_std(one) == "undefined (n = 1)"
    assert conv.fmt_pm(conv.stats([])) == "undefined (n = 0)"


def test_agreement_is_the_difference_in_combined_sem():
    a = {"mean": 10.0, "sem": 3.0, "n": 4}
    b = {"mean": 6.0, "sem": 4.0, "n": 9}
    assert conv.agreement(a, b) == pytest.approx(0.8)
    assert conv.agreement(b, a) == pytest.approx(-0.8)
    assert conv.agreement(a, {"mean": 6.0, "sem": None, "n": 1}) is None
    assert conv.agreement({"mean": 1.0, "sem": 0.0, "n": 2},
                          {"mean": 1.0, "sem": 0.0, "n": 2}) is None


def test_elastic_excludes_plastic_piles_without_fallback():
    piles = {"10": {"elastic_response": True, "x": 1.0}, "2": {"elastic_response": False},
             "3": {"x": 2.0}}
    kept, out = conv.elastic(piles)
    assert [s for s, _ in kept] == [3, 10]  # seed order, a pile without the flag kept
    assert out == [2]
    assert conv.elastic({"1": {"elastic_response": False}}) == ([], [1])


def test_values_skip_missing_nonfinite_and_bool():
    piles = [{"k": 1.0}, {"k": float("nan")}, {}, {"k": True}, {"k": "2"}, {"k": np.float64(3)}]
    assert conv.values(piles, "k").tolist() == [1.0, 3.0]


def test_size_rows_take_the_first_n_seeds_and_sem_falls_as_inverse_sqrt_n():
    sd = 500.0
    piles = _piles(64, 8000.0, sd, seed=11, poisson_ratio=0.4)
    rows = conv.size_rows(piles)
    # ratio_measured_to_frozen_network is in no pile: skipped, not an error
    assert sorted({r["key"] for r in rows}) == ["poisson_ratio", "youngs_modulus"]
    e = [r for r in rows if r["key"] == "youngs_modulus"]
    assert [r["seeds"] for r in e] == [2, 4, 8, 16, 32, 64]
    for r in e:
        vals = np.array([piles[str(s)]["youngs_modulus"] for s in range(1, r["seeds"] + 1)])
        assert r["n"] == r["elastic"] == r["seeds"]
        assert r["mean"] == pytest.approx(vals.mean(), rel=1e-13)
        assert r["sem"] == pytest.approx(vals.std(ddof=1) / math.sqrt(r["seeds"]), rel=1e-12)
    # sem sqrt(n) is the sample std, within 4 of its own standard errors
    # (sd / sqrt(2 (n - 1))) of the drawn sd from n = 16 on: the sem falls as 1/sqrt(n)
    for r in e[3:]:
        assert abs(r["sem"] * math.sqrt(r["n"]) - sd) < 4 * sd / math.sqrt(2 * (r["n"] - 1))
    assert e[-1]["mean"] == pytest.approx(8000.0, abs=4 * sd / 8)
    # a constant key: std and sem 0 up to rounding (defined, not None)
    nu = [r for r in rows if r["key"] == "poisson_ratio"]
    assert all(r["std"] == pytest.approx(0, abs=1e-15) and r["sem"] is not None for r in nu)


def test_size_rows_drop_plastic_piles_and_add_the_whole_ensemble():
    piles = _piles(5, 1.0, 0.1, seed=2)
    piles["2"]["elastic_response"] = False
    rows = conv.size_rows(piles, keys=("youngs_modulus",))
    assert [(r["seeds"], r["elastic"], r["n"], r["excluded"]) for r in rows] == \
        [(2, 1, 1, [2]), (4, 3, 3, [2]), (5, 4, 4, [2])]
    assert rows[0]["sem"] is None and rows[0]["mean"] == piles["1"]["youngs_modulus"]
    assert "undefined (n = 1)" in "\n".join(conv.size_table(rows))


def test_width_rows_stats_errors_and_z():
    by_width = {25: _piles(16, 100.0, 10.0, seed=1, C22=5.0),
                50: _piles(8, 100.0, 10.0 / math.sqrt(2), seed=2),
                100: _piles(1, 130.0, 1.0, seed=3)}
    for p in by_width[50].values():
        p["youngs_modulus_err"] = 6.0
    by_width[50]["9"] = {"youngs_modulus": 1.0, "elastic_response": False}
    rows = conv.width_rows(by_width)
    assert [(r["key"], r["width"]) for r in rows] == [
        ("youngs_modulus", 25), ("youngs_modulus", 50), ("youngs_modulus", 100),
        ("C22", 25), ("C22", 50), ("C22", 100)]
    r25, r50, r100 = rows[:3]
    assert (r50["piles"], r50["elastic"], r50["n"]) == (9, 8, 8)
    v25 = conv.values(list(by_width[25].values()), "youngs_modulus")
    v50 = conv.values([p for p in by_width[50].values() if p["elastic_response"]],
                      "youngs_modulus")
    z = (v50.mean() - v25.mean()) / math.hypot(v50.std(ddof=1) / math.sqrt(8),
                                               v25.std(ddof=1) / 4)
    assert r50["z"] == pytest.approx(z, rel=1e-12)
    assert r25["z"] is None and r100["z"] is None and r100["sem"] is None
    assert (r50["err_mean"], r50["err_n"]) == (6.0, 8)
    assert r25["err_mean"] is None and r25["err_n"] == 0
    # C22 only at 25 D_max: the other widths have n = 0, not NaN
    c = rows[3:]
    assert c[0]["n"] == 16 and c[0]["std"] == pytest.approx(0, abs=1e-14)
    assert c[1]["n"] == 0 and c[1]["mean"] is None
    table = "\n".join(conv.width_table(rows, 25))
    assert "nan" not in table.lower()
    assert "undefined (n = 1)" in table and "reference" in table
    assert conv.fmt_z(r100, 25) == "undefined (n = 1)"


def test_markdown_never_prints_nan():
    by_width = {25: _piles(3, 1.0, 0.1, seed=5), 50: _piles(1, 1.0, 0.1, seed=6)}
    study = {"reference_width": 25, "command": "python studies/convergence.py",
             "date": "2000-01-01T00:00:00+00:00", "version": "0", "dt": 3.16e-6,
             "layers": 19.8, "machine": conv.machine(), "keys": ["youngs_modulus"],
             "missing_keys": ["C22"], "excluded": {"25": [], "50": []},
             "timing": [{"width": 25, "disks": 495, "piles": 3, "elastic": 3,
                         "wall_s": 1.0, "piles_wall_s": 3.0}],
             "ensemble_size": conv.size_rows(by_width[25]),
             "width": conv.width_rows(by_width)}
    text = conv.markdown(study, {"ensemble": "figures/a.png", "width": "figures/b.png"})
    assert "nan" not in text.lower()
    assert "undefined (n = 1)" in text and "skipped): C22" in text


def test_combined_rows_weight_by_inverse_variance():
    rows = [{"key": "E", "width": 25, "mean": 10.0, "sem": 1.0, "n": 64},
            {"key": "E", "width": 50, "mean": 12.0, "sem": 2.0, "n": 32},
            {"key": "E", "width": 100, "mean": 5.0, "sem": None, "n": 1},
            {"key": "nu", "width": 25, "mean": 0.4, "sem": 0.01, "n": 64}]
    (row,) = conv.combined_rows(rows)
    assert row["key"] == "E" and row["widths"] == [25, 50] and row["n"] == 96
    assert row["mean"] == pytest.approx((10 / 1 + 12 / 4) / (1 + 1 / 4))
    assert row["sem"] == pytest.approx(1 / math.sqrt(1.25))
    assert row["chi2"] == pytest.approx((10 - row["mean"]) ** 2 + (12 - row["mean"]) ** 2 / 4)
    assert row["dof"] == 1
    assert "chi2 / dof" in conv.combined_table([row])[0]
