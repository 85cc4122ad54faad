"""Other engines' rest states into a diskpile run file, so that ``analyse``, ``theory``,
``report`` and ``export`` work on them unchanged.

``diskpile import arrays CONFIG --before A.npz --after B.npz --out DIR`` reads two rest
states in the array schema below (any engine can write it with NumPy) and writes
``DIR/run.h5`` with the stages "before" and "after", status "complete", and the source
files' names and SHA-256 under the run's progress ("import"). CONFIG gives what the states
do not: the contact law (for the frozen network and the theory ladder), the disk
thickness and density (the areal density of the continuum), the gravity before
(``gravity.g``) and after (``gravity.g * perturb.factor``) unless the files carry it, and
the diameters, whose largest (the unit of heights, D_max) must be the states' largest.
The stored configuration is CONFIG with ``particles.n`` and ``box.width_dmax`` set to the
states'.

Array schema (one ``.npz`` per state; SI units; docs/file-format.md):

=========  =========  ===========================================================
key        shape      meaning
=========  =========  ===========================================================
width      ()         the periodic width of the box along x [m]
pos        (N, 2)     disk centres [m], unwrapped or folded; y above the base at y = 0
radius     (N,)       radii [m]
mass       (N,)       masses [kg] (optional: areal density x pi r^2 from CONFIG)
i, j       (C,)       the disks of each contact, 0-based; j = -1 for the base
normal     (C, 2)     unit normal from i to j (minimum image); (0, -1) for the base
fn         (C,)       normal force, compression positive [N]
ft         (C,)       tangential force on i along t = (-n_y, n_x) [N] (base: along +x)
gravity    ()         g of the state [m/s^2] (optional: from CONFIG)
=========  =========  ===========================================================

Each contact is listed once (either order of a disk pair; a pair given as (j, i) has its
normal reversed and the same ft, since t reverses with n and the force with the disk).
The tangential springs, velocities and rotations are not part of a rest state's
analysis: they are stored as zero. A file that breaks the schema (a missing key, a wrong
shape, a contact naming an unknown disk, non-finite numbers, overlapping disks that are
not listed as contacts, a 3D position), or two states that are not the same disks (their
number or radii differ), is refused in one line naming the file, before anything is
written.

Room: other engines' states (LAMMPS dumps, plain arrays) as diskpile run files. Imports
``box``, ``config``, ``errors``, ``frame``, ``runfile``, ``state``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .box import Box
from .config import RunConfig, dumps, override
from .errors import DiskpileError
from .frame import Frame, FrameError
from .runfile import file_sha256, write_run
from .state import ContactForces, Neighbors, State

__all__ = ["ARRAY_KEYS", "LAMMPS_COLUMNS", "ForeignStateError", "columns", "continuous",
           "read_arrays", "read_lammps", "state_of", "write"]

#: the keys of the array schema, the optional ones last
ARRAY_KEYS = ("width", "pos", "radius", "i", "j", "normal", "fn", "ft", "mass", "gravity")
_OPTIONAL = ("mass", "gravity")


class ForeignStateError(DiskpileError, ValueError):
    """A foreign state that cannot be imported (one line naming the file)."""


def _mass(cfg: RunConfig, radius) -> np.ndarray:
    """Masses [kg] of disks of ``radius`` [m] where a state has none: areal density x pi r^2."""
    return cfg.particles.areal_density * np.pi * np.asarray(radius, float) ** 2


def read_arrays(path, cfg: RunConfig, gravity: float) -> Frame:
    """The Frame of one state in the array schema (module docstring); ``gravity`` [m/s^2]
    where the file has none, masses from ``cfg`` where it has none."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k]) for k in z.files}
    except (OSError, ValueError, EOFError) as e:
        raise ForeignStateError(f"{path}: not a readable .npz file ({type(e).__name__})") from None
    missing = [k for k in ARRAY_KEYS if k not in data and k not in _OPTIONAL]
    if missing:
        raise ForeignStateError(f"{path}: missing {', '.join(missing)} (the array schema: "
                                f"{', '.join(ARRAY_KEYS)})")
    pos = data["pos"]
    if pos.ndim == 2 and pos.shape[1] == 3:
        raise ForeignStateError(f"{path}: pos has 3 columns: a 3D state (diskpile piles are 2D)")
    for k, v in data.items():
        if v.dtype.kind not in "biuf":
            raise ForeignStateError(f"{path}: {k} is not numeric ({v.dtype})")
        if not np.all(np.isfinite(v)):
            raise ForeignStateError(f"{path}: {k} holds non-finite numbers")
    radius = data["radius"]
    mass = data["mass"] if "mass" in data else _mass(cfg, radius)
    g = float(data["gravity"]) if "gravity" in data else gravity
    n = len(radius)
    i, j = data["i"], data["j"]
    if i.size and (i.min() < 0 or i.max() >= n or j.min() < -1 or j.max() >= n):
        raise ForeignStateError(f"{path}: a contact names a disk outside 0..{n - 1} "
                                "(j = -1 is the base)")
    try:
        return Frame.from_arrays(data["width"], pos, radius, mass, i, j, data["normal"],
                                 data["fn"], data["ft"], g)
    except FrameError as e:
        raise ForeignStateError(f"{path}: {e}") from None


#: the keys of a LAMMPS state and the dump column each is read from by default: those the
#: snippet of docs/file-format.md writes (atoms: ``write_dump all custom``; contacts:
#: ``write_dump all local`` of ``compute pi all property/local patom1 patom2`` and
#: ``compute pl all pair/local force p1 p2 p10 p11``, both ``cutoff radius``)
LAMMPS_COLUMNS = {
    "id": "id", "x": "x", "y": "y", "radius": "radius", "mass": "mass",
    "base_fx": "f_base[2]", "base_fy": "f_base[3]",
    "i": "c_pi[1]", "j": "c_pi[2]", "fn": "c_pl[1]", "ft_x": "c_pl[2]", "ft_y": "c_pl[3]",
    "branch_x": "c_pl[4]", "branch_y": "c_pl[5]",
}
#: the LAMMPS keys a dump may lack
_LAMMPS_OPTIONAL = ("mass",)


def columns(text: str | None) -> dict[str, str]:
    """:data:`LAMMPS_COLUMNS` with the ``KEY=NAME,...`` of ``--columns`` applied."""
    out = dict(LAMMPS_COLUMNS)
    for item in (text or "").split(","):
        if not item.strip():
            continue
        key, eq, name = item.partition("=")
        key, name = key.strip(), name.strip()
        if not eq or not name:
            raise ForeignStateError(f"--columns {item!r}: expected KEY=NAME")
        if key not in out:
            raise ForeignStateError(f"--columns {key}: not a key (keys: {', '.join(out)})")
        out[key] = name
    return out


def _last_frame(path: Path) -> tuple[dict[str, np.ndarray], tuple[float, float] | None]:
    """The last snapshot of a LAMMPS text dump: ({column: (rows,) array}, the x bounds of
    its box or None for a local dump without them)."""
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ForeignStateError(f"{path}: cannot read ({type(e).__name__})") from None
    starts = [k for k, ln in enumerate(lines) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise ForeignStateError(f"{path}: not a LAMMPS dump (no ITEM: TIMESTEP)")
    frame = lines[starts[-1]:]
    try:
        bounds = None
        for k, ln in enumerate(frame):
            if ln.startswith("ITEM: BOX BOUNDS"):
                lo, hi = frame[k + 1].split()[:2]
                bounds = (float(lo), float(hi))
        head = next(k for k, ln in enumerate(frame)
                    if ln.startswith(("ITEM: ATOMS", "ITEM: ENTRIES")))
        names = frame[head].split()[2:]
        rows = [ln.split() for ln in frame[head + 1:] if ln.strip()]
        if any(len(r) != len(names) for r in rows):
            raise ValueError("a row's length is not the header's")
        data = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    except (ValueError, IndexError, StopIteration) as e:
        raise ForeignStateError(f"{path}: not a readable LAMMPS dump ({e})") from None
    return {name: data[:, k] for k, name in enumerate(names)}, bounds


def _take(path: Path, data: dict, cols: dict, keys) -> dict[str, np.ndarray]:
    out = {}
    for key in keys:
        name = cols[key]
        if name not in data:
            if key in _LAMMPS_OPTIONAL:
                continue
            raise ForeignStateError(f"{path}: no column {name!r} for {key} (the dump has "
                                    f"{', '.join(data) or 'none'}; map it with --columns "
                                    f"{key}=NAME)")
        if not np.all(np.isfinite(data[name])):
            raise ForeignStateError(f"{path}: column {name!r} holds non-finite numbers")
        out[key] = data[name]
    return out


def read_lammps(atoms_path, contacts_path, cfg: RunConfig, gravity: float,
                cols: dict[str, str] = LAMMPS_COLUMNS) -> Frame:
    """The Frame of one LAMMPS state: its atom dump (``dump custom``, the last snapshot)
    and its contact dump (``dump local``), columns by :data:`LAMMPS_COLUMNS` (or ``cols``).
    The base's force on a disk (``base_fx``, ``base_fy``: e.g. ``fix wall/gran ...
    contacts``) makes a base contact where base_fy > 0; ``fn`` is the normal force,
    ``ft_x, ft_y`` the tangential force on atom i, ``branch`` = x_i - x_j."""
    atoms_path, contacts_path = Path(atoms_path), Path(contacts_path)
    raw, bounds = _last_frame(atoms_path)
    if "z" in raw and np.ptp(raw["z"]) > 0:
        raise ForeignStateError(f"{atoms_path}: the atoms' z varies: a 3D run (diskpile "
                                "piles are 2D: dimension 2)")
    if bounds is None:
        raise ForeignStateError(f"{atoms_path}: no ITEM: BOX BOUNDS (a dump custom of the "
                                "atoms is needed)")
    a = _take(atoms_path, raw, cols, ("id", "x", "y", "radius", "mass", "base_fx", "base_fy"))
    c = _take(contacts_path, _last_frame(contacts_path)[0], cols,
              ("i", "j", "fn", "ft_x", "ft_y", "branch_x", "branch_y"))
    ids = a["id"].astype(np.int64)
    order = np.argsort(ids)
    ids = ids[order]
    if len(np.unique(ids)) != len(ids):
        raise ForeignStateError(f"{atoms_path}: repeated atom ids")
    a = {k: v[order] for k, v in a.items()}

    def index(v):
        k = np.searchsorted(ids, v.astype(np.int64))
        k = np.minimum(k, len(ids) - 1)
        if not np.all(ids[k] == v):
            bad = v[ids[k] != v][0]
            raise ForeignStateError(f"{contacts_path}: a contact names atom id {bad:.0f}, "
                                    f"which {atoms_path.name} does not hold")
        return k

    i, j = index(c["i"]), index(c["j"])
    branch = np.stack([c["branch_x"], c["branch_y"]], axis=1)          # x_i - x_j
    length = np.hypot(*branch.T)
    if np.any(length == 0):
        raise ForeignStateError(f"{contacts_path}: a contact of zero length")
    normal = -branch / length[:, None]                                  # from i to j
    ft = c["ft_y"] * normal[:, 0] - c["ft_x"] * normal[:, 1]           # along t on i
    base = a["base_fy"] > 0
    nb = int(base.sum())
    radius = a["radius"]
    mass = a["mass"] if "mass" in a else _mass(cfg, radius)
    pos = np.stack([a["x"] - bounds[0], a["y"]], axis=1)
    try:
        return Frame.from_arrays(
            bounds[1] - bounds[0], pos, radius, mass,
            np.concatenate([i, np.flatnonzero(base)]), np.concatenate([j, np.full(nb, -1)]),
            np.concatenate([normal, np.tile([0.0, -1.0], (nb, 1))]),
            np.concatenate([c["fn"], a["base_fy"][base]]),
            np.concatenate([ft, a["base_fx"][base]]), gravity)
    except FrameError as e:
        raise ForeignStateError(f"{atoms_path}: {e}") from None


def state_of(frame: Frame, skin: float) -> State:
    """A State holding ``frame``'s disks and contacts (at rest: velocities, rotations and
    springs zero; forces and torques zero), each disk-disk contact one listed pair i < j
    with its periodic image from the positions, the base contacts per disk."""
    n = frame.n
    box = Box(frame.width)
    folded, image = box.wrap(frame.pos)
    disk = ~frame.base
    a, b = frame.i[disk], frame.j[disk]
    swap = a > b
    i, j = np.where(swap, b, a), np.where(swap, a, b)
    # the periodic image of j that makes pos[j] + shift W - pos[i] the minimum image
    d = folded[j] - folded[i]
    shift_x = np.round((box.min_image(d) - d)[:, 0] / frame.width)
    order = np.lexsort((j, i))
    pairs = np.stack([i, j], axis=1)[order].astype(np.int64)
    shift = np.stack([shift_x, np.zeros_like(shift_x)], axis=1)[order].astype(np.int64)
    fn_base, ft_base = np.zeros(n), np.zeros(n)
    fn_base[frame.i[frame.base]] = frame.fn[frame.base]
    ft_base[frame.i[frame.base]] = frame.ft[frame.base]
    return State(box=box, pos=folded, image=image.astype(np.int64), vel=np.zeros((n, 2)),
                 theta=np.zeros(n), omega=np.zeros(n), radius=frame.radius.copy(),
                 mass=frame.mass.copy(), inertia=0.5 * frame.mass * frame.radius**2,
                 force=np.zeros((n, 2)), torque=np.zeros(n),
                 neighbors=Neighbors(pairs, shift, np.zeros(len(pairs)), np.zeros(n),
                                     folded.copy(), skin),
                 contacts=ContactForces(frame.fn[disk][order], frame.ft[disk][order],
                                        fn_base, ft_base))


def continuous(before: Frame, after: Frame) -> Frame:
    """``after`` with every x moved by whole periods to within half a period of the same
    disk's x in ``before`` (engines fold positions at different moments), so that
    ``after.pos - before.pos`` is each disk's displacement."""
    dx = before.width * np.round((before.pos[:, 0] - after.pos[:, 0]) / before.width)
    if not dx.any():
        return after
    pos = after.pos + np.column_stack([dx, np.zeros(after.n)])
    return Frame.from_arrays(after.width, pos, after.radius, after.mass, after.i, after.j,
                             after.normal, after.fn, after.ft, after.gravity)


def write(cfg: RunConfig, before: Frame, after: Frame, out, sources: dict[str, list],
          engine: str) -> Path:
    """Write ``out/run.h5`` of two imported states (module docstring).

    Args:
        cfg: the configuration CONFIG.
        before, after: the two rest states.
        out: the run folder (created).
        sources: {"before": [paths], "after": [paths]} of the files read.
        engine: what wrote them ("arrays", "lammps").
    """
    if after.n != before.n or not np.allclose(after.radius, before.radius, rtol=1e-12, atol=0):
        raise ForeignStateError(f"{sources['after'][0]}: not the disks of "
                                f"{sources['before'][0]} ({after.n} disks against "
                                f"{before.n}, or other radii)")
    d_max = 2 * float(before.radius.max())
    if abs(d_max - cfg.d_max) > 1e-9 * cfg.d_max:
        raise ForeignStateError(f"particles.diameters: the configuration's largest diameter "
                                f"{cfg.d_max:g} m is not the states' {d_max:g} m")
    if abs(after.width - before.width) > 1e-12 * before.width:
        raise ForeignStateError(f"{sources['after'][0]}: box width {after.width:g} m, the "
                                f"'before' state's is {before.width:g} m")
    after = continuous(before, after)
    stored = override(cfg, {"particles.n": before.n, "box.width_dmax": before.width / d_max})
    prov = {name: [{"file": Path(p).name, "sha256": file_sha256(p)} for p in paths]
            for name, paths in sources.items()}
    skin = stored.skin
    stages = {name: (state_of(f, skin), {"gravity": f.gravity, "imported": True})
              for name, f in (("before", before), ("after", after))}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return write_run(out / "run.h5", status="complete", config=dumps(stored), seed=cfg.seed,
                     progress={"stage": "imported", "results": {},
                               "import": {"engine": engine, "sources": prov}},
                     stages=stages, diagnostics={})
