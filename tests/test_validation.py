"""Validation (pytest --validate, minutes): the paper's pile (configs/paper.toml, 495
disks, seed 1, dt = 3.16e-7 s) through the whole protocol and the analysis, its headline
numbers held to the paper's (diskpile.results.PAPER).

A number with a jackknife error ``<key>_err`` agrees within max(K x err, its tolerance);
where the paper's number is off by one of its errata (docs/errata.md) the documented
relation is held instead. :func:`paper_mismatches` holds the rules; it is checked on the
numbers of a finished paper run in tests/test_results_contract.py (make test).
"""

from __future__ import annotations

from pathlib import Path

from diskpile import config
from diskpile import results as contract
from diskpile.protocol import Experiment
from diskpile.report.report import run_results

PAPER_TOML = Path(__file__).resolve().parent.parent / "configs" / "paper.toml"

#: standard errors a measured number may lie from the paper's
K = 3.0
#: the between-pile scatter of the area fraction, std over seeds (BENCHMARKS.md, dt check):
#: it has no within-pile error
AREA_FRACTION_TOL = 3 * 0.01
#: the printed strain formula against the divergence-theorem strain: -2
#: (docs/errata.md#strain; tests/test_strain.py holds the per-cell factor to -2.3..-1.7)
STRAIN_FACTOR = (-2.3, -1.7)
#: the correct mean-strain (Voigt) E' against the paper's formula: 2 (docs/errata.md#voigt;
#: the factor is exact only for branch lengths of one diameter)
VOIGT_FACTOR = (1.9, 2.1)


def paper_mismatches(r: dict) -> list[str]:
    """Every rule the results ``r`` of the paper's pile break against the paper's numbers
    (``contract.PAPER``), one line each; empty where the pile is the paper's."""
    p = contract.PAPER
    out = []

    def near(key, want, tol=0.0, label=None):
        err = r.get(f"{key}_err") or 0.0
        limit = max(K * err, tol)
        if not abs(r[key] - want) <= limit:
            out.append(f"{label or key} = {r[key]:.4g} +- {err:.2g}: not within {limit:.2g} "
                       f"of {want:.4g}")

    if not r["elastic_response"]:
        out.append("the response to the gravity change is not elastic")
    near("area_fraction", p["area_fraction"], AREA_FRACTION_TOL)
    # the paper's k = 4.7 does not say what a contact is (docs/errata.md#other): it lies
    # between the force-carrying count and the count of gaps up to 0.05 D_max (README)
    if not r["contacts_per_disk"] < p["contacts_per_disk"] < r["contacts_per_disk_gap_005"]:
        out.append(f"k = 4.7 not between the force-carrying {r['contacts_per_disk']:.3g} and "
                   f"the gap-0.05 count {r['contacts_per_disk_gap_005']:.3g}")
    # the stress increments: the paper's slopes (the Fig. 2 caption's swap undone,
    # docs/errata.md#fig2), and the continuum's gamma (dg / g) (D / l)
    near("slope_dsigma22", p["slope_dsigma22"])
    near("slope_dsigma22", r["slope_dsigma22_continuum"], label="slope_dsigma22 (continuum)")
    near("slope_dsigma11", p["slope_dsigma11"])
    near("poisson_ratio", p["poisson_ratio"])
    near("strain_fluctuation", min((0.65, 0.74), key=lambda v: abs(v - r["strain_fluctuation"])),
         label="strain_fluctuation (the paper's 65 % or 74 %, docs/errata.md#fluctuation)")
    # the strain: the paper's printed formula is -2 x the strain (docs/errata.md#strain),
    # so its dE22 slope is twice ours and its moduli (Fig. 4 slopes, docs/errata.md#young)
    # half our Fig. 4 slopes
    factor = r["slope_dE22_paper_formula"] / r["slope_dE22"]
    if not STRAIN_FACTOR[0] < factor < STRAIN_FACTOR[1]:
        out.append(f"slope_dE22_paper_formula / slope_dE22 = {factor:.3g}, not about -2")
    near("slope_dE22", p["slope_dE22"] / 2, label="slope_dE22 (paper's / 2)")
    for key in ("C22", "C12", "youngs_modulus"):
        near(f"{key}_fig4_slope", 2 * p[key], label=f"{key}_fig4_slope (paper's x 2)")
    # the mean-strain moduli: the paper's formula is half the correct one
    # (docs/errata.md#voigt) and proportional to gamma k, the paper's 9.3e3 at its
    # gamma = 0.83, k = 4.7; nu_V is unaffected
    voigt = r["youngs_modulus_voigt"] / r["youngs_modulus_voigt_paper_formula"]
    if not VOIGT_FACTOR[0] < voigt < VOIGT_FACTOR[1]:
        out.append(f"youngs_modulus_voigt / youngs_modulus_voigt_paper_formula = {voigt:.3g}, "
                   f"not about 2")
    gk = r["area_fraction"] * r["contacts_per_disk"] / (p["area_fraction"]
                                                        * p["contacts_per_disk"])
    near("youngs_modulus_voigt_paper_formula", gk * p["youngs_modulus_voigt"],
         0.01 * gk * p["youngs_modulus_voigt"],
         label="youngs_modulus_voigt_paper_formula (paper's x gamma k / (0.83 x 4.7))")
    near("poisson_ratio_voigt", p["poisson_ratio_voigt"], 1e-3)
    # the paper's Voigt / measured 2.58 is a ratio of halved moduli at k = 4.7; what holds
    # is its sense: the mean-strain prediction is stiffer than the pile, and the ratio is
    # the moduli's
    ratio = r["youngs_modulus_voigt"] / r["youngs_modulus"]
    if not (abs(r["ratio_voigt_to_measured"] / ratio - 1) < 1e-9 and ratio > 1):
        out.append(f"ratio_voigt_to_measured = {r['ratio_voigt_to_measured']:.4g} "
                   f"(E'_V / E' = {ratio:.4g}): not a ratio above 1")
    if not r["youngs_modulus_voigt"] > r["youngs_modulus_frozen_network"]:
        out.append("the mean-strain E' is not above the frozen network's")
    return out


def test_the_paper_pile_has_the_papers_numbers(tmp_path):
    """~500 s on a quiet 2-core machine (deposit 145 s, relaxations 55 s, analysis)."""
    run = Experiment(config.load(PAPER_TOML), tmp_path / "paper", quiet=True).run()
    assert run.status == "complete" and list(run.stages) == ["deposited", "before", "after"]
    results, _ = run_results(run)
    contract.check(results)
    assert results["n_disks"] == 495 and results["jackknife_columns"] == 4
    assert not paper_mismatches(results), paper_mismatches(results)
