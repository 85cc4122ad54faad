"""Run files: one HDF5 file per run, written atomically, read back with checks.

Schema (version 1; ``docs/file-format.md`` documents every dataset and its unit)::

    /                     attrs: format, schema_version, status, diskpile_version,
                                 git_commit, created, seed, config (resolved TOML),
                                 progress (JSON of the protocol's position)
    /stages/<name>/       a stored state: attrs (status, steps, sim_time, ... as given)
        state/            the full engine state (enough to continue bit for bit)
        contacts/         the touching contacts: i, j (-1 = base), normal, fn, ft, xi
    /current/state/       the running state (checkpoints only)
    /diagnostics/         one dataset per Diagnostics field, and stage, gravity

Every dataset carries a CRC-32 of its bytes (attribute ``crc32``), the root one of all
group attributes (``attrs_crc32``); :func:`load_run` verifies them, so a truncated or
bit-flipped file is refused with a one-line error.

Room: the run file (HDF5) format: reading, writing, checksums, atomic writes. Imports
``box``, ``errors``, ``state``.
"""

from __future__ import annotations

import hashlib

import json
import os
import subprocess
import zlib
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .box import Box
from .errors import DiskpileError
from .state import ContactForces, Neighbors, State

FORMAT = "diskpile-run"
SCHEMA_VERSION = 1
#: temporary files of atomic writes: ".NAME.tmp<pid>" next to NAME
TMP_PREFIX = ".{name}.tmp"
#: root attribute: CRC-32 of all group attributes (see :func:`_attrs_crc`)
ATTRS_CRC = "attrs_crc32"

_STATE_ARRAYS = ("pos", "image", "vel", "theta", "omega", "radius", "mass", "inertia",
                 "force", "torque")
_NEIGHBOR_ARRAYS = ("pairs", "shift", "xi", "xi_base", "ref_pos")
_CONTACT_ARRAYS = ("fn", "ft", "fn_base", "ft_base")


class RunFileError(DiskpileError, ValueError):
    """A run file that cannot be read; the message is one line naming the file."""


class WriteError(DiskpileError):
    """A file that cannot be written; one line naming it (the previous version is kept)."""


@dataclass(frozen=True)
class Stage:
    """A stored state with its attributes (status, steps, sim_time, criteria...)."""

    state: State
    attrs: dict


@dataclass(frozen=True)
class Run:
    """Contents of a run file.

    Attributes:
        path: the file.
        status: "running" (a checkpoint), "complete", "not_at_rest" or "failed".
        config: the resolved config as TOML text (load with :func:`diskpile.config.loads`).
        provenance: version, git commit, creation time, seed.
        progress: the protocol's position (JSON-able dict).
        stages: name -> :class:`Stage`, in the order written.
        current: the running state of a checkpoint, else None.
        diagnostics: name -> (T,) array.
    """

    path: Path
    status: str
    config: str
    provenance: dict
    progress: dict
    stages: dict = field(default_factory=dict)
    current: State | None = None
    diagnostics: dict = field(default_factory=dict)


def git_commit() -> str:
    """The git commit of the diskpile source tree, or "unknown"."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def contact_list(state: State) -> dict:
    """The touching contacts of a State as flat arrays (base contacts last, j = -1).

    Returns:
        dict with i, j (C,) int64; normal (C, 2) unit vector from i to j (to the base:
        (0, -1)); fn, ft (C,) [N] (ft on i along t = (-n_y, n_x)); xi (C,) spring [m].
    """
    nb, c = state.neighbors, state.contacts
    assert nb is not None and c is not None     # a stepped State has both
    on = c.fn > 0
    i, j = nb.pairs[on, 0], nb.pairs[on, 1]
    d = state.pos[j] + nb.shift[on] * state.box.periods - state.pos[i]
    normal = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    b = np.flatnonzero(c.fn_base > 0)
    return {
        "i": np.concatenate([i, b]),
        "j": np.concatenate([j, np.full(len(b), -1)]),
        "normal": np.concatenate([normal, np.tile([0.0, -1.0], (len(b), 1))]),
        "fn": np.concatenate([c.fn[on], c.fn_base[b]]),
        "ft": np.concatenate([c.ft[on], c.ft_base[b]]),
        "xi": np.concatenate([nb.xi[on], nb.xi_base[b]]),
    }


def _put(group, name, data):
    arr = np.ascontiguousarray(data)
    ds = group.create_dataset(name, data=arr)
    ds.attrs["crc32"] = zlib.crc32(arr.tobytes())


def _write_state(group, state: State):
    g = group.create_group("state")
    for name in _STATE_ARRAYS:
        _put(g, name, getattr(state, name))
    for name in _NEIGHBOR_ARRAYS:
        _put(g, name, getattr(state.neighbors, name))
    for name in _CONTACT_ARRAYS:
        _put(g, name, getattr(state.contacts, name))
    assert state.neighbors is not None          # a stepped State has its list
    g.attrs.update(skin=state.neighbors.skin, time=state.time, step=state.step,
                   box_width=state.box.width, box_height=state.box.height or 0.0)
    cg = group.create_group("contacts")
    for name, arr in contact_list(state).items():
        _put(cg, name, arr)


def write_run(path, *, status: str, config: str, seed: int, progress: dict,
              stages: dict, diagnostics: dict, current: State | None = None,
              created: str | None = None) -> Path:
    """Write a run file atomically (see :func:`atomic_write_bytes`).

    The file is built in memory first, so a failing disk (full, read-only, over a size
    limit) raises :class:`WriteError` from a plain write and never leaves HDF5 half-closed.

    Args:
        stages: name -> (State, attrs dict); current: the running state or None.
        diagnostics: name -> 1D array; created: ISO time of the run's start (now if None).
    """
    with h5py.File(f"{path}.image", "w", driver="core", backing_store=False) as f:
        f.attrs.update(format=FORMAT, schema_version=SCHEMA_VERSION, status=status,
                       diskpile_version=__version__, git_commit=git_commit(),
                       created=created or datetime.now(timezone.utc).isoformat(),
                       seed=seed, config=config, progress=json.dumps(progress))
        sg = f.create_group("stages")
        sg.attrs["order"] = json.dumps(list(stages))
        for name, (state, attrs) in stages.items():
            g = sg.create_group(name)
            g.attrs["attrs"] = json.dumps(attrs)
            _write_state(g, state)
        if current is not None:
            _write_state(f.create_group("current"), current)
        dg = f.create_group("diagnostics")
        for name, arr in diagnostics.items():
            _put(dg, name, np.asarray(arr))
        f.attrs[ATTRS_CRC] = _attrs_crc(f)
        f.flush()
        image = f.id.get_file_image()
    return atomic_write_bytes(path, image)


def _attrs_crc(f) -> int:
    """CRC-32 over every attribute of the root and the groups of an open run file, in
    name order (the datasets carry their own checksums)."""
    groups = [""]
    f.visititems(lambda name, obj: groups.append(name) if isinstance(obj, h5py.Group)
                 else None)
    crc = 0
    for name in sorted(groups):
        attrs = f[name].attrs if name else f.attrs
        for key in sorted(attrs):
            if key == ATTRS_CRC:
                continue
            value = np.asarray(attrs[key])
            data = str(attrs[key]).encode() if value.dtype.kind in "OUS" else value.tobytes()
            crc = zlib.crc32(f"/{name}@{key}:{value.dtype.str}=".encode() + data, crc)
    return crc


def _verified(f, path) -> dict:
    """Every dataset of an open run file by its full name, each checked against its
    CRC-32, and the attributes against theirs (files without one predate it)."""
    arrays = {}

    def check(name, obj):
        if not isinstance(obj, h5py.Dataset):
            return
        arr = obj[()]
        if "crc32" not in obj.attrs or zlib.crc32(np.ascontiguousarray(arr).tobytes()) != \
                obj.attrs["crc32"]:
            raise RunFileError(f"{path}: checksum mismatch in {obj.name} (file corrupted)")
        arrays[obj.name] = arr

    f.visititems(check)
    if ATTRS_CRC in f.attrs and int(f.attrs[ATTRS_CRC]) != _attrs_crc(f):
        raise RunFileError(f"{path}: checksum mismatch in the attributes (file corrupted)")
    return arrays


def _get(arrays, group, name, path):
    full = f"{group.name}/{name}"
    if full not in arrays:
        raise RunFileError(f"{path}: missing dataset {full}")
    return arrays[full]


def _read_state(group, arrays, path) -> State:
    g = group["state"]
    a = {name: _get(arrays, g, name, path) for name in _STATE_ARRAYS + _NEIGHBOR_ARRAYS
         + _CONTACT_ARRAYS}
    at = g.attrs
    box = Box(float(at["box_width"]), float(at["box_height"]) or None)
    return State(box=box, **{n: a[n] for n in _STATE_ARRAYS},
                 # mypy takes the unpacked generator for all of Neighbors' fields
                 neighbors=Neighbors(*(a[n] for n in _NEIGHBOR_ARRAYS), float(at["skin"])),  # type: ignore[call-arg]
                 contacts=ContactForces(*(a[n] for n in _CONTACT_ARRAYS)),
                 time=float(at["time"]), step=int(at["step"]))


def load_run(path) -> Run:
    """Read a run file, verifying its format, schema version and checksums (of every
    dataset and of the attributes).

    Raises:
        RunFileError: one line naming the file and the problem (missing, not HDF5,
            truncated, foreign, wrong schema version, corrupted dataset or attribute).
    """
    path = Path(path)
    if not path.is_file():
        raise RunFileError(f"{path}: no such run file")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != FORMAT:
                raise RunFileError(f"{path}: not a diskpile run file")
            version = int(f.attrs.get("schema_version", -1))
            if version != SCHEMA_VERSION:
                raise RunFileError(f"{path}: schema version {version}, this diskpile reads "
                                   f"version {SCHEMA_VERSION}")
            for group in ("stages", "diagnostics"):
                if not isinstance(f.get(group), h5py.Group):
                    raise RunFileError(f"{path}: missing group /{group}")
            arrays = _verified(f, path)
            order = json.loads(f["stages"].attrs["order"])
            stages = {name: Stage(_read_state(f["stages"][name], arrays, path),
                                  json.loads(f["stages"][name].attrs["attrs"]))
                      for name in order}
            current = _read_state(f["current"], arrays, path) if "current" in f else None
            dg = f["diagnostics"]
            diag = {name: _get(arrays, dg, name, path) for name in dg}
            at = f.attrs
            prov = {k: (v.item() if hasattr(v, "item") else v) for k, v in at.items()
                    if k in ("diskpile_version", "git_commit", "created", "seed")}
            return Run(path=path, status=str(at["status"]), config=str(at["config"]),
                       provenance=prov, progress=json.loads(at["progress"]), stages=stages,
                       current=current, diagnostics=diag)
    except RunFileError:
        raise
    except Exception as exc:    # whatever a damaged file makes h5py, json or numpy raise
        raise RunFileError(f"{path}: unreadable run file ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else 'no detail'})") from exc


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, fsync,
    rename, fsync of the folder. A kill at any moment leaves the old file or the new one.

    Raises:
        WriteError: one line naming ``path`` when the write fails (disk full, read-only,
            file size limit); the previous file, if any, is kept.
    """
    path = Path(path)
    tmp = path.with_name(f"{TMP_PREFIX.format(name=path.name)}{os.getpid()}")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        dirfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dirfd)
        finally:
            os.close(dirfd)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise WriteError(f"{path}: cannot write: {exc.strerror or exc}"
                         + ("; the previous file is kept" if path.exists() else "")) from exc
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def file_sha256(path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically, as :func:`atomic_write_bytes`."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def remove_stale_temporaries(path) -> list[Path]:
    """Delete the temporary files that interrupted atomic writes of ``path`` left next to
    it; returns them. Call it only while no other process writes ``path`` (the run
    folder's lock)."""
    path = Path(path)
    stale = sorted(path.parent.glob(TMP_PREFIX.format(name=path.name) + "*"))
    for p in stale:
        p.unlink(missing_ok=True)
    return stale
