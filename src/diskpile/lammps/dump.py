"""LAMMPS dumps back to diskpile: a stage's atom and contact dumps become a State.

The atom dump (``write_dump ... custom``, sorted by id) gives positions, images,
velocities, spins, total forces and torques, radii, masses and the base contact of each
disk (``fix wall/gran ... contacts``: flag, force x, force y). The contact dump
(``compute property/local patom1 patom2`` beside ``compute pair/local force p1 p2 p10
p11``, both with ``cutoff radius``) gives, for each touching pair (a, b), the normal force,
the tangential force on a and the branch x_a - x_b with the periodic image applied.

What LAMMPS does not export is rebuilt: the neighbour list (:func:`diskpile.native.neighbors.build`
on the folded positions), the tangential springs from the law itself,
``xi = -(ft + eta_t v_t) / kt`` (exact for sticking and sliding contacts, with v_t from the
full-step velocities of the dump where LAMMPS used half-step ones), and the rotation
angles (LAMMPS keeps none for spheres: 0).

Room: LAMMPS dumps read back into States. Imports ``box``, ``errors``, ``lammps.deck``,
``law``, ``native.neighbors``, ``state``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..box import Box
from ..errors import DiskpileError
from ..law import ContactLaw
from ..native.neighbors import build
from ..state import ContactForces, Neighbors, State
from .deck import ATOM_COLUMNS, CONTACT_COLUMNS


class DumpError(DiskpileError, ValueError):
    """A LAMMPS dump that cannot be read (one line naming the file)."""


def read_dump(path) -> tuple[int, dict[str, np.ndarray]]:
    """Read a one-snapshot LAMMPS text dump (custom or local).

    Returns:
        (timestep, {column name: (rows,) float64 array}).
    """
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
        step = int(lines[lines.index("ITEM: TIMESTEP") + 1])
        head = next(k for k, ln in enumerate(lines)
                    if ln.startswith(("ITEM: ATOMS", "ITEM: ENTRIES")))
        names = lines[head].split()[2:]
        count = int(lines[lines.index("ITEM: NUMBER OF ATOMS" if lines[head].startswith(
            "ITEM: ATOMS") else "ITEM: NUMBER OF ENTRIES") + 1])
        rows = [ln.split() for ln in lines[head + 1:] if ln.strip()]
        data = np.array(rows, dtype=np.float64).reshape(len(rows), len(names))
    except (OSError, ValueError, IndexError, StopIteration) as exc:
        raise DumpError(f"{path}: not a readable LAMMPS dump ({type(exc).__name__})") from None
    if len(rows) != count:
        raise DumpError(f"{path}: {len(rows)} rows where the header says {count} (a cut "
                        "or damaged dump)")
    if not np.isfinite(data).all():
        bad = int(np.argmin(np.isfinite(data).all(axis=1)))
        raise DumpError(f"{path}: a non-finite value in row {bad + 1}")
    return step, {name: data[:, k] for k, name in enumerate(names)}


def _tangential_speed(vel, omega, radius, i, j, normal):
    """(C,) relative tangential speed of the contact points along t = (-n_y, n_x) [m/s],
    as :func:`diskpile.native.contact.pair_contact` computes it."""
    nx, ny = normal[:, 0], normal[:, 1]
    w = omega[i] * radius[i] + omega[j] * radius[j]
    gx = vel[i, 0] - vel[j, 0] - w * ny
    gy = vel[i, 1] - vel[j, 1] + w * nx
    return gy * nx - gx * ny


def to_state(atoms_path, contacts_path, width: float, law: ContactLaw, skin: float,
             time: float, step: int) -> State:
    """The State of one stage from its two dumps.

    Args:
        atoms_path, contacts_path: the stage's dumps (columns :data:`ATOM_COLUMNS`,
            :data:`CONTACT_COLUMNS`).
        width: box width [m]; law: the contact law (for the springs); skin: Verlet skin [m].
        time, step: the State's simulated time [s] and step count.

    Raises:
        DumpError: unreadable dumps, missing ids, or contacts the positions contradict.
    """
    _, a = read_dump(atoms_path)
    _, c = read_dump(contacts_path)
    for path, cols, want in ((atoms_path, a, ATOM_COLUMNS),
                             (contacts_path, c, CONTACT_COLUMNS)):
        missing = [k for k in want if k not in cols]
        if missing:
            raise DumpError(f"{path}: missing columns {', '.join(missing)}")
    n = len(a["id"])
    if not np.array_equal(a["id"], np.arange(1, n + 1)):
        raise DumpError(f"{atoms_path}: atom ids are not 1..{n} in order")
    box = Box(width)
    folded, extra = box.wrap(np.stack([a["x"], a["y"]], axis=1))
    image = extra + np.stack([a["ix"], np.zeros(n)], axis=1).astype(np.int64)
    vel = np.stack([a["vx"], a["vy"]], axis=1)
    omega, radius, mass = a["omegaz"], a["radius"], a["mass"]
    pairs, shift = build(folded, radius, width, 0.0, skin)
    fn, ft, xi = np.zeros(len(pairs)), np.zeros(len(pairs)), np.zeros(len(pairs))
    if len(c["c_pi[1]"]):
        first = c["c_pi[1]"].astype(np.int64) - 1
        second = c["c_pi[2]"].astype(np.int64) - 1
        i, j = np.minimum(first, second), np.maximum(first, second)
        d = np.stack([c["c_pl[4]"], c["c_pl[5]"]], axis=1)          # x_first - x_second
        normal = np.where((first == i)[:, None], -d, d) / np.hypot(*d.T)[:, None]
        p = np.stack([c["c_pl[2]"], c["c_pl[3]"]], axis=1)          # tangential on first
        p = np.where((first == i)[:, None], p, -p)                  # ... now on i
        t_on_i = p[:, 1] * normal[:, 0] - p[:, 0] * normal[:, 1]
        row = np.searchsorted(pairs[:, 0] * n + pairs[:, 1], i * n + j)
        row = np.minimum(row, len(pairs) - 1)
        found = (pairs[row, 0] == i) & (pairs[row, 1] == j)
        sep = folded[j] + shift[row] * box.periods - folded[i]
        if not found.all() or np.abs(np.hypot(*sep.T) - np.hypot(*d.T)).max() > 1e-9 * width:
            raise DumpError(f"{contacts_path}: contacts do not match the positions of "
                            f"{atoms_path}")
        fn[row], ft[row] = c["c_pl[1]"], t_on_i
        vt = _tangential_speed(vel, omega, radius, i, j, normal)
        xi[row] = -(t_on_i + law.eta_t * vt) / law.kt
    on_base = a["f_base[1]"] > 0
    fn_base = np.where(on_base, a["f_base[3]"], 0.0)
    ft_base = np.where(on_base, a["f_base[2]"], 0.0)
    xi_base = np.where(on_base, -(ft_base + law.eta_t * (vel[:, 0] + omega * radius)) / law.kt,
                       0.0)
    return State(box=box, pos=folded, image=image, vel=vel, theta=np.zeros(n), omega=omega,
                 radius=radius, mass=mass, inertia=0.5 * mass * radius**2,
                 force=np.stack([a["fx"], a["fy"]], axis=1), torque=a["tqz"],
                 neighbors=Neighbors(pairs, shift, xi, xi_base, folded.copy(), skin),
                 contacts=ContactForces(fn, ft, fn_base, ft_base), time=time, step=step)
