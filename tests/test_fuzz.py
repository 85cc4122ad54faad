"""Bad input, fuzzed (hypothesis, derandomized): the config loader names the offending key,
the run-file reader refuses truncated, bit-flipped, foreign and wrong-version files, the
Frame adapter refuses broken arrays; each in one line, and the command line exits 2
without a traceback."""

from __future__ import annotations

import dataclasses
import shutil

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diskpile.config import ConfigError, RunConfig, from_dict, loads
from diskpile.frame import Frame, FrameError
from diskpile.runfile import RunFileError, load_run, write_run

from conftest import assert_same_run, run_cli
from test_config import SCHEMA, toml_document, values

#: seeded and without a deadline, so CI runs the same examples every time
FUZZ = settings(deadline=None, derandomize=True, max_examples=60,
                suppress_health_check=[HealthCheck.too_slow])


def one_line(err: Exception) -> str:
    msg = str(err)
    assert msg and "\n" not in msg
    return msg


# -- config: a bad value is reported under its own key --------------------------------------

KEYS = [(section, key) for section, keys in SCHEMA.items() if keys for key in keys] \
    + [("", key) for key, keys in SCHEMA.items() if keys is None]
#: keys of the cross-field rules: a value of another key can make these fail
CROSS = ("integration.dt", "deposition.min_layer_time", "particles.fractions",
         "particles.diameters")


@settings(FUZZ, max_examples=300)
@given(st.sampled_from(KEYS), values)
def test_a_bad_value_is_reported_under_its_key(key, value):
    section, name = key
    qualified = f"{section}.{name}" if section else name
    doc = {section: {name: value}} if section else {name: value}
    for load in (lambda: from_dict(doc), lambda: loads(toml_document(doc))):
        try:
            cfg = load()
        except ConfigError as err:
            msg = one_line(err)
            assert qualified in msg or "invalid TOML" in msg or any(k in msg for k in CROSS)
        else:
            got = getattr(getattr(cfg, section) if section else cfg, name)
            assert got == as_loaded(value, got)


def as_loaded(value, got):
    """``value`` as the loader keeps it: lists as tuples, ints in float fields as floats."""
    if isinstance(value, list):
        return tuple(as_loaded(v, g) for v, g in zip(value, got))
    return float(value) if isinstance(got, float) else value


# -- run files: damaged copies are refused, never misread ------------------------------------

@pytest.fixture(scope="module")
def damaged(reference, tmp_path_factory):
    """(the reference run file's bytes, a scratch folder)."""
    return reference.path.read_bytes(), tmp_path_factory.mktemp("damaged")


def refused(path, *fragments):
    with pytest.raises(RunFileError) as info:
        load_run(path)
    msg = one_line(info.value)
    assert str(path) in msg and any(f in msg for f in fragments), msg


@FUZZ
@given(st.data())
def test_truncated_run_files_are_refused(damaged, data):
    src, folder = damaged
    keep = data.draw(st.integers(0, len(src) - 1))
    path = folder / "truncated.h5"
    path.write_bytes(src[:keep])
    refused(path, "unreadable", "not a diskpile run file", "checksum")


@FUZZ
@given(st.data())
def test_bit_flips_are_refused_or_harmless(reference, damaged, data):
    """A flipped bit either makes the file refused or lies in bytes nothing reads (HDF5
    padding, free space): then every dataset and attribute reads back unchanged."""
    src, folder = damaged
    buf = bytearray(src)
    for _ in range(data.draw(st.integers(1, 3))):
        buf[data.draw(st.integers(0, len(buf) - 1))] ^= 1 << data.draw(st.integers(0, 7))
    path = folder / "flipped.h5"
    path.write_bytes(bytes(buf))
    try:
        run = load_run(path)
    except RunFileError as err:
        assert str(path) in one_line(err)
        return
    assert run.config == reference.config and run.status == reference.status
    assert_same_run(path, reference.path)


@FUZZ
@given(st.one_of(st.integers(), st.text(max_size=5), st.floats()))
def test_other_schema_versions_are_refused(damaged, version):
    src, folder = damaged
    path = folder / "version.h5"
    path.write_bytes(src)
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = version
    if version == 1 and isinstance(version, int):
        return load_run(path)    # the same value and type: the same bytes, still reads
    # another version, or 1.0: a rewritten attribute, caught by the attributes' checksum
    refused(path, "schema version", "unreadable", "checksum")


names = st.sampled_from(["stages", "current", "diagnostics", "state", "pos", "x"])
foreign = st.recursive(
    st.one_of(st.integers(-5, 5), st.lists(st.floats(allow_nan=False), max_size=4)),
    lambda children: st.dictionaries(names, children, max_size=3), max_leaves=8)


def _fill(group, tree):
    for name, node in tree.items():
        if isinstance(node, dict):
            _fill(group.create_group(name), node)
        else:
            group[name] = np.asarray(node)


@FUZZ
@given(tree=st.dictionaries(names, foreign, max_size=3),
       fmt=st.sampled_from(["diskpile-run", "other", None]),
       version=st.sampled_from([1, 2, None]))
def test_foreign_hdf5_files_are_refused(damaged, tree, fmt, version):
    _, folder = damaged
    path = folder / "foreign.h5"
    with h5py.File(path, "w") as f:
        _fill(f, tree)
        for key, value in (("format", fmt), ("schema_version", version)):
            if value is not None:
                f.attrs[key] = value
    refused(path, "unreadable", "not a diskpile run file", "schema version", "missing",
            "checksum")


# -- frames: broken arrays are refused -------------------------------------------------------

@pytest.fixture(scope="module")
def frame_args(reference):
    """The arguments of Frame.from_arrays for the reference pile at rest."""
    f = Frame.from_state(reference.stages["before"].state, 10.0)
    return {k: np.array(getattr(f, k)) for k in ("pos", "radius", "mass", "i", "j", "normal",
                                                 "fn", "ft")} | {"width": f.width,
                                                                 "gravity": f.gravity}


def _nan(a, k, bad):
    a.reshape(-1)[k % a.size] = bad


def _below(a, k, r):
    a["pos"][k % len(r), 1] = -0.5 * r[k % len(r)]


def _onto(a, k, r):
    a["pos"][k % len(r)] = a["pos"][(k + 1) % len(r)] + 0.03 * r[k % len(r)]


MUTATIONS = {
    "nan": lambda a, k, bad: _nan(a[("pos", "radius", "mass", "normal", "fn", "ft")[k % 6]],
                                  k // 6, bad),
    "below the base": lambda a, k, bad: _below(a, k, a["radius"]),
    "overlap": lambda a, k, bad: _onto(a, k, a["radius"]),
    "short": lambda a, k, bad: a.update({n: a[n][:-1] for n in
                                         (("pos", "mass", "j", "fn")[k % 4],)}),
    "index": lambda a, k, bad: a.update(i=a["i"] + (0.5 if k % 2 else len(a["radius"]))),
    "twice": lambda a, k, bad: a.update({n: np.concatenate([a[n], a[n][k % len(a[n]):][:1]])
                                         for n in ("i", "j", "normal", "fn", "ft")}),
    "width": lambda a, k, bad: a.update(width=(0.0, -1.0, bad, "wide")[k % 4]),
    "gravity": lambda a, k, bad: a.update(gravity=(0.0, -9.0, bad, None)[k % 4]),
}
EXPECTED = {"nan": "NaN or infinite", "below the base": "below the base",
            "overlap": "overlap by", "short": "rows", "index": "indices",
            "twice": "listed twice", "width": "width", "gravity": "gravity"}


@FUZZ
@given(st.sampled_from(sorted(MUTATIONS)), st.integers(0, 10_000),
       st.sampled_from([np.nan, np.inf, -np.inf]))
def test_broken_frames_are_refused(frame_args, kind, k, bad):
    args = {n: (v.copy() if isinstance(v, np.ndarray) else v) for n, v in frame_args.items()}
    MUTATIONS[kind](args, k, bad)
    with pytest.raises(FrameError) as info:
        Frame.from_arrays(**args)
    msg = one_line(info.value)
    assert EXPECTED[kind] in msg or (kind == "short" and "differ in length" in msg), msg


def test_a_frame_without_contacts_is_valid(frame_args):
    args = dict(frame_args, i=[], j=[], normal=[], fn=[], ft=[])
    f = Frame.from_arrays(**args)
    assert len(f.i) == 0 and f.normal.shape == (0, 2) and f.n == len(frame_args["radius"])
    with pytest.raises(FrameError, match="shape"):
        Frame.from_arrays(**dict(args, pos=frame_args["pos"].T))


# -- the command line: exit 2, one line, no traceback ----------------------------------------

def test_bad_input_through_the_cli(reference, small_cfg, tmp_path):
    """Each in a fresh interpreter: a damaged run file, a foreign HDF5 file, a run file whose
    stored state is physically broken (checksums fine), a config with a bad value."""
    src = reference.path.read_bytes()
    (tmp_path / "truncated.h5").write_bytes(src[: len(src) // 3])
    shutil.copy(reference.path, tmp_path / "version.h5")
    with h5py.File(tmp_path / "version.h5", "r+") as f:
        f.attrs["schema_version"] = 7
    with h5py.File(tmp_path / "foreign.h5", "w") as f:
        f.attrs["format"] = "diskpile-run"
        f.attrs["schema_version"] = 1
    stages = {k: (s.state, s.attrs) for k, s in reference.stages.items()}
    after = reference.stages["after"].state
    sunk = after.pos.copy()
    sunk[5, 1] = -0.001
    stages["after"] = (dataclasses.replace(after, pos=sunk), stages["after"][1])
    write_run(tmp_path / "sunk.h5", status="complete", config=reference.config, seed=3,
              progress=reference.progress, stages=stages, diagnostics={})
    bad_cfg = tmp_path / "bad.toml"
    bad_cfg.write_text("[relax]\ncheck_every = 0.5\n")
    cases = [(("analyse", "truncated.h5"), "truncated.h5: unreadable run file"),
             (("export", "version.h5", "--vtk", "vtk"), "schema version 7"),
             (("report", "foreign.h5"), "foreign.h5: missing"),
             (("analyse", "sunk.h5", "--slice-dmax", "0.75"), "disk 5 lies below the base"),
             (("run", "bad.toml", "--out", "o"),
              "bad.toml: relax.check_every = 0.5: expected int, got float")]
    for args, fragment in cases:
        result = run_cli(*args, cwd=tmp_path)
        assert result.returncode == 2, (args, result.stderr)
        lines = result.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("diskpile: error: "), (args, lines)
        assert fragment in lines[0], (args, lines)
    assert RunConfig() == loads("")    # the defaults are untouched by the fuzzing above
