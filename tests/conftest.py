"""Shared factories for the engine tests."""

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
