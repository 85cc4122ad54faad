"""The analysis of a run: consistency of the measured increments, fits and predictions."""

from __future__ import annotations

import json

import pytest

from diskpile.analysis import Options, analyse
from diskpile.cli.main import main

#: the 60-disk test pile is 5 diameters tall: half-width slices, half-width margins
SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)


@pytest.fixture(scope="module")
def analysed(reference):
    return analyse(reference, SMALL_PILE)


def test_increments_are_consistent(analysed):
    r, rows = analysed
    # less gravity: compression relaxes, stress increments fall off towards the top
    assert r["slope_dsigma22"] < 0 and r["slope_dsigma11"] < 0 and r["slope_dE22"] < 0
    # the stress slope follows the weight of the disks above (continuum), within the
    # sampling of a 5-diameter pile
    assert r["slope_dsigma22"] == pytest.approx(r["slope_dsigma22_continuum"], rel=0.25)
    # the method of planes carries the weight above exactly: same slope as the cells
    assert r["slope_dsigma22_planes"] == pytest.approx(r["slope_dsigma22"], rel=0.2)
    # slice by slice, the coarse-grained slab stress (momentum balance exact, no cells)
    # carries the weight above within 2 % (what the relaxation leaves: its rest rule),
    # the per-disk cells do not (a disk belongs wholly to the slice of its centre)
    assert r["slice_deviation_dsigma22_cg_to_weight"] < 0.02 \
        < r["slice_deviation_dsigma22_cells_to_weight"]
    for row in rows:
        if row["interior"]:
            assert row["dsigma22_cg"] == pytest.approx(row["dsigma22_weight"], rel=0.02)
    # strain: primary, the 1/2-corrected Voronoi sum and the displacement profile agree;
    # the paper's printed formula is about -2 times the primary definition
    assert r["slope_dE22_voronoi"] == pytest.approx(r["slope_dE22"], rel=0.05)
    # the profile's slope is a second derivative of u_y, sampled by ~40 interior disks:
    # over seeds 1-8 of this pile it is 0.69-1.54 times the primary slope, so only its sign
    # and size are held here (the exact agreement is tested on prescribed fields)
    assert 0.5 < r["slope_dE22_displacement_profile"] / r["slope_dE22"] < 2.0
    assert -2.3 < r["slope_dE22_paper_formula"] / r["slope_dE22"] < -1.7
    # moduli: E from its definition; the correct Voigt bound lies above, and the paper's
    # literal formula is exactly half of it
    assert r["youngs_modulus"] == pytest.approx((1 - r["poisson_ratio"]**2) * r["C22"])
    # the relaxation and the frozen network's linear solve are the same elastic response
    # (seeds 2, 3, 6, 7, 8 of this pile, no contact opened: 1-12 % apart); the mean-strain
    # (Voigt) estimate bounds homogeneous deformations only, not these slice fits of a
    # 60-disk pile (seed 3: E' 12231 against Voigt 10880), so it is not held here
    assert r["youngs_modulus_frozen_network"] == pytest.approx(r["youngs_modulus"], rel=0.15)
    assert r["youngs_modulus_voigt_paper_formula"] * 2 == pytest.approx(
        r["youngs_modulus_voigt"], rel=0.25)   # same X only for the isotropic estimate
    assert r["poisson_ratio_voigt"] == pytest.approx(0.25)
    assert r["poisson_ratio_uniform_stress"] == pytest.approx(0.5)
    assert r["opened"] == 0 and r["closed"] == 0
    assert len(rows) >= 5 and sum(row["interior"] for row in rows) >= 3


def test_units_are_the_papers(analysed, reference):
    r, _ = analysed
    # stress unit m g / l with m = areal density * (1 cm)^2
    assert "0.636 N/m" in r["units"]["stress"]
    assert r["youngs_modulus_si"] == pytest.approx(r["youngs_modulus"] * 0.636, rel=1e-9)
    si = r["si"]
    assert si["C22_N_per_m"] == pytest.approx(r["C22"] * 0.636, rel=1e-9)
    assert si["slope_dsigma22_N_per_m2"] == pytest.approx(r["slope_dsigma22"] * 0.636 / 0.008)
    assert si["slope_dE22_per_m"] == pytest.approx(r["slope_dE22"] / 0.008)
    ratios = r["ratios_prediction_to_measured"]
    assert ratios["voigt"]["youngs_modulus"] == pytest.approx(r["ratio_voigt_to_measured"])
    assert set(ratios) == {"frozen_network", "voigt", "voigt_paper_formula", "uniform_stress"}


def test_cli_writes_json_and_csv(reference, tmp_path, capsys):
    assert main(["analyse", str(reference.path), "--out", str(tmp_path),
                 "--slice-dmax", "0.75"]) == 0
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert data["n_disks"] == 60
    lines = (tmp_path / "slices.csv").read_text().splitlines()
    assert lines[0].startswith("y_centre_dmax,") and len(lines) >= 6
    assert "youngs_modulus" in capsys.readouterr().out


def test_analyse_refuses_a_run_without_both_states(reference, tmp_path, capsys):
    from diskpile.runfile import write_run

    st = reference.stages["deposited"]
    path = write_run(tmp_path / "dep.h5", status="complete", config=reference.config,
                     seed=3, progress={}, stages={"deposited": (st.state, st.attrs)},
                     diagnostics={})
    assert main(["analyse", str(path), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no stage 'before'" in err[0]
    assert main(["analyse", str(reference.path), "--slice-dmax", "-1"]) == 2


def test_theory_command_prints_the_ladder(reference, capsys):
    """Every rung in the ladder's order, each row's E' the results' value."""
    from diskpile.cli.theory import LADDER

    assert main(["theory", str(reference.path), "--slice-dmax", "0.75"]) == 0
    lines = capsys.readouterr().out.splitlines()
    r, _ = analyse(reference, Options(0.75, 0.75, 0.75))
    rows = [next(ln for ln in lines if ln.startswith(label)) for label, _ in LADDER]
    assert [lines.index(x) for x in rows] == sorted(lines.index(x) for x in rows)
    for (label, tail), row in zip(LADDER, rows):
        e = float(row[len(label):].split()[3 if f"poisson_ratio{tail}_err" in r else 1])
        assert e == pytest.approx(r[f"youngs_modulus{tail}"], rel=1e-3), label


def test_plastic_response_is_flagged(reference):
    from diskpile.analysis import Options

    r, _ = analyse(reference, SMALL_PILE)
    assert r["elastic_response"] and r["warnings"] == []
    strict = Options(0.75, 0.75, 0.75, max_changed_fraction=-1.0)
    r, _ = analyse(reference, strict)
    assert not r["elastic_response"]
    assert r["warnings"][0].startswith("response not elastic: 0 contacts opened")


def test_too_few_interior_slices_name_the_options(reference, capsys):
    # the 60-disk pile is 5.4 D_max tall: 1.5 D_max slices with one-slice margins leave 2
    assert main(["analyse", str(reference.path), "--out", "/nonexistent-never-written"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "interior slice" in err and "--slice-dmax" in err and "--margin-dmax" in err


def test_a_failed_frozen_solve_leaves_the_rest_of_the_analysis(reference, monkeypatch):
    """When the load drives a mechanism of the frozen network (seen at mu = 0.05), the
    measurement and the other theories stand; the frozen predictions are NaN with the
    solver's reason among the warnings."""
    import math

    from diskpile.theory import frozen

    def mechanism(*args, **kwargs):
        raise frozen.FrozenError("frozen network: relative residual 0.4 > 1e-06 (the load "
                                 "drives a mechanism of the network)")

    monkeypatch.setattr(frozen, "solve", mechanism)
    r, rows = analyse(reference, SMALL_PILE)
    assert math.isnan(r["youngs_modulus_frozen_network"]) and math.isfinite(r["youngs_modulus"])
    assert r["frozen_network"] == {"error": "frozen network: relative residual 0.4 > 1e-06 "
                                            "(the load drives a mechanism of the network)"}
    assert any("of the network): its predictions are NaN" in w for w in r["warnings"])
    assert math.isfinite(r["youngs_modulus_voigt"]) and len(rows) >= 5


def test_errors_and_the_paired_comparison_with_the_frozen_network(analysed, reference,
                                                                   small_cfg):
    """Every headline number has a jackknife error; the paired ratios and the displacement
    difference are what their definitions say, recomputed here from the frozen solve."""
    import math

    import numpy as np

    from diskpile.frame import Frame
    from diskpile.theory import frozen

    r, _ = analysed
    for key in ("youngs_modulus", "poisson_ratio", "C22", "C12", "strain_fluctuation_robust",
                "youngs_modulus_frozen_network", "ratio_measured_to_frozen_network"):
        assert math.isfinite(r[f"{key}_err"]) and r[f"{key}_err"] > 0, key
    assert r["jackknife_columns"] == 2           # a 10 D_max wide pile: two 5 D_max columns
    # the ratio is of the estimates before the debiasing (factors of 1 - r^2 apart), and
    # pairing the columns cancels the noise the two fields share: its error is below the
    # one of two independent estimates
    e, f = r["youngs_modulus"], r["youngs_modulus_frozen_network"]
    ratio, err = r["ratio_measured_to_frozen_network"], r["ratio_measured_to_frozen_network_err"]
    assert ratio == pytest.approx(e / f, rel=0.1)
    assert err < ratio * math.hypot(r["youngs_modulus_err"] / e,
                                    r["youngs_modulus_frozen_network_err"] / f)
    b = Frame.from_state(reference.stages["before"].state, 10.0)
    a = Frame.from_state(reference.stages["after"].state, 9.0)
    res = frozen.solve(b, -1.0, small_cfg.contact_law())
    u = a.pos - b.pos
    keep = np.ones(b.n, bool)
    keep[res.unsupported] = False
    want = np.linalg.norm(u[keep] - res.du[keep]) / np.linalg.norm(u[keep])
    assert r["displacement_difference_frozen_network"] == pytest.approx(want, rel=1e-12)
    assert 0 < r["stress_difference_frozen_network"] < 2
    # no contact opens on this pile's 10 % reduction: the unilateral network is the
    # bilateral one up to the contacts it frees at their Coulomb cap
    info = r["frozen_network_unilateral"]
    assert "error" not in info and info["opened"] == 0
    assert r["youngs_modulus_frozen_network_unilateral"] == pytest.approx(
        r["youngs_modulus_frozen_network"], rel=0.1)
