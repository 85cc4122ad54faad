"""The frozen state of a pile: structure-of-arrays fields, nothing else.

A :class:`State` is everything needed to continue a run bit for bit: the disks, the
forces of the last step (velocity Verlet needs them), and the neighbour list with its
tangential-spring history. Engines copy the arrays in and hand out new States; a State
is never mutated (``dataclasses.replace`` makes changed copies).

Positions are kept *folded at the last neighbour rebuild*: ``pos`` lies in the box up to
half a Verlet skin, ``image`` counts the periods removed, and ``unwrapped`` is always
``pos + image * box.periods`` exactly, continuous across the periodic boundary.

Room: the frozen State of a pile (structure of arrays) and its construction. Imports
``box``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .box import Box


@dataclass(frozen=True)
class Neighbors:
    """Verlet neighbour list with contact history.

    Attributes:
        pairs: (P, 2) int64, disk indices i < j, sorted by (i, j).
        shift: (P, 2) int64, periodic image of j relative to i: the separation is
            ``pos[j] + shift * periods - pos[i]``.
        xi: (P,) tangential spring elongation [m] (0 for pairs not in contact).
        xi_base: (N,) tangential spring against the base [m].
        ref_pos: (N, 2) folded positions at the last rebuild [m].
        skin: Verlet skin [m]; a rebuild happens when a disk has moved skin/2 (an engine
            with exact folds sizes a skin per disk: this is the largest, and such an
            engine lists a State's pairs anew).
    """

    pairs: np.ndarray
    shift: np.ndarray
    xi: np.ndarray
    xi_base: np.ndarray
    ref_pos: np.ndarray
    skin: float


@dataclass(frozen=True)
class ContactForces:
    """Contact forces of the last step.

    Attributes:
        fn: (P,) normal force of each listed pair [N], >= 0, 0 when not touching.
        ft: (P,) tangential force on disk i along t = (-n_y, n_x) [N], n from i to j.
        fn_base: (N,) normal force of the base on each disk [N].
        ft_base: (N,) tangential force of the base along +x on each disk [N].
    """

    fn: np.ndarray
    ft: np.ndarray
    fn_base: np.ndarray
    ft_base: np.ndarray


@dataclass(frozen=True)
class State:
    """Snapshot of N disks.

    Attributes:
        box: the :class:`~diskpile.box.Box`.
        pos: (N, 2) folded positions [m] (see module docstring).
        image: (N, 2) int64 periodic image counts.
        vel: (N, 2) velocities [m/s].
        theta: (N,) rotation angles [rad].
        omega: (N,) angular velocities [rad/s], counter-clockwise positive.
        radius: (N,) radii [m].
        mass: (N,) masses [kg].
        inertia: (N,) moments of inertia [kg m^2] (m r^2 / 2 for disks).
        force: (N, 2) total force of the last step, gravity included [N].
        torque: (N,) total torque of the last step [N m].
        neighbors: :class:`Neighbors`, or None before the first force evaluation.
        contacts: :class:`ContactForces`, or None before the first force evaluation.
        time: simulated time [s].
        step: steps taken.
    """

    box: Box
    pos: np.ndarray
    image: np.ndarray
    vel: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    neighbors: Neighbors | None = None
    contacts: ContactForces | None = None
    time: float = 0.0
    step: int = 0

    @property
    def n(self) -> int:
        """Number of disks."""
        return len(self.radius)

    @property
    def unwrapped(self) -> np.ndarray:
        """(N, 2) unwrapped positions [m]."""
        return self.box.unwrap(self.pos, self.image)

    def replace(self, **changes) -> "State":
        """A copy with the given fields changed."""
        return dataclasses.replace(self, **changes)


def disks(box: Box, pos, radius, areal_density: float, vel=None, omega=None) -> State:
    """Make a State of solid disks at rest (unless ``vel``/``omega`` are given).

    Args:
        box: the box.
        pos: (N, 2) positions [m], folded into the box here.
        radius: (N,) radii [m].
        areal_density: density times thickness [kg/m^2]; mass = areal_density * pi r^2.
        vel: (N, 2) velocities [m/s], default 0.
        omega: (N,) angular velocities [rad/s], default 0.
    """
    pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
    radius = np.array(radius, dtype=np.float64).reshape(-1)
    n = len(radius)
    if len(pos) != n:
        raise ValueError(f"pos has {len(pos)} rows but radius has {n}")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(radius)) and np.all(radius > 0)):
        raise ValueError("positions must be finite and radii positive")
    if not areal_density > 0:
        raise ValueError(f"areal density must be positive, got {areal_density!r}")
    folded, image = box.wrap(pos)
    mass = areal_density * np.pi * radius**2
    vel = np.zeros((n, 2)) if vel is None else np.array(vel, dtype=np.float64).reshape(n, 2)
    omega = np.zeros(n) if omega is None else np.array(omega, dtype=np.float64).reshape(n)
    return State(box=box, pos=folded, image=image, vel=vel, theta=np.zeros(n), omega=omega,
                 radius=radius, mass=mass, inertia=0.5 * mass * radius**2,
                 force=np.zeros((n, 2)), torque=np.zeros(n))


def add_disks(state: State, pos, radius, areal_density: float, vel=None) -> State:
    """Append disks (at rest unless ``vel`` is given) to a State.

    The old disks keep their indices, and their contact springs survive: an
    :class:`~diskpile.native.Engine` built on the result rebuilds the neighbour list and
    carries the springs over. Args as for :func:`disks`.
    """
    new = disks(state.box, pos, radius, areal_density, vel=vel)
    cat = {f: np.concatenate([getattr(state, f), getattr(new, f)])
           for f in ("pos", "image", "vel", "theta", "omega", "radius", "mass", "inertia",
                     "force", "torque")}
    return state.replace(**cat, contacts=None)
