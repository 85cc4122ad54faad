"""Per-disk stress from contact forces (Love-Weber), tension positive.

For disk A with cell area V_A [m^2] (2D: stress is force per length, N/m)::

    sigma^A = (1/V_A) * sum over contacts c of A of  f^c ⊗ r^c

with f^c the force on A [N] and r^c the vector from A's centre to the contact point [m]
(the middle of the overlap). Under force and moment balance sigma^A is symmetric. The
paper's form takes V_A = pi a_A^2 / gamma (gamma the area fraction) instead of the actual
Voronoi area; both are offered. Increments between two frames of the same disks are
``sigma_after - sigma_before`` with the *before* cell areas for both (the change of the
cells is second order).
"""

from __future__ import annotations

import numpy as np

from ..frame import Frame


def moment_sums(frame: Frame) -> np.ndarray:
    """(N, 2, 2) sum over each disk's contacts of f ⊗ r [N m] (f on the disk, r from its
    centre to the contact point); base contacts count for their disk only."""
    out = np.zeros((frame.n, 2, 2))
    f = frame.force
    np.add.at(out, frame.i, f[:, :, None] * frame.arm_i[:, None, :])
    disk = ~frame.base
    np.add.at(out, frame.j[disk], (-f[disk])[:, :, None] * frame.arm_j[disk][:, None, :])
    return out


def paper_areas(frame: Frame, gamma: float) -> np.ndarray:
    """(N,) the paper's cell areas pi a^2 / gamma [m^2]."""
    return np.pi * frame.radius**2 / gamma


def per_disk(frame: Frame, areas: np.ndarray) -> np.ndarray:
    """(N, 2, 2) Love-Weber stress of every disk [N/m] for cell ``areas`` (N,) [m^2]."""
    return moment_sums(frame) / np.asarray(areas)[:, None, None]


def increment(before: Frame, after: Frame, areas: np.ndarray) -> np.ndarray:
    """(N, 2, 2) stress increments [N/m] between two frames of the same disks, both
    divided by the *before* cell ``areas`` (N,) [m^2]."""
    if before.n != after.n:
        raise ValueError(f"frames differ in size: {before.n} and {after.n} disks")
    return (moment_sums(after) - moment_sums(before)) / np.asarray(areas)[:, None, None]


def plane_traction(frame: Frame, heights) -> np.ndarray:
    """Stress on horizontal planes by the method of planes, (H, 2) [N/m].

    For a plane at height y0 the disks with centres above it are one free body: the
    contact forces it receives from below act along the branch lines (centre to centre)
    that cross the plane, so ``sigma_i2(y0) = -(1/W) * sum f_i`` over those contacts, f the
    force on the upper disk (tension positive: compression gives sigma_22 < 0). At rest
    this equals minus the weight of the disks above per unit width, exactly up to the
    residual forces, with no cell areas involved.

    Args:
        frame: the snapshot; heights: (H,) plane heights [m] above the base (> 0).

    Returns:
        (H, 2): sigma_12 and sigma_22 on each plane [N/m].
    """
    y0 = np.asarray(heights, dtype=float).reshape(-1)
    disk = ~frame.base
    yi = frame.pos[frame.i[disk], 1]
    yj = frame.pos[frame.j[disk], 1]
    f = frame.force[disk]                          # on i
    lo = np.minimum(yi, yj)[None, :]
    hi = np.maximum(yi, yj)[None, :]
    cross = (lo < y0[:, None]) & (hi > y0[:, None])
    upper = np.where((yi > yj)[:, None], f, -f)     # force on the upper disk of the pair
    return -(cross.astype(float) @ upper) / frame.width
