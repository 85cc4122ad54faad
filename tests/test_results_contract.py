"""The results contract (diskpile.results): the 60-disk pile's results match the declared
table key for key, the paper's numbers are the ones the report printed, docs/results.md is
generated from the table, and every consumer reads the same numbers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from diskpile import results as contract
from diskpile.analysis import Options, analyse
from diskpile.ensemble import MAIN_KEYS, paper_value, summarise
from diskpile.errors import DiskpileError
from diskpile.report.figures import PAPER_LINES
from diskpile.report.report import PAPER as REPORT_PAPER, TABLE, run_results

SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)
DOCS = Path(__file__).resolve().parent.parent / "docs" / "results.md"
#: the numbers of a finished paper run that tests/test_validation.py reads
PAPER_RUN = Path(__file__).resolve().parent / "data" / "paper_seed1_results.json"

#: the paper's numbers as the report printed them before the contract existed
PAPER_BEFORE = {"area_fraction": 0.83, "contacts_per_disk": 4.7, "slope_dsigma22": -0.0664,
                "slope_dsigma11": -0.033, "slope_dE22": -1.31e-5, "C22": 4.85e3,
                "C12": 2.2e3, "poisson_ratio": 0.5, "youngs_modulus": 3.6e3,
                "youngs_modulus_voigt": 9.3e3, "poisson_ratio_voigt": 0.25,
                "ratio_voigt_to_measured": 2.58, "strain_fluctuation": 0.65}

#: ensemble.MAIN_KEYS before the contract
MAIN_KEYS_BEFORE = (
    "area_fraction", "contacts_per_disk", "slope_dsigma11", "slope_dsigma22", "slope_dE22",
    "slope_dE22_paper_formula", "poisson_ratio", "C22", "C12", "youngs_modulus",
    "youngs_modulus_fig4_slope", "strain_fluctuation", "strain_fluctuation_robust",
    "youngs_modulus_voigt", "youngs_modulus_voigt_paper_formula",
    "youngs_modulus_voigt_anisotropic", "youngs_modulus_particle_fluctuation",
    "youngs_modulus_pair_fluctuation", "ratio_measured_to_particle_fluctuation",
    "ratio_measured_to_pair_fluctuation",
    "youngs_modulus_frozen_network", "poisson_ratio_frozen_network",
    "youngs_modulus_frozen_network_unilateral", "ratio_measured_to_frozen_network",
    "ratio_measured_to_frozen_network_unilateral", "ratio_voigt_to_measured",
    "displacement_difference_frozen_network",
    "displacement_difference_frozen_network_unilateral")


@pytest.fixture(scope="module")
def full(reference):
    """results.json's contents for the 60-disk pile (with wall_time_s, config, ...)."""
    return run_results(reference, SMALL_PILE)[0]


def one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and isinstance(exc.value, DiskpileError)
    return msg


def test_the_pile_results_pass_the_contract(reference, full):
    contract.check(full)
    contract.check(json.loads(json.dumps(full)))         # as results.json reads back
    contract.check(analyse(reference, SMALL_PILE)[0])    # analysis.json: no optional keys
    # and the contract holds no key the results lack, optional ones included
    assert {f.key for f in contract.FIELDS} == set(full)


def test_an_extra_or_a_missing_key_fails_in_one_line_naming_it(full):
    with pytest.raises(contract.ResultsError) as e:
        contract.check({**full, "youngs_modulus_typo": 1.0})
    assert "'youngs_modulus_typo'" in one_line(e) and "undeclared" in one_line(e)
    short = {k: v for k, v in full.items() if k != "C22_err"}
    with pytest.raises(contract.ResultsError) as e:
        contract.check(short)
    assert "'C22_err'" in one_line(e) and "missing" in one_line(e)
    # both at once: one line naming the first of each
    with pytest.raises(contract.ResultsError) as e:
        contract.check({**short, "zzz": 0})
    assert "'zzz'" in one_line(e) and "'C22_err'" in one_line(e)
    # an optional key may be absent, a value of the wrong kind may not
    contract.check({k: v for k, v in full.items() if k != "wall_time_s"})
    with pytest.raises(contract.ResultsError) as e:
        contract.check({**full, "C22": "4850"})
    assert "'C22'" in one_line(e)


def test_field_names_an_undeclared_key():
    assert contract.field("youngs_modulus").unit == "m g / l"
    assert contract.field("youngs_modulus_err").unit == "m g / l"
    assert "jackknife" in contract.field("youngs_modulus_err").description
    with pytest.raises(contract.ResultsError) as e:
        contract.field("no_such_key")
    assert "'no_such_key'" in one_line(e)


def test_paper_is_what_the_report_printed():
    assert contract.PAPER == PAPER_BEFORE
    assert REPORT_PAPER == PAPER_BEFORE
    # the figures' reference lines share those numbers (the Fig. 8 caption's 0.74 aside)
    for key, value in PAPER_LINES.items():
        base = "strain_fluctuation" if key == "strain_fluctuation_text" else key
        if key != "strain_fluctuation_caption":
            assert value == PAPER_BEFORE[base]
    assert PAPER_LINES["strain_fluctuation_caption"] == 0.74
    # the report table's printed paper column reads as the same numbers
    for _, printed, key, _ in TABLE:
        if key in PAPER_BEFORE:
            assert float(re.match(r"~?(-?[0-9.e+-]+)", printed).group(1)) == PAPER_BEFORE[key]


def test_headline_and_paper_value_are_the_ensembles():
    assert contract.HEADLINE == MAIN_KEYS == MAIN_KEYS_BEFORE
    assert paper_value("youngs_modulus") == 3.6e3
    assert paper_value("slope_dE22_paper_formula") == -1.31e-5     # the base key's number
    assert paper_value("youngs_modulus_frozen_network") is None


def test_the_ensemble_summary_entries_are_declared(full):
    summary = summarise([full, full])
    contract.check_ensemble(summary | {"seeds": [1, 2], "version": "x"})
    assert "err_rms" in summary["youngs_modulus"]
    with pytest.raises(contract.ResultsError) as e:
        contract.check_ensemble({**summary, "C22": {"mean": 1.0, "std": 0.0, "n": 2}})
    assert "'C22'" in one_line(e) and "'sem'" in one_line(e)


def test_docs_results_md_is_current():
    assert DOCS.read_text() == contract.markdown(), \
        "docs/results.md is stale: python -m diskpile.results > docs/results.md"
    for f in contract.FIELDS:
        assert f"`{f.key}`" in DOCS.read_text()


def test_every_unit_and_group_is_declared():
    assert {f.unit for f in contract.FIELDS} <= set(contract.UNITS)
    assert {f.group for f in contract.FIELDS} <= set(contract.GROUPS)
    for f in contract.FIELDS:
        assert f.description and "\n" not in f.description
        if f.key.endswith("_err") and f.key[:-4] in {g.key for g in contract.FIELDS}:
            assert f.unit == contract.field(f.key[:-4]).unit
    nested = {f.key for f in contract.FIELDS if f.unit == "nested"}
    assert nested <= set(contract.NESTED)
    assert {"fits", "structure", "frozen_network", "units", "si", "theory",
            "ratios_prediction_to_measured"} <= nested
    assert set(contract.ENTRY) == {"mean", "std", "sem", "n", "err_rms"}


def test_a_paper_run_meets_the_validation_rules_and_a_broken_one_does_not():
    """The rules of tests/test_validation.py (pytest --validate) on the numbers of a
    finished paper run (seed 1): none broken; each broken by a change is named."""
    from test_validation import paper_mismatches

    r = json.loads(PAPER_RUN.read_text())
    assert paper_mismatches(r) == []
    for change, fragment in [
        ({"elastic_response": False}, "not elastic"),
        ({"area_fraction": 0.9}, "area_fraction"),
        ({"contacts_per_disk": 4.8}, "k = 4.7"),
        ({"slope_dsigma22": -0.09}, "slope_dsigma22 (continuum)"),
        ({"poisson_ratio": 0.2}, "poisson_ratio"),
        ({"slope_dE22_paper_formula": 5e-6}, "not about -2"),
        ({"C22_fig4_slope": 4.85e3}, "C22_fig4_slope (paper's x 2)"),
        ({"youngs_modulus_voigt_paper_formula": 9.3e3}, "gamma k"),
        ({"ratio_voigt_to_measured": 2.58}, "ratio_voigt_to_measured"),
        ({"youngs_modulus_frozen_network": 2e4}, "frozen network"),
    ]:
        broken = paper_mismatches(r | change)
        assert any(fragment in line for line in broken), (change, broken)
