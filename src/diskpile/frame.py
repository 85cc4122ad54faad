"""Frame: the read-only snapshot every measurement takes.

A Frame is engine-agnostic: the native engine, a run file and the LAMMPS backend (through
its run file) all become the same Frame, so measurement, theory and report code is shared.
Geometry: a box periodic in x with width ``width`` [m], a base at y = 0, a free top.

Contacts (C of them) are listed once, ``i`` the disk, ``j`` the other disk or -1 for the
base. ``normal`` points from i to j (to the base: (0, -1)); ``force`` is the force *on i*
[N] (j feels the opposite); ``branch`` is the centre-to-centre vector x_j - x_i with the
periodic image applied [m] (to the base: (0, -2 y_i), the mirror image); ``arm_i`` and
``arm_j`` are the vectors from each centre to the contact point, taken at the middle of
the overlap.

Room: the one seam between engines and measurement: a frozen snapshot of disks and
contacts. Imports ``box``, ``contacts``, ``errors``, ``runfile``, ``state``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import Box
from .contacts import near_pairs
from .errors import DiskpileError
from .state import State


class FrameError(DiskpileError, ValueError):
    """Arrays that do not make a valid Frame (one line naming the problem)."""


@dataclass(frozen=True)
class Frame:
    """A snapshot of N disks and their C contacts (shapes in the module docstring).

    Attributes:
        width: x period [m].
        pos: (N, 2) unwrapped positions [m].
        radius, mass: (N,) [m], [kg].
        i, j: (C,) contact indices (j = -1: the base).
        normal, force, branch: (C, 2) as in the module docstring.
        fn, ft: (C,) normal force [N] and tangential force on i along (-n_y, n_x) [N].
        gravity: g [m/s^2] acting on the frame.
    """

    width: float
    pos: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    i: np.ndarray
    j: np.ndarray
    normal: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    gravity: float

    @property
    def n(self) -> int:
        """Number of disks."""
        return len(self.radius)

    @property
    def box(self) -> Box:
        """The frame's :class:`~diskpile.box.Box`: periodic in x, a base at y = 0."""
        return Box(self.width)

    @property
    def tangent(self) -> np.ndarray:
        """(C, 2) contact tangents t = (-n_y, n_x)."""
        return np.stack([-self.normal[:, 1], self.normal[:, 0]], axis=1)

    @property
    def force(self) -> np.ndarray:
        """(C, 2) contact force on disk i [N]."""
        return -self.fn[:, None] * self.normal + self.ft[:, None] * self.tangent

    @property
    def base(self) -> np.ndarray:
        """(C,) True for base contacts."""
        return self.j < 0

    @property
    def branch(self) -> np.ndarray:
        """(C, 2) x_j - x_i with the periodic image applied [m]; for the base the mirror
        image (0, -2 y_i)."""
        jj = np.where(self.base, self.i, self.j)
        d = self.box.min_image(self.pos[jj] - self.pos[self.i])
        d[self.base] = np.stack([np.zeros(self.base.sum()),
                                 -2 * self.pos[self.i[self.base], 1]], axis=1)
        return d

    @property
    def overlap(self) -> np.ndarray:
        """(C,) overlap r_i + r_j - |branch| [m] (base: r_i - y_i)."""
        ri = self.radius[self.i]
        disk = ri + self.radius[np.maximum(self.j, 0)] - np.hypot(*self.branch.T)
        return np.where(self.base, ri - self.pos[self.i, 1], disk)

    @property
    def arm_i(self) -> np.ndarray:
        """(C, 2) vector from centre i to the contact point (middle of the overlap) [m]."""
        return (self.radius[self.i] - 0.5 * self.overlap)[:, None] * self.normal

    @property
    def arm_j(self) -> np.ndarray:
        """(C, 2) vector from centre j to the contact point [m] (base rows: undefined,
        returned as the mirror of arm_i)."""
        return self.arm_i - self.branch

    @classmethod
    def from_arrays(cls, width, pos, radius, mass, i, j, normal, fn, ft, gravity) -> "Frame":
        """Validate and freeze plain arrays (see the class attributes for shapes; a frame
        without contacts is valid, its contact arrays empty).

        Raises:
            FrameError: naming the first problem found (non-numeric values, shapes, NaN,
                radii, disks below the base, disks overlapping by more than 5 % of a
                radius whether listed as contacts or not, bad or repeated contacts,
                non-unit normals, gravity).
        """
        width, gravity = _number("width", width), _number("gravity", gravity)
        pos, normal = _array("pos", pos, 2), _array("normal", normal, 2)
        radius, mass, fn, ft = (_array(k, v) for k, v in (("radius", radius),
                                                           ("mass", mass), ("fn", fn),
                                                           ("ft", ft)))
        i, j = _array("i", i, integer=True), _array("j", j, integer=True)
        n, c = len(radius), len(i)
        for name, value in (("width", width), ("gravity", gravity)):
            if not (value > 0 and np.isfinite(value)):
                raise FrameError(f"frame {name} must be positive and finite, got {value!r}")
        if n == 0:
            raise FrameError("frame has no disks")
        if len(pos) != n or len(mass) != n:
            raise FrameError(f"frame: pos has {len(pos)} rows, mass {len(mass)}, radius {n}")
        if any(len(a) != c for a in (j, normal, fn, ft)):
            raise FrameError("frame: contact arrays i, j, normal, fn, ft differ in length")
        for name, a in (("pos", pos), ("radius", radius), ("mass", mass),
                        ("normal", normal), ("fn", fn), ("ft", ft)):
            if not np.all(np.isfinite(a)):
                raise FrameError(f"frame: {name} contains NaN or infinite values")
        if np.any(radius <= 0) or np.any(mass <= 0):
            raise FrameError("frame: radii and masses must be positive")
        low = np.flatnonzero(pos[:, 1] < 0.95 * radius)
        if low.size:
            raise FrameError(f"frame: disk {low[0]} lies below the base "
                             f"(y = {pos[low[0], 1]:.4g} m, radius {radius[low[0]]:.4g} m)")
        if c and (i.min() < 0 or i.max() >= n or j.max() >= n or j.min() < -1
                  or np.any(i == j)):
            raise FrameError("frame: contact indices out of range")
        if c and len(np.unique(np.stack([np.minimum(i, j), np.maximum(i, j)]), axis=1)[0]) < c:
            raise FrameError("frame: a contact is listed twice")
        if c and np.abs(np.hypot(*normal.T) - 1).max() > 1e-9:
            raise FrameError("frame: contact normals are not unit vectors")
        a, b, frac = _worst_overlap(width, pos, radius)
        if frac > 0.05:
            raise FrameError(f"frame: disks {a} and {b} overlap by {100 * frac:.3g} % of a "
                             "radius (> 5 %)")
        for arr in (pos, radius, mass, i, j, normal, fn, ft):
            arr.flags.writeable = False
        return cls(width, pos, radius, mass, i, j, normal, fn, ft, gravity)

    @classmethod
    def from_state(cls, state: State, gravity: float) -> "Frame":
        """The Frame of an engine State under gravity ``gravity`` [m/s^2]."""
        from .runfile import contact_list

        c = contact_list(state)
        return cls.from_arrays(state.box.width, state.unwrapped, state.radius, state.mass,
                               c["i"], c["j"], c["normal"], c["fn"], c["ft"], gravity)

    @classmethod
    def from_run(cls, path, stage: str) -> "Frame":
        """The Frame of stored stage ``stage`` of a run file."""
        from .runfile import load_run

        run = load_run(path)
        if stage not in run.stages:
            raise FrameError(f"{path}: no stage {stage!r}; it has {', '.join(run.stages)}")
        st = run.stages[stage]
        return cls.from_state(st.state, float(st.attrs["gravity"]))


def _number(name, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise FrameError(f"frame {name} must be a number, got {value!r}") from None


def _array(name, value, cols: int | None = None, integer: bool = False) -> np.ndarray:
    """``value`` as a fresh float (or int64) array of shape (n,) or (n, cols)."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise FrameError(f"frame: {name} is not an array of numbers") from None
    if a.size == 0:
        a = a.reshape((0, cols) if cols else (0,))
    if a.ndim != (2 if cols else 1) or (cols and a.shape[1] != cols):
        raise FrameError(f"frame: {name} has shape {a.shape}, expected "
                         f"{f'(n, {cols})' if cols else '(n,)'}")
    if integer:
        if not np.all(a == np.round(a)):    # NaN too
            raise FrameError(f"frame: {name} holds indices that are not integers")
        a = a.astype(np.int64)
    return a


def _worst_overlap(width: float, pos: np.ndarray, radius: np.ndarray):
    """(a, b, overlap / smaller radius) of the most overlapping pair of disks (periodic in
    x), listed as a contact or not; (-1, -1, 0.0) when no two disks overlap."""
    a, b, gap = near_pairs(pos, radius, width, 0.0)
    if not len(a):
        return -1, -1, 0.0
    frac = -gap / np.minimum(radius[a], radius[b])
    k = int(np.argmax(frac))
    return int(a[k]), int(b[k]), float(frac[k])
