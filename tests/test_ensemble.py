"""An ensemble of small piles: ``run_ensemble`` and ``diskpile reproduce``."""

import json
import math
import time

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from diskpile.analysis import FACTORS, Options
from diskpile.cli.main import main
from diskpile.ensemble import (MAIN_KEYS, binned_rows, delta, elastic_piles, mean_results,
                               pooled, run_ensemble, summarise, voigt_decomposition)
from diskpile.report.figures import PROFILE_FIGURES, fig_poisson

from conftest import SMALL
from test_report import RESULTS_KEYS, assert_config_and_version, assert_report_html_valid

OPTIONS = Options(0.75, 0.75, 0.75)
SEEDS = (3, 4)


@pytest.fixture(scope="module")
def ensemble(small_cfg, tmp_path_factory):
    """Two small piles run in two worker processes."""
    out = tmp_path_factory.mktemp("ensemble")
    return out, run_ensemble(small_cfg, out, SEEDS, jobs=2, options=OPTIONS)


def test_results_json(ensemble):
    out, summary = ensemble
    stored = json.loads((out / "results.json").read_text())
    assert stored["seeds"] == list(SEEDS)
    assert set(stored["piles"]) == {"3", "4"}
    assert stored["status"] == {"3": "complete", "4": "complete"}
    assert stored["excluded"] == {}
    assert_config_and_version(stored)
    for key in MAIN_KEYS:
        s = stored[key]
        assert set(s) - {"err_rms"} == {"mean", "std", "sem", "n"}, key
        vals = [stored["piles"][str(seed)][key] for seed in SEEDS]
        if not all(math.isfinite(v) for v in vals):
            # e.g. a unilateral network that a small pile's load turns into a mechanism:
            # its NaN is not counted, and one pile has no sem
            assert s["n"] == sum(math.isfinite(v) for v in vals), key
            assert s["n"] == 2 or s["sem"] is None, key
            continue
        assert s["n"] == 2, key
        assert math.isfinite(s["mean"]) and math.isfinite(s["std"]) and s["std"] >= 0, key
        assert s["mean"] == pytest.approx(sum(vals) / 2)
        assert s["std"] == pytest.approx(abs(vals[0] - vals[1]) / math.sqrt(2))
        assert s["sem"] == pytest.approx(s["std"] / math.sqrt(2))
        if f"{key}_err" in stored["piles"]["3"]:
            errs = [stored["piles"][str(seed)][f"{key}_err"] for seed in SEEDS]
            assert s["err_rms"] == pytest.approx(math.sqrt((errs[0] ** 2 + errs[1] ** 2) / 2))
    assert stored["piles"]["3"] != stored["piles"]["4"]
    assert stored["piles"]["3"]["area_fraction"] != stored["piles"]["4"]["area_fraction"]
    report = (out / "report.md").read_text()
    assert "| quantity | paper | mean +- sem (n) | std between piles |" in report
    assert all(f"`{key}`" in report for key in MAIN_KEYS)
    for seed in SEEDS:
        assert (out / f"seed_{seed}" / "run.h5").exists()
        assert (out / f"seed_{seed}" / "report" / "report.md").exists()


def test_results_json_keys(ensemble):
    out, _ = ensemble
    stored = json.loads((out / "results.json").read_text())
    for key in RESULTS_KEYS:
        s = stored[key]
        assert set(s) - {"err_rms"} == {"mean", "std", "sem", "n"} and s["n"] == 2, key
        assert math.isfinite(s["mean"]) and math.isfinite(s["std"]), key
    assert stored["n_disks"] == {"mean": 60.0, "std": 0.0, "sem": 0.0, "n": 2}
    for seed in SEEDS:
        assert_config_and_version(stored["piles"][str(seed)])


def test_binned_profiles(ensemble):
    """Slice k of the ensemble is the mean and std of slice k of the piles."""
    out, summary = ensemble
    piles = [summary["piles"][str(s)] for s in SEEDS]
    rows = binned_rows(piles, OPTIONS.slice_dmax)
    assert rows == json.loads((out / "results.json").read_text())["slices"]
    both = [r for r in rows if r["piles"] == 2]
    assert len(both) >= 4
    for row in both:
        a, b = (next(p for p in pile["slices"] if p["y_centre_dmax"] == row["y_centre_dmax"])
                for pile in piles)
        for key in ("dsigma22", "dE22", "poisson_ratio"):
            assert row[key] == pytest.approx((a[key] + b[key]) / 2)
            assert row[f"{key}_std"] == pytest.approx(abs(a[key] - b[key]) / math.sqrt(2))
    heights = [r["y_centre_dmax"] for r in rows]
    assert heights == sorted(heights)
    np.testing.assert_allclose(np.diff(heights) % OPTIONS.slice_dmax, 0, atol=1e-9)
    header = (out / "slices.csv").read_text().splitlines()[0].split(",")
    assert {"dsigma22", "dsigma22_std", "piles", "interior"} <= set(header)


def test_ensemble_figures_and_report(ensemble):
    """The profile figures with +-1 std bands, in report.md and report.html beside the
    table."""
    out, summary = ensemble
    piles = [summary["piles"][str(s)] for s in SEEDS]
    fig = fig_poisson(mean_results(piles), binned_rows(piles, OPTIONS.slice_dmax))
    assert any(isinstance(c, PolyCollection) for c in fig.axes[0].collections)
    single = fig_poisson(piles[0], piles[0]["slices"])
    assert not any(isinstance(c, PolyCollection) for c in single.axes[0].collections)
    assert_report_html_valid(out, PROFILE_FIGURES)
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    assert "| quantity | paper | mean +- sem (n) | std between piles |" in md and "<table>" in html
    for name in PROFILE_FIGURES:
        assert f"](figures/{name}.png)" in md
        assert f"alt='{name}'" in html
    assert "Ensemble of 2 piles" in md
    for seed in SEEDS:
        assert f"(seed_{seed}/report/report.md)" in md
        assert f"href='seed_{seed}/report/report.html'" in html
        assert (out / f"seed_{seed}" / "report" / "report.html").exists()
    mean = summary["poisson_ratio"]
    assert f"{mean['mean']:.4g} +- {mean['std']:.2g}" in " ".join(
        t.get_text() for t in fig.axes[0].get_legend().get_texts())


def test_rerun_reuses_finished_piles(ensemble, small_cfg):
    out, summary = ensemble
    mtimes = {s: (out / f"seed_{s}" / "run.h5").stat().st_mtime_ns for s in SEEDS}
    t0 = time.perf_counter()
    again = run_ensemble(small_cfg, out, SEEDS, jobs=1, options=OPTIONS)
    assert time.perf_counter() - t0 < 15
    assert same(again["piles"], summary["piles"])
    assert same(json.loads((out / "results.json").read_text())["piles"], summary["piles"])
    assert {s: (out / f"seed_{s}" / "run.h5").stat().st_mtime_ns for s in SEEDS} == mtimes


def test_single_pile_has_zero_std(ensemble, small_cfg, tmp_path):
    out, summary = ensemble
    # reuse seed 3's finished run by copying its folder
    (tmp_path / "seed_3").mkdir()
    (tmp_path / "seed_3" / "run.h5").write_bytes((out / "seed_3" / "run.h5").read_bytes())
    one = run_ensemble(small_cfg, tmp_path, [3], options=OPTIONS, report=False)
    assert one["area_fraction"] == {"mean": summary["piles"]["3"]["area_fraction"],
                                    "std": 0.0, "sem": None, "n": 1}
    # one elastic pile: the sem is undefined, said in one line, and no table cell is NaN
    report = (tmp_path / "report.md").read_text()
    assert report.count("sem undefined: 1 elastic pile (an ensemble needs 2).") == 1
    table = [line for line in report.splitlines() if line.startswith("| `")]
    assert table and all("nan" not in line.lower() for line in table)
    assert "0.8 (n = 1, sem undefined)" in report or "(n = 1, sem undefined)" in report


def test_bad_arguments(small_cfg, tmp_path):
    with pytest.raises(ValueError, match="at least one seed"):
        run_ensemble(small_cfg, tmp_path, [])
    with pytest.raises(ValueError, match="jobs"):
        run_ensemble(small_cfg, tmp_path, [1], jobs=0)


def test_cli(ensemble, capsys):
    out, summary = ensemble
    assert main(["reproduce", str(SMALL), "--seeds", "2", "--first-seed", "3", "--jobs", "2",
                 "--slice-dmax", "0.75", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "report.md" in printed and "poisson_ratio_frozen_network" in printed
    assert same(json.loads((out / "results.json").read_text())["piles"], summary["piles"])


def same(a, b) -> bool:
    """Equal as JSON (NaN equal to NaN)."""
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_cli_zero_seeds(tmp_path, capsys):
    assert main(["reproduce", str(SMALL), "--seeds", "0", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("diskpile: error: --seeds")


def test_partly_plastic_piles_are_left_out_of_the_statistics():
    """A pile whose gravity change opened or closed many contacts (seen: seed 5 of the
    paper ensemble, E' = 41 against 6,000-12,000 for the others) is listed, not averaged."""
    piles = {1: {"youngs_modulus": 8000.0, "elastic_response": True, "warnings": []},
             5: {"youngs_modulus": 41.0, "elastic_response": False,
                 "warnings": ["response not elastic: 13 contacts opened"]},
             7: {"youngs_modulus": 9000.0, "elastic_response": True, "warnings": []}}
    kept, excluded = elastic_piles(piles)
    assert [p["youngs_modulus"] for p in kept] == [8000.0, 9000.0]
    assert excluded == {"5": "response not elastic: 13 contacts opened"}
    assert summarise(kept)["youngs_modulus"]["mean"] == 8500.0
    # all plastic: nothing better to average, all kept
    kept, excluded = elastic_piles({5: piles[5]})
    assert len(kept) == 1 and excluded == {}


def test_pooled_moduli_from_the_mean_compliance():
    """C22 = 1 / <S> and E' = (1 - <nu>^2) C22, with delta-method sems; the mean of 1 / S
    over noisy piles is biased high by ~cv^2, the pooled value is not."""
    rng = np.random.default_rng(7)
    s = 1e-4 * (1 + 0.25 * rng.standard_normal(400))
    nu = 0.4 + 0.05 * rng.standard_normal(400)
    piles = [{"compliance_22": a, "poisson_ratio": b} for a, b in zip(s, nu)]
    p = pooled(piles)
    assert p["C22"]["value"] == pytest.approx(1 / s.mean())
    assert p["C22"]["sem"] == pytest.approx(1 / s.mean() * s.std(ddof=1) / 20 / s.mean())
    assert p["youngs_modulus"]["value"] == pytest.approx((1 - nu.mean() ** 2) / s.mean())
    assert abs(p["C22"]["value"] / 1e4 - 1) < 3 * p["C22"]["sem"] / 1e4
    assert np.mean(1 / s) / 1e4 - 1 > 0.04          # the naive mean of the ratios
    one = pooled(piles[:1])
    assert one["C22"]["sem"] is None and one["youngs_modulus"]["n"] == 1
    assert pooled([{"area_fraction": 0.8}]) == {}


def test_delta_method_is_exact_for_a_mean_and_matches_the_ratio_formula():
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 0.3, (50, 2)) + np.array([0.0, 3.0])
    m = delta(x, lambda v: v[0])
    assert m["value"] == pytest.approx(x[:, 0].mean())
    assert m["sem"] == pytest.approx(x[:, 0].std(ddof=1) / math.sqrt(50), rel=1e-6)
    r = delta(x, lambda v: v[0] / v[1])
    a, b = x.mean(0)
    lin = x[:, 0] / b - a * x[:, 1] / b**2
    assert r["sem"] == pytest.approx(lin.std(ddof=1) / math.sqrt(50), rel=1e-5)
    assert delta(x[:1], lambda v: v[0])["sem"] is None


def test_voigt_decomposition_multiplies_back_to_the_pooled_ratio():
    rng = np.random.default_rng(5)
    piles = []
    for _ in range(30):
        s = 1e-4 * (1 + 0.2 * rng.standard_normal())
        piles.append({"youngs_modulus_voigt": 1.35e4, "compliance_22": s,
                      "poisson_ratio": 0.43, "compliance_22_frozen_network": 0.85 * s,
                      "poisson_ratio_frozen_network": 0.40,
                      "compliance_22_frozen_network_unilateral": 0.95 * s,
                      "poisson_ratio_frozen_network_unilateral": 0.41})
    piles.append(dict(piles[0], compliance_22_frozen_network_unilateral=float("nan")))
    p = pooled(piles)
    d = voigt_decomposition(piles)
    assert d["voigt_to_frozen_network"]["n"] == 30 and p["ratio_voigt_to_measured"]["n"] == 31
    prod = math.prod(d[k]["value"] for k in FACTORS)
    assert prod == pytest.approx(pooled(piles[:30])["ratio_voigt_to_measured"]["value"])
    assert d["frozen_network_to_unilateral"]["value"] == pytest.approx(
        (1 - 0.40**2) / 0.85 / ((1 - 0.41**2) / 0.95))
    # the same factor on every pile: no scatter in the ratio
    assert d["frozen_network_to_unilateral"]["sem"] == pytest.approx(0, abs=1e-9)
    assert sum(d[f"share_{k}"]["value"] for k in FACTORS) == pytest.approx(1.0)
    assert p["ratio_measured_to_frozen_network"]["value"] == pytest.approx(
        (1 - 0.43**2) / (1 - 0.40**2) * 0.85)
    assert voigt_decomposition([{"area_fraction": 0.8}]) == {}


def test_unload_cycles_of_an_ensemble(ensemble, small_cfg, monkeypatch):
    """run_ensemble(unload=True) reuses the piles, runs each pile's cycles at the default
    factors (here two of them: the incremental reload from 50 % takes a minute a pile),
    summarises them per factor (medians with errors, the onsets) into unload.json and
    unload.png, and reports them in the section "Unloading"."""
    from diskpile import unload

    few = (0.99, 0.7)
    real = unload.run_ensemble

    def two_factors(*args, **kwargs):
        assert "factors" not in kwargs and len(args) < 5     # the ensemble's: the defaults
        return real(*args, **kwargs, factors=few)

    monkeypatch.setattr(unload, "run_ensemble", two_factors)
    out, _ = ensemble
    summary = run_ensemble(small_cfg, out, SEEDS, jobs=2, options=OPTIONS, unload=True)
    sweep = json.loads((out / unload.FILE).read_text())
    assert [s["factor"] for s in sweep["steps"]] == list(few)
    first = sweep["steps"][0]
    assert first["ratio_secant_to_frozen_network"]["n"] == len(SEEDS)
    assert first["dissipated_energy_over_elastic"]["median"] == pytest.approx(1.0, abs=0.05)
    assert first["ratio_secant_incremental_to_dem"]["n"] == len(SEEDS)
    for key in ("onset_dissipation", "incremental_breakdown"):
        assert set(sweep[key]) >= {"mean", "sem", "n", "never"}
    assert set(sweep["prediction"]) == set(unload.PREDICTORS)
    assert summary["unload"]["piles"] == len(SEEDS) and summary["unload"]["mode"] == "step"
    assert (out / "unload.png").exists() and (out / "unload_contacts.png").exists()
    for s in SEEDS:
        assert (out / f"seed_{s}" / "unload" / unload.FILE).exists()
    assert "## Unloading (steps)" in (out / "report.md").read_text()
    assert "<h2>Unloading (steps)</h2>" in (out / "report.html").read_text()
