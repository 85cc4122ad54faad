"""The suite's tiers (tests/conftest.py): one table names every test module's tier, and
the markers are the ones pyproject.toml declares."""

from __future__ import annotations

import tomllib
from pathlib import Path

from conftest import TIERS

TESTS = Path(__file__).parent
TIER_NAMES = {"unit", "physics", "protocol", "reliability", "validation"}


def test_every_test_module_has_exactly_one_tier():
    modules = {p.stem for p in TESTS.glob("test_*.py")}
    assert not modules - TIERS.keys(), f"add to conftest.TIERS: {sorted(modules - TIERS.keys())}"
    assert not TIERS.keys() - modules, f"no such module: {sorted(TIERS.keys() - modules)}"
    assert set(TIERS.values()) == TIER_NAMES


def test_the_tiers_are_the_declared_markers():
    doc = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())
    markers = doc["tool"]["pytest"]["ini_options"]["markers"]
    assert {m.split(":")[0] for m in markers} == TIER_NAMES


def test_collected_items_carry_their_tier(request):
    assert request.node.get_closest_marker("unit") is not None
    for other in TIER_NAMES - {"unit"}:
        assert request.node.get_closest_marker(other) is None


def test_validation_is_skipped_unless_asked(pytester):
    """A validation-tier module is skipped, the reason naming --validate, and runs with it."""
    pytester.makeconftest((TESTS / "conftest.py").read_text()
                          + '\nTIERS["test_scratch_paper"] = "validation"\n')
    pytester.makepyfile(test_scratch_paper="def test_paper():\n    pass\n")
    skipped = pytester.runpytest("-rs")
    skipped.assert_outcomes(skipped=1)
    assert "pass --validate" in skipped.stdout.str()
    pytester.runpytest("--validate", "-m", "validation").assert_outcomes(passed=1)

