"""Per-disk stress from contact forces (Love-Weber), tension positive.

For disk A with cell area V_A [m^2] (2D: stress is force per length, N/m)::

    sigma^A = (1/V_A) * sum over contacts c of A of  f^c ⊗ r^c

with f^c the force on A [N] and r^c the vector from A's centre to the contact point [m]
(the middle of the overlap). Under force and moment balance sigma^A is symmetric. The
paper's form takes V_A = pi a_A^2 / gamma (gamma the area fraction) instead of the actual
Voronoi area; both are offered. Increments between two frames of the same disks are
``sigma_after - sigma_before`` with the *before* cell areas for both (the change of the
cells is second order).

Slice averages of per-disk stresses alias with the layering of a pile on a flat base (a
disk belongs wholly to the slice of its centre). :func:`slab_stress` is the alternative
without cells: the coarse-grained contact stress of Goldhirsch (Granular Matter 12, 239,
2010) averaged over a horizontal slab, each contact's f ⊗ b spread along its branch line
(Weinhart et al., Granular Matter 14, 289, 2012, for the wall contacts). It obeys the
momentum balance exactly: its slab mean of sigma_i2 is the slab mean of the method-of-planes
traction (:func:`plane_traction`), so at rest sigma_22 is the weight above
(:func:`weight_stress`) to the residual forces.

Room: stress from contact forces (Love-Weber cells, slabs, method of planes). Imports
``frame``.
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


def _segments(frame: Frame) -> tuple[np.ndarray, np.ndarray]:
    """(C,) start heights [m] and (C, 2) vectors [m] of the line each contact's stress runs
    along: from the centre of i to the centre of j, or to the base contact point."""
    return frame.pos[frame.i, 1], np.where(frame.base[:, None], frame.arm_i, frame.branch)


def _slabs(centres, width) -> tuple[np.ndarray, np.ndarray]:
    """(S, 1) lower and upper edges [m] of the slabs of ``width`` [m] at ``centres`` (S,)."""
    c = np.asarray(centres, dtype=float).reshape(-1, 1)
    return c - 0.5 * width, c + 0.5 * width


def slab_stress(frame: Frame, centres, width: float) -> np.ndarray:
    """Coarse-grained contact stress averaged over horizontal slabs, (S, 2, 2) [N/m].

    For the slab of ``width`` [m] at each of ``centres`` (S,) [m]::

        sigma^s = 1 / (W * width) * sum over contacts c of  f^c ⊗ b^c * lambda_c^s

    with f the force on i [N], b its segment (centre of i to centre of j, or to the base
    contact point) [m] and lambda the fraction of the segment's height span inside the
    slab (a horizontal segment counts wholly in the slab of its height). Tension positive.
    """
    y0, seg = _segments(frame)
    lo = np.minimum(y0, y0 + seg[:, 1])
    hi = np.maximum(y0, y0 + seg[:, 1])
    a, b = _slabs(centres, width)
    span = hi - lo
    flat = span <= 0.0
    inside = np.clip(np.minimum(hi, b) - np.maximum(lo, a), 0.0, None)
    frac = np.where(flat, (lo >= a) & (lo < b), inside / np.where(flat, 1.0, span))
    moments = frame.force[:, :, None] * seg[:, None, :]
    return np.einsum("sc,cab->sab", frac, moments) / (frame.width * width)


def weight_stress(frame: Frame, centres, width: float) -> np.ndarray:
    """(S,) slab means of the vertical stress that carries the weight of the disks above
    [N/m] (slabs of ``width`` [m] at ``centres`` (S,) [m]): ``-(g / W) * mean over the
    slab of M(y)``, M(y) the mass of the disks whose centres lie above y. This is the
    hydrostatic continuum solution sigma_22 = -g * (integral of rho from y to the top)
    with the pile's own density profile; :func:`slab_stress` equals it at rest."""
    a, _ = _slabs(centres, width)
    above = np.clip(frame.pos[None, :, 1] - a, 0.0, width)        # (S, N) [m]
    return -(frame.gravity / frame.width) * (above @ frame.mass) / width
