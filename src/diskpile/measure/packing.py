"""Packing of a pile: its height and area fraction.

Measured on one :class:`~diskpile.frame.Frame` (N disks, a box periodic in x with width W
[m], a flat base at y = 0, a free top) and, for the Voronoi variants, its
:class:`~diskpile.measure.tessellation.Tessellation`. D_max = 2 max(a) is the largest
diameter in the frame [m].

**Area fraction** (dimensionless), three variants:

* *bulk*: ``sum(pi a^2) / (W h)``. The pile height h [m] is the mean height of the top
  surface: the period is cut into ``max(1, floor(W / D_max))`` equal x-bins, in each bin
  the highest disk top ``y + a`` among the disks whose centre (folded into [0, W)) lies
  in the bin is taken, and h is the mean over the non-empty bins (:func:`pile_height`).
* *Voronoi*: ``sum(pi a^2) / sum(cell area)`` over a set of tessellation cells: all cells
  (their areas sum to ``W * top``, the top line touching the highest disk, so this is a
  bulk fraction with h = max(y + a)), the non-surface cells (interior and base cells,
  both closed without reference to the top line) and the interior cells only. The
  interior value is the local packing of the bulk, which is most likely what the
  paper's gamma = 0.83 means.

Room: pile height and area fractions. Imports ``frame``, ``measure.tessellation``.
"""

from __future__ import annotations

import numpy as np

from ..frame import Frame
from .tessellation import Tessellation


def area_fraction(radius: np.ndarray, width: float, height: float) -> float:
    """Total disk area / (W h) of disks of radii ``radius`` (N,) [m] in a box of width
    ``width`` [m] filled to the height ``height`` [m] (dimensionless); the one formula of
    every bulk area fraction (:func:`bulk_area_fraction`,
    :func:`diskpile.measure.strain.area_fraction`)."""
    return float(np.pi * np.sum(radius ** 2) / (width * height))


def pile_height(frame: Frame, bin_width: float | None = None) -> float:
    """Mean height of the top surface of the pile.

    Args:
        frame: uses ``pos`` (N, 2) [m], ``radius`` (N,) [m] and ``width`` [m].
        bin_width: target x-bin width [m]; the period is cut into ``max(1, floor(W / bin_width))``
            equal bins (float, optional). Default D_max.

    Returns:
        float: mean over the non-empty x-bins of the highest disk top ``y + a`` among the disks
            whose centre (folded into [0, W)) lies in the bin [m].
    """
    dmax = 2 * frame.radius.max()
    nbin = max(1, int(np.floor(frame.width / (dmax if bin_width is None else bin_width))))
    x = np.mod(frame.pos[:, 0], frame.width)
    b = np.minimum((x / frame.width * nbin).astype(np.int64), nbin - 1)
    top = np.full(nbin, -np.inf)
    np.maximum.at(top, b, frame.pos[:, 1] + frame.radius)
    return float(top[np.isfinite(top)].mean())


def bulk_area_fraction(frame: Frame, height: float | None = None) -> float:
    """Total disk area / (W h), h the mean top-surface height (:func:`pile_height`).

    Args:
        frame: the Frame.
        height: pile height h [m]; default :func:`pile_height` of the frame (float, optional).

    Returns:
        float: area fraction (dimensionless).
    """
    h = pile_height(frame) if height is None else float(height)
    return area_fraction(frame.radius, frame.width, h)


def voronoi_area_fraction(tess: Tessellation, radius: np.ndarray,
                          cells: np.ndarray | None = None) -> float:
    """Disk area / tessellated area, ``sum(pi a^2) / sum(cell area)`` over a set of cells.

    Args:
        tess: tessellation of the disk centres (``area`` (N,) [m^2]) (Tessellation).
        radius: disk radii [m] (ndarray, shape (N,)).
        cells: the cells to include (e.g. ``tess.interior``); default all
            (ndarray of bool, shape (N,), optional).

    Returns:
        float: area fraction (dimensionless); NaN when no cell is selected.
    """
    radius = np.asarray(radius, float)
    sel = np.ones(tess.n, bool) if cells is None else np.asarray(cells, bool)
    if not sel.any():
        return float("nan")
    return float(np.pi * np.sum(radius[sel] ** 2) / np.sum(tess.area[sel]))
