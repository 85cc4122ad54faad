"""An ensemble of small piles: ``run_ensemble`` and ``diskpile reproduce``."""

import json
import math
import time

import pytest

from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.ensemble import MAIN_KEYS, run_ensemble

from conftest import SMALL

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
    assert "[particles]" in stored["config"] and stored["version"]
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
