"""Frame: the read-only snapshot every measurement takes.

A Frame is engine-agnostic: the native engine, a run file and (later) a LAMMPS dump all
become the same Frame, so measurement, theory and report code is shared. Geometry: a box
periodic in x with width ``width`` [m], a base at y = 0, a free top.

Contacts (C of them) are listed once, ``i`` the disk, ``j`` the other disk or -1 for the
base. ``normal`` points from i to j (to the base: (0, -1)); ``force`` is the force *on i*
[N] (j feels the opposite); ``branch`` is the centre-to-centre vector x_j - x_i with the
periodic image applied [m] (to the base: (0, -2 y_i), the mirror image); ``arm_i`` and
``arm_j`` are the vectors from each centre to the contact point, taken at the middle of
the overlap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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
        d = self.pos[jj] - self.pos[self.i]
        d[:, 0] -= self.width * np.round(d[:, 0] / self.width)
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
        """Validate and freeze plain arrays (see the class attributes for shapes).

        Raises:
            FrameError: naming the first problem found (shapes, NaN, radii, disks below the
                base, overlaps above 5 % of a radius, bad indices, non-unit normals).
        """
        pos = np.array(pos, dtype=float).reshape(-1, 2)
        radius = np.array(radius, dtype=float).reshape(-1)
        mass = np.array(mass, dtype=float).reshape(-1)
        i = np.array(i, dtype=np.int64).reshape(-1)
        j = np.array(j, dtype=np.int64).reshape(-1)
        normal = np.array(normal, dtype=float).reshape(-1, 2)
        fn = np.array(fn, dtype=float).reshape(-1)
        ft = np.array(ft, dtype=float).reshape(-1)
        n, c = len(radius), len(i)
        if not (width > 0 and np.isfinite(width)):
            raise FrameError(f"frame width must be positive, got {width!r}")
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
        if c and np.abs(np.hypot(*normal.T) - 1).max() > 1e-9:
            raise FrameError("frame: contact normals are not unit vectors")
        frame = cls(float(width), pos, radius, mass, i, j, normal, fn, ft, float(gravity))
        if c:
            worst = np.argmax(frame.overlap / radius[i])
            if frame.overlap[worst] > 0.05 * radius[i[worst]]:
                raise FrameError(f"frame: disks {i[worst]} and {j[worst]} overlap by "
                                 f"{100 * frame.overlap[worst] / radius[i[worst]]:.3g} % of a "
                                 "radius (> 5 %)")
        for a in (pos, radius, mass, i, j, normal, fn, ft):
            a.flags.writeable = False
        return frame

    @classmethod
    def from_state(cls, state: State, gravity: float) -> "Frame":
        """The Frame of an engine State under gravity ``gravity`` [m/s^2]."""
        from .io import contact_list

        c = contact_list(state)
        return cls.from_arrays(state.box.width, state.unwrapped, state.radius, state.mass,
                               c["i"], c["j"], c["normal"], c["fn"], c["ft"], gravity)

    @classmethod
    def from_run(cls, path, stage: str) -> "Frame":
        """The Frame of stored stage ``stage`` of a run file."""
        from .io import load_run

        run = load_run(path)
        if stage not in run.stages:
            raise FrameError(f"{path}: no stage {stage!r}; it has {', '.join(run.stages)}")
        st = run.stages[stage]
        return cls.from_state(st.state, float(st.attrs["gravity"]))
