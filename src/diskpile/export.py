"""Export a run for other tools: legacy-VTK polydata for ParaView, a LAMMPS-style dump for
OVITO, CSV tables.

``disks_<stage>.vtk``: one vertex per disk (unwrapped centre, z = 0) with point data
``radius`` [m], ``mass`` [kg], ``velocity`` [m/s], ``omega`` [rad/s], and, when the run has
both "before" and "after", the per-disk increments ``dsigma`` (Love-Weber, N/m, as a 3x3
tensor with zero z row and column) and ``dstrain`` (Delaunay P1 strain, 3x3), plus
``displacement`` [m]. ``contacts_<stage>.vtk``: one line per touching contact between the
two centres (base contacts end at the base point below the disk) with cell data ``fn``,
``ft`` [N] and ``force`` on i [N]. ``disks.dump``: the stages as the frames of one LAMMPS
text dump (OVITO, and any reader of LAMMPS dumps): ``id type x y z radius mass vx vy
omegaz`` (type 1 the smaller disks, 2 the larger; positions unwrapped) and the per-disk
fields as columns, a tensor t as ``t_xx t_xy t_yx t_yy``, a vector v as ``v_x v_y``, the same
in every frame. CSV files hold the same per-disk columns.

Room: exports of a run for other tools (VTK, OVITO dumps, CSV). Imports ``analysis``,
``frame``, ``measure.strain``, ``measure.tessellation``, ``runfile``.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from .analysis import increments
from .frame import Frame, FrameError
from .runfile import Run, atomic_write_text, load_run
from .measure import strain
from .measure.tessellation import Tessellation


def _frame(run: Run, stage: str) -> Frame:
    if stage not in run.stages:
        raise FrameError(f"{run.path}: no stage {stage!r}; it has {', '.join(run.stages)}")
    st = run.stages[stage]
    return Frame.from_state(st.state, float(st.attrs["gravity"]))


def increment_fields(run: Run) -> dict:
    """The per-disk increments between "before" and "after" of a loaded run
    (``displacement`` (N, 2) [m], ``dsigma`` (N, 2, 2) [N/m], ``dstrain`` (N, 2, 2)), or {}
    where it lacks one of them."""
    if not {"before", "after"} <= set(run.stages):
        return {}
    b, a = _frame(run, "before"), _frame(run, "after")
    u, dsigma, grad = increments(b, a, Tessellation.from_frame(b))
    return {"displacement": u, "dsigma": dsigma, "dstrain": strain.symmetric(grad)}


def per_disk_fields(run: Run, stage: str, incr: dict | None = None) -> tuple[Frame, dict]:
    """The Frame of ``stage`` of a loaded run and its per-disk fields
    (name -> (N,) / (N, 2) / (N, 2, 2)); ``incr``: the run's :func:`increment_fields`
    where the caller has them already (None: computed here)."""
    frame = _frame(run, stage)
    st = run.stages[stage].state
    fields = {"radius": frame.radius, "mass": frame.mass, "velocity": st.vel,
              "omega": st.omega}
    fields.update(increment_fields(run) if incr is None else incr)
    return frame, fields


def _vec3(a):
    return np.column_stack([a, np.zeros(len(a))])


def _tensor3(t):
    out = np.zeros((len(t), 3, 3))
    out[:, :2, :2] = t
    return out


def _lines(values) -> str:
    return "\n".join(" ".join(f"{v:.17g}" for v in row) for row in np.atleast_2d(values))


def _int_rows(rows) -> str:
    return "\n".join(" ".join(map(str, r)) for r in np.asarray(rows, dtype=np.int64))


def _data_block(fields: dict) -> list[str]:
    out = []
    for name, v in fields.items():
        v = np.asarray(v, float)
        if v.ndim == 1:
            out += [f"SCALARS {name} double 1", "LOOKUP_TABLE default", _lines(v[:, None])]
        elif v.ndim == 2:
            out += [f"VECTORS {name} double", _lines(_vec3(v))]
        else:
            out += [f"TENSORS {name} double", _lines(_tensor3(v).reshape(-1, 3))]
    return out


def disks_vtk(frame: Frame, fields: dict) -> str:
    """Legacy-VTK polydata text of the disks with their point data."""
    n = frame.n
    return "\n".join(["# vtk DataFile Version 3.0", "diskpile disks", "ASCII",
                      "DATASET POLYDATA", f"POINTS {n} double", _lines(_vec3(frame.pos)),
                      f"VERTICES {n} {2 * n}", _int_rows(np.column_stack(
                          [np.ones(n, int), np.arange(n)])),
                      f"POINT_DATA {n}", *_data_block(fields)]) + "\n"


def contacts_vtk(frame: Frame) -> str:
    """Legacy-VTK polydata text of the contacts as lines with cell data."""
    n, c = frame.n, len(frame.i)
    base = frame.base
    pts = np.concatenate([frame.pos, np.column_stack([frame.pos[frame.i[base], 0],
                                                      np.zeros(base.sum())])])
    j = frame.j.copy()
    j[base] = n + np.arange(base.sum())
    lines = np.column_stack([np.full(c, 2), frame.i, j])
    return "\n".join(["# vtk DataFile Version 3.0", "diskpile contacts", "ASCII",
                      "DATASET POLYDATA", f"POINTS {len(pts)} double", _lines(_vec3(pts)),
                      f"LINES {c} {3 * c}", _int_rows(lines),
                      f"CELL_DATA {c}", *_data_block({"fn": frame.fn, "ft": frame.ft,
                                                       "force": frame.force})]) + "\n"


def _columns(fields: dict) -> dict[str, np.ndarray]:
    """The per-disk fields as named (N,) columns: vectors v_x, v_y; tensors t_xx, t_xy,
    t_yx, t_yy."""
    cols = {}
    for name, v in fields.items():
        v = np.asarray(v, float)
        if v.ndim == 1:
            cols[name] = v
        elif v.ndim == 2:
            cols.update({f"{name}_x": v[:, 0], f"{name}_y": v[:, 1]})
        else:
            cols.update({f"{name}_{a}{b}": v[:, i, k] for i, a in enumerate("xy")
                         for k, b in enumerate("xy")})
    return cols


def disks_dump(stages: list[tuple[str, Frame, dict]]) -> str:
    """LAMMPS text dump of the disks, one frame per (stage, frame, fields) (timestep = its
    place), for OVITO: ``id type x y z radius mass`` and the fields' columns."""
    out = []
    for step, (_, frame, fields) in enumerate(stages):
        radii = np.unique(frame.radius)
        cols = {"id": np.arange(1, frame.n + 1), "type": np.searchsorted(radii, frame.radius) + 1,
                "x": frame.pos[:, 0], "y": frame.pos[:, 1], "z": np.zeros(frame.n),
                "radius": frame.radius, "mass": frame.mass}
        extra = dict(fields)
        extra.pop("radius", None)
        extra.pop("mass", None)
        vel = extra.pop("velocity", None)
        if vel is not None:
            cols.update(vx=vel[:, 0], vy=vel[:, 1])
        if "omega" in extra:
            cols["omegaz"] = extra.pop("omega")
        cols.update(_columns(extra))
        top = float(np.max(frame.pos[:, 1] + frame.radius))
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ATOMS", str(frame.n),
                "ITEM: BOX BOUNDS pp ff pp", f"0 {frame.width:.17g}", f"0 {top:.17g}",
                f"{-frame.radius.max():.17g} {frame.radius.max():.17g}",
                "ITEM: ATOMS " + " ".join(cols)]
        ints = {"id", "type"}
        out += [" ".join(str(int(v)) if k in ints else f"{v:.17g}"
                         for k, v in zip(cols, row)) for row in zip(*cols.values())]
    return "\n".join(out) + "\n"


def disks_csv(frame: Frame, fields: dict) -> str:
    """CSV text: index, x, y [m] and the per-disk fields flattened (xx, xy, yx, yy)."""
    cols = {"index": np.arange(frame.n), "x": frame.pos[:, 0], "y": frame.pos[:, 1],
            **_columns(fields)}
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(cols)
    w.writerows(zip(*cols.values()))
    return buf.getvalue()


def export(run_path, out, stages=("before", "after"), vtk: bool = True,
           csv_tables: bool = False, ovito: bool = False) -> list[Path]:
    """Write the VTK, OVITO (``disks.dump``) and/or CSV files of the given stages into
    ``out``; returns the paths."""
    run = load_run(run_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    incr = increment_fields(run)       # the increments once, for every stage
    frames = [(stage, *per_disk_fields(run, stage, incr)) for stage in stages]
    if ovito:
        written.append(atomic_write_text(out / "disks.dump", disks_dump(frames)))
    for stage, frame, fields in frames:
        if vtk:
            written.append(atomic_write_text(out / f"disks_{stage}.vtk",
                                             disks_vtk(frame, fields)))
            written.append(atomic_write_text(out / f"contacts_{stage}.vtk",
                                             contacts_vtk(frame)))
        if csv_tables:
            written.append(atomic_write_text(out / f"disks_{stage}.csv",
                                             disks_csv(frame, fields)))
    return written
