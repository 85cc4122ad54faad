"""Shared factories for the engine tests, and the suite's tiers.

Every test module belongs to exactly one tier (:data:`TIERS`), applied as its marker, so
``pytest -m unit`` (or physics, protocol, reliability, validation) runs one tier. The rule,
by what a module needs to run:

* unit: single functions and kernels against NumPy twins, hand computations or analytic
  values, on arrays built in the test or read from tests/data and tests/golden (the LAMMPS
  deck and dump reader, without LAMMPS), or on the source itself; no simulated pile
  (neither the session's 60-disk ``reference`` nor a protocol run), and seconds without
  numba's JIT (``NUMBA_DISABLE_JIT=1``, ``make coverage``).
* physics: the engine and the measurements against analytic mechanics and theory: stepped
  collisions and static piles, the stored trajectory, the frozen network, the incremental
  path, the unloading cycles, the load cases, lattices; most use ``reference``.
* protocol: the pipeline on whole runs of the 60-disk pile: run files, the command line,
  analysis, reports, the results contract, ensembles, sweeps, imports and exports, LAMMPS.
* reliability: faults: SIGKILL and signals with bit-identical resumption, failing writes,
  fuzzed input.
* validation: paper-size runs (configs/paper.toml, minutes each), skipped unless
  ``--validate`` is given; never in ``make test``.

tests/test_tiers.py fails when a test module is missing from the table or the table names
one that does not exist.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from diskpile import config
from diskpile.box import Box
from diskpile.protocol import Experiment
from diskpile.state import disks

#: pytester: tests/test_tiers.py runs the tier hooks on a scratch suite
pytest_plugins = ["pytester"]

#: a 60-disk pile that runs the whole protocol in seconds
SMALL = Path(__file__).parent.parent / "configs" / "small.toml"

#: the paper's Table 1 in SI
R8, R76 = 0.0040, 0.0038
AREAL = 1060.0 * 0.006  # kg/m^2
DT = 3.16e-7


def jittered_packing(rng, nx, ny, box_height=None, spacing=0.995, jitter=0.003,
                     lift=None):
    """A dense, slightly overlapping bidisperse packing on a square grid.

    Returns (box, pos (N, 2), radius (N,)). Neighbours overlap by up to a few 0.1 % of a
    radius, so every kernel branch (touching, apart, sliding, sticking) is exercised.
    """
    a = 2 * R8 * spacing
    width = nx * a
    height = ny * a if box_height is None else box_height
    box = Box(width, height if box_height is not False else None)
    gx, gy = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    pos = np.stack([(gx.ravel() + 0.5) * a, (gy.ravel() + 0.5) * a], axis=1)
    pos += rng.uniform(-jitter, jitter, pos.shape) * a
    if lift is not None:
        pos[:, 1] += lift
    radius = np.where(rng.random(len(pos)) < 0.5, R8, R8 * 0.999)
    return box, pos, radius


def run_cli(*args, **kwargs):
    """Run ``python -m diskpile.cli.main ARGS`` in a fresh interpreter (text output)."""
    return subprocess.run([sys.executable, "-m", "diskpile.cli.main", *args],
                          capture_output=True, text=True, check=False, **kwargs)


def datasets(path) -> dict:
    """Every dataset of an HDF5 file: name -> array."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, v: out.__setitem__(k, v[()]) if isinstance(v, h5py.Dataset)
                     else None)
    return out


#: run-file attributes and progress entries that differ between identical runs: wall-clock
#: times and the checksum of the attributes (which covers them)
VOLATILE_KEYS = ("wall", "stage_wall0", "wall_time", "created", "attrs_crc32")


def without_volatile(value):
    """``value`` (JSON-like) without the :data:`VOLATILE_KEYS` entries, at any depth."""
    if isinstance(value, dict):
        return {k: without_volatile(v) for k, v in value.items() if k not in VOLATILE_KEYS}
    return value


def contents(path) -> tuple[dict, dict]:
    """(datasets, attributes) of a run file, JSON decoded, the volatile entries left out."""
    attrs = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda k, v: attrs.__setitem__(k, dict(v.attrs)))
        attrs["/"] = dict(f.attrs)
    for group in attrs.values():
        for k, v in group.items():
            if k in ("progress", "attrs", "order"):
                group[k] = json.loads(v)
    return datasets(path), without_volatile(attrs)


def assert_same_run(path, want_path, skip=()):
    """Bit-identical datasets and identical attributes (the volatile ones and the root
    attributes named in ``skip`` aside)."""
    got, want = contents(path), contents(want_path)
    assert got[0].keys() == want[0].keys()
    for k in want[0]:
        np.testing.assert_array_equal(got[0][k], want[0][k], err_msg=k)
    for attrs in (got[1], want[1]):
        for k in skip:
            attrs["/"].pop(k)
    assert got[1] == want[1]


@pytest.fixture
def rng():
    """A seeded generator (each test gets the same fresh stream)."""
    return np.random.default_rng(12345)


def random_state(rng, nx=8, ny=6, periodic_y=True):
    """A jittered packing with random velocities and spins (m/s, rad/s of order 0.05)."""
    box, pos, radius = jittered_packing(rng, nx, ny, box_height=None if periodic_y else False,
                                        lift=-0.015 * R8 if not periodic_y else None)
    vel = rng.normal(0, 0.05, pos.shape)
    omega = rng.normal(0, 5.0, len(radius))
    return disks(box, pos, radius, AREAL, vel=vel, omega=omega)


@pytest.fixture(scope="session")
def small_cfg():
    """The configuration of the 60-disk test pile."""
    return config.load(SMALL)


@pytest.fixture(scope="session")
def reference(small_cfg, tmp_path_factory):
    """One uninterrupted protocol run of the 60-disk pile, shared by all tests."""
    return Experiment(small_cfg, tmp_path_factory.mktemp("ref"), quiet=True).run()


#: the tier of every test module (the rule: this file's docstring)
TIERS = {
    "test_cli": "unit",
    "test_config": "unit",
    "test_convergence_study": "unit",
    "test_docs": "unit",
    "test_elastic": "unit",
    "test_fluctuation": "unit",
    "test_friction_study": "unit",
    "test_kernel": "unit",
    "test_lammps_golden": "unit",
    "test_layer": "unit",
    "test_layout": "unit",
    "test_restitution": "unit",
    "test_strain": "unit",
    "test_tessellation": "unit",
    "test_theory": "unit",
    "test_tiers": "unit",
    "test_units": "unit",
    "test_anisotropy": "physics",
    "test_fabric": "physics",
    "test_frozen": "physics",
    "test_incremental": "physics",
    "test_lattice": "physics",
    "test_physics": "physics",
    "test_stress": "physics",
    "test_trajectory": "physics",
    "test_unload": "physics",
    "test_analysis": "protocol",
    "test_ensemble": "protocol",
    "test_export": "protocol",
    "test_import": "protocol",
    "test_lammps": "protocol",
    "test_observers": "protocol",
    "test_protocol": "protocol",
    "test_report": "protocol",
    "test_results_contract": "protocol",
    "test_sweep": "protocol",
    "test_fuzz": "reliability",
    "test_reliability": "reliability",
    "test_validation": "validation",
}


def pytest_addoption(parser):
    parser.addoption("--validate", action="store_true", default=False,
                     help="run the validation tier (paper-size piles, minutes each)")


def pytest_collection_modifyitems(config, items):
    """Each test gets its module's tier as a marker; the validation tier is skipped
    without --validate."""
    validate = config.getoption("--validate")
    skip = pytest.mark.skip(reason="a paper-size validation run: pass --validate to run it")
    for item in items:
        tier = TIERS.get(item.path.stem)
        if tier is None:
            continue                      # tests/test_tiers.py names the module
        item.add_marker(getattr(pytest.mark, tier))
        if tier == "validation" and not validate:
            item.add_marker(skip)
