"""An ensemble of small piles: ``run_ensemble`` and ``diskpile reproduce``."""

import json
import math
import time

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.ensemble import (MAIN_KEYS, binned_rows, elastic_piles, mean_results,
                               run_ensemble, summarise)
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
        assert set(s) == {"mean", "std", "n"}, key
        assert s["n"] == 2, key
        assert math.isfinite(s["mean"]) and math.isfinite(s["std"]) and s["std"] >= 0, key
        vals = [stored["piles"][str(seed)][key] for seed in SEEDS]
        assert s["mean"] == pytest.approx(sum(vals) / 2)
        assert s["std"] == pytest.approx(abs(vals[0] - vals[1]) / math.sqrt(2))
    assert stored["piles"]["3"] != stored["piles"]["4"]
    assert stored["piles"]["3"]["area_fraction"] != stored["piles"]["4"]["area_fraction"]
    report = (out / "report.md").read_text()
    assert "| quantity | paper | mean +- std (n) |" in report
    assert all(f"`{key}`" in report for key in MAIN_KEYS)
    for seed in SEEDS:
        assert (out / f"seed_{seed}" / "run.h5").exists()
        assert (out / f"seed_{seed}" / "report" / "report.md").exists()


def test_results_json_keys(ensemble):
    out, _ = ensemble
    stored = json.loads((out / "results.json").read_text())
    for key in RESULTS_KEYS:
        s = stored[key]
        assert set(s) == {"mean", "std", "n"} and s["n"] == 2, key
        assert math.isfinite(s["mean"]) and math.isfinite(s["std"]), key
    assert stored["n_disks"] == {"mean": 60.0, "std": 0.0, "n": 2}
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
    assert "| quantity | paper | mean +- std (n) |" in md and "<table>" in html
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
    assert again["piles"] == summary["piles"]
    assert json.loads((out / "results.json").read_text())["piles"] == summary["piles"]
    assert {s: (out / f"seed_{s}" / "run.h5").stat().st_mtime_ns for s in SEEDS} == mtimes


def test_single_pile_has_zero_std(ensemble, small_cfg, tmp_path):
    out, summary = ensemble
    # reuse seed 3's finished run by copying its folder
    (tmp_path / "seed_3").mkdir()
    (tmp_path / "seed_3" / "run.h5").write_bytes((out / "seed_3" / "run.h5").read_bytes())
    one = run_ensemble(small_cfg, tmp_path, [3], options=OPTIONS, report=False)
    assert one["area_fraction"] == {"mean": summary["piles"]["3"]["area_fraction"],
                                    "std": 0.0, "n": 1}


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
    assert json.loads((out / "results.json").read_text())["piles"] == summary["piles"]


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
