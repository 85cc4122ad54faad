"""Unloading-reloading cycles (diskpile.unload): elastic inside, irreversible beyond."""

from __future__ import annotations

import json

import pytest

from diskpile import unload
from diskpile.analysis import Options
from diskpile.cli.main import main

#: the 60-disk test pile is 5 diameters tall: half-width slices, half-width margins
SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)


@pytest.fixture(scope="module")
def cycles(reference, tmp_path_factory):
    """The cycles of 1 % and 50 %, the incremental path followed down only (its reload
    from 50 % is ~60 s of the sweep's ~70; the ramps below take the path both ways)."""
    out = tmp_path_factory.mktemp("unload")
    return out, unload.sweep(reference.path, out, [0.99, 0.5], options=SMALL_PILE,
                             incremental_reload=False, quiet=True)


def test_a_small_unloading_is_elastic(cycles):
    """1 %: no contact changes, the reload brings the pile back (mean vertical displacement
    left: < 5 % of the unloading's; measured 0.3 %), the cycle dissipates only what its two
    step changes must (ratio 1 +- 0.05; measured 1.003), and the secant modulus is the
    frozen network's (10 %, the estimator's precision on a 5 D_max pile; measured 2 %)."""
    _, r = cycles
    s = r["steps"][0]
    assert s["factor"] == 0.99 and s["opened"] == s["closed"] == s["sliding"] == 0
    assert abs(s["residual_fraction"]) < 0.05
    assert s["dissipated_energy_over_elastic"] == pytest.approx(1.0, abs=0.05)
    assert s["secant_modulus"] == pytest.approx(s["secant_modulus_frozen_network"], rel=0.1)


def test_a_large_unloading_is_not(cycles):
    """50 %: contacts open, the reload leaves a residual displacement (measured 16 % of the
    unloading's), the cycle dissipates more than its steps (measured 1.32), the secant
    modulus falls below the network's (measured 0.65), and the onset lies between."""
    _, r = cycles
    s = r["steps"][1]
    assert s["opened"] > 0
    assert abs(s["residual_fraction"]) > 0.1
    assert s["dissipated_energy_over_elastic"] > 1.1
    assert s["secant_modulus"] < 0.8 * s["secant_modulus_frozen_network"]
    assert 0.01 < r["onset"] < 0.5 and 0.01 < r["onset_dissipation"] < 0.5


def test_the_sweep_is_reused_and_written(cycles, reference):
    out, r = cycles
    text = json.dumps(r["steps"])          # NaN (a failed unilateral solve) != NaN
    assert json.dumps(json.loads((out / unload.FILE).read_text())["steps"]) == text
    runs = [out / f"f_{f}" / leg / "run.h5" for f in ("0.99", "0.5")
            for leg in ("unload", "reload")]
    stamps = [p.stat().st_mtime_ns for p in runs]
    again = unload.sweep(reference.path, out, [0.99, 0.5], options=SMALL_PILE,
                         incremental_reload=False, quiet=True)
    assert json.dumps(again["steps"]) == text
    assert [p.stat().st_mtime_ns for p in runs] == stamps      # reused, not run again


@pytest.fixture(scope="module")
def ramps(reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("unload_ramp")
    return out, unload.sweep(reference.path, out, [0.99, 0.7], mode="ramp", options=SMALL_PILE,
                             quiet=True)


def test_a_slow_cycle_follows_the_incremental_quasi_static_path(ramps):
    """Gravity changed by ramps of 0.05 s: a 1 % cycle dissipates nothing beyond its
    reversible part, which for a ramp is 0 (< 0.02; measured 0.003); at 30 % the DEM's
    mean strain conjugate to the load is the incremental path's within 1 % (measured
    0.09 %) where the frozen network's misses it by > 5 % (measured 6.6 %), the same
    contact opens, the secant moduli agree within 2 % (measured 0.03 %) and the cycle
    dissipates what the path's sliding does (within 0.01 of the increment's elastic
    energy; measured 0.029 and 0.031)."""
    out, r = ramps
    assert r["mode"] == "ramp" and r["dissipation_baseline"] == 0.0
    small, large = r["steps"]
    assert abs(small["dissipated_energy_over_elastic"]) < 0.02
    assert large["load_strain_incremental"] == pytest.approx(large["load_strain"], rel=0.01)
    assert abs(large["load_strain_frozen_network"] / large["load_strain"] - 1) > 0.05
    assert large["opened"] == large["opened_incremental"] == 1
    assert large["secant_modulus_incremental"] == pytest.approx(large["secant_modulus"],
                                                                rel=0.02)
    assert large["dissipated_energy_over_elastic_incremental"] == pytest.approx(
        large["dissipated_energy_over_elastic"], abs=0.01)
    assert r["incremental"]["breakdown"] is None       # the path reaches 30 % on this pile
    assert (out / "unload.png").exists() and (out / "unload_contacts.png").exists()


def test_the_onset_has_its_bracket_and_error(cycles):
    """The onset lies in its bracket of factors, its error the bracket's width / sqrt(12)."""
    _, r = cycles
    for key in ("onset", "onset_dissipation"):
        lo, hi = r[f"{key}_bracket"]
        assert lo <= r[key] <= hi
        assert r[f"{key}_err"] == pytest.approx((hi - lo) / 12 ** 0.5)


def test_onset_interpolates_and_says_none():
    steps = [{"unloading": 0.01, "residual_fraction": 0.01},
             {"unloading": 0.1, "residual_fraction": 0.09}]
    assert unload.onset(steps, 0.05) == pytest.approx(0.055)
    assert unload.onset(steps, 0.5) is None and unload.onset_bracket(steps, 0.5) is None
    assert unload.onset_bracket(steps, 0.05) == [0.01, 0.1]
    assert unload.onset([{"unloading": 0.1}], 0.05) != unload.onset([{"unloading": 0.1}], 0.05)


@pytest.mark.parametrize("factors, extra, message", [
    ("0.9,0.95", [], "must be strictly decreasing"),
    ("0.9,0", [], "must lie in (0, 1)"),
    ("1.2", [], "must lie in (0, 1)"),
    ("0.9,x", [], "expected comma-separated numbers"),
    ("0.9", ["--mode", "ramp", "--ramp-time", "-1"], "--ramp-time must be >= 0"),
])
def test_bad_factors_are_one_line_errors(reference, tmp_path, capsys, factors, extra,
                                         message):
    rc = main(["unload", str(reference.path), "--factors", factors, "--out",
               str(tmp_path / "u"), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "u").exists()


def test_a_run_without_a_before_state_is_refused(reference, tmp_path, capsys):
    """A run file of the deposition alone: one line naming the file, exit 2."""
    from diskpile.runfile import write_run

    st = reference.stages["deposited"]
    path = tmp_path / "dep" / "run.h5"
    path.parent.mkdir()
    write_run(path, status="complete", config=reference.config, seed=3,
              progress={"stage": None, "results": {}}, stages={"deposited": (st.state, st.attrs)},
              diagnostics={})
    rc = main(["unload", str(path), "--factors", "0.9", "--out", str(tmp_path / "u")])
    err = capsys.readouterr().err
    assert rc == 2 and "no stage 'before'" in err and str(path) in err


def test_predict_finds_a_linear_law_and_not_noise():
    """On synthetic piles whose onset is 0.02 + 0.5 x mobilised fraction, the fit recovers
    the law and its leave-one-out error is far below the onsets' spread; the weak fraction,
    drawn independently, predicts nothing (loo error >= its spread)."""
    import numpy as np

    rng = np.random.default_rng(4)
    piles = []
    for _ in range(12):
        m, w = rng.uniform(0.05, 0.2), rng.uniform(0.2, 0.4)
        piles.append({"predictors": {"mobilised_fraction": m, "weak_fraction": w},
                      "onset_dissipation": 0.02 + 0.5 * m + rng.normal(0, 0.002)})
    piles.append({"predictors": {"mobilised_fraction": 0.1, "weak_fraction": 0.3},
                  "onset_dissipation": None})          # never reaches it: left out
    got = unload.predict(piles)
    m = got["mobilised_fraction"]
    assert m["n"] == 12 and m["slope"] == pytest.approx(0.5, rel=0.05)
    assert m["loo_rms"] < 0.2 * m["spread"] and m["r"] > 0.95
    w = got["weak_fraction"]
    assert w["loo_rms"] > 0.9 * w["spread"]


def test_rest_state_predictors_are_fractions(cycles):
    _, r = cycles
    p = r["predictors"]
    assert 0.0 <= p["mobilised_fraction"] <= 1.0 and 0.0 <= p["weak_fraction"] <= 1.0
    assert p["incremental_breakdown"] != p["incremental_breakdown"]   # NaN: none to 50 %


def test_the_pile_report_has_the_unloading_section(reference, cycles, tmp_path):
    """``diskpile report`` of a run with ``unload/`` beside it (as ``diskpile unload --out
    RUN_DIR/unload`` writes; here the sweep of ``cycles``) has the section "Unloading"
    with one row per factor."""
    import shutil

    from diskpile.report import write_report

    pile = tmp_path / "pile"
    pile.mkdir()
    shutil.copy(reference.path, pile / "run.h5")
    shutil.copytree(cycles[0], pile / "unload")
    paths = write_report(pile / "run.h5", pile / "report", SMALL_PILE)
    md = paths["markdown"].read_text()
    assert "## Unloading (steps)" in md and "| 1 % |" in md and "| 50 % |" in md
    assert "![unloading](../unload/unload.png)" in md
    assert "![contact changes](../unload/unload_contacts.png)" in md
    assert "<h2>Unloading (steps)</h2>" in paths["html"].read_text()
