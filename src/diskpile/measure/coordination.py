"""Coordination of a pile: contacts per disk of the force network and of geometric
networks within gap tolerances, and the rattlers.

Measured on one :class:`~diskpile.frame.Frame` and, for ``k_interior``, its
:class:`~diskpile.measure.tessellation.Tessellation`. D_max = 2 max(a) [m].

**Coordination** (:class:`Coordination`). z_i is the number of contacts of disk i, a base
contact counting once for its disk. ``k = (2 P + B) / N`` (with base contacts) and
``k_disk = 2 P / N`` (disk-disk only), P disk-disk pairs, B base contacts. Rattlers are
disks with z_i < 2 (base contacts included), found in one pass (not iterated); ``k`` and
``k_disk`` without rattlers drop the rattlers and every contact they take part in, and
divide by the number of the other disks. ``k_interior`` is the mean z_i over the
tessellation's interior disks. The contacts are either

* the **force network**: the Frame's contacts with fn > 0 (:func:`force_coordination`), or
* **geometric** contacts within a gap tolerance tol [m] (:func:`gap_coordination`): disk
  pairs whose surface gap ``|x_j - x_i| - a_i - a_j`` (nearest periodic image in x) is
  <= tol, and base contacts ``y_i - a_i <= tol``. Default tolerances 0, 0.01, 0.02 and
  0.05 D_max (:data:`DEFAULT_TOLERANCES`). A slack of :data:`GAP_SLACK` D_max (1e-9,
  picometres) is added to every tolerance so that exactly touching disks count at
  tol = 0 despite round-off; DEM overlaps are of order 1e-6 m, far above it.

Room: contact counting: coordination of the force network and of geometric networks,
rattlers. Imports ``contacts``, ``frame``, ``measure.tessellation``, ``results``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..contacts import near_pairs
from ..frame import Frame
from ..results import plain
from .tessellation import Tessellation

#: default gap tolerances in units of D_max
DEFAULT_TOLERANCES = (0.0, 0.01, 0.02, 0.05)
#: slack added to every gap tolerance, in units of D_max (exactly touching disks count)
GAP_SLACK = 1e-9


@dataclass(frozen=True)
class Coordination:
    """Contact counts of one contact network (definitions in the module docstring).

    Attributes:
        gap_tol_m: gap tolerance [m] of a geometric network; None for the
            force network (float or None).
        gap_tol_dmax: the same in units of D_max (float or None).
        n_disks: N (int).
        n_pairs, n_base: disk-disk contacts P and base contacts B (int).
        k, k_disk: (2 P + B) / N and 2 P / N (contacts per disk) (float).
        n_rattlers: disks with fewer than 2 contacts (base contacts included) (int).
        k_nonrattler, k_disk_nonrattler: k and k_disk after removing the rattlers and their contacts
            (per remaining disk; NaN when every disk is a rattler) (float).
        k_interior: mean number of contacts of the tessellation's interior disks (NaN if none or no
            tessellation was given) (float).
        z: contacts of each disk (base contacts included) (ndarray of int64, shape (N,)).
    """

    gap_tol_m: float | None
    gap_tol_dmax: float | None
    n_disks: int
    n_pairs: int
    n_base: int
    k: float
    k_disk: float
    n_rattlers: int
    k_nonrattler: float
    k_disk_nonrattler: float
    k_interior: float
    z: np.ndarray

    def as_dict(self) -> dict:
        """JSON-able dict of the scalars (``z`` left out); key names as the attributes."""
        return {f.name: plain(getattr(self, f.name)) for f in fields(self) if f.name != "z"}


def coordination(n: int, i: np.ndarray, j: np.ndarray, interior: np.ndarray | None = None,
                 gap_tol_m: float | None = None,
                 gap_tol_dmax: float | None = None) -> Coordination:
    """Coordination of a contact list.

    Args:
        n: number of disks N (int).
        i, j: contacts, each listed once; j = -1 marks a base contact (ndarray of int, shape (C,)).
        interior: disks over which ``k_interior`` averages (ndarray of bool, shape (N,), optional).
        gap_tol_m, gap_tol_dmax: stored as given (None for the force network) (float, optional).

    Returns:
        The Coordination.
    """
    i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
    base = j < 0
    z = np.bincount(i, minlength=n) + np.bincount(j[~base], minlength=n)
    rattler = z < 2
    keep = ~rattler[i] & (base | ~rattler[np.maximum(j, 0)])
    pairs, nbase = int(np.sum(~base)), int(np.sum(base))
    kept_pairs, kept_base = int(np.sum(keep & ~base)), int(np.sum(keep & base))
    m = n - int(rattler.sum())
    k_int = float("nan")
    if interior is not None and np.any(interior):
        k_int = float(z[np.asarray(interior, bool)].mean())
    z.flags.writeable = False
    return Coordination(
        gap_tol_m=None if gap_tol_m is None else float(gap_tol_m),
        gap_tol_dmax=None if gap_tol_dmax is None else float(gap_tol_dmax),
        n_disks=int(n), n_pairs=pairs, n_base=nbase, k=(2 * pairs + nbase) / n,
        k_disk=2 * pairs / n, n_rattlers=int(rattler.sum()),
        k_nonrattler=(2 * kept_pairs + kept_base) / m if m else float("nan"),
        k_disk_nonrattler=2 * kept_pairs / m if m else float("nan"),
        k_interior=k_int, z=z)


def force_coordination(frame: Frame, tess: Tessellation | None = None) -> Coordination:
    """Coordination of the force network: the frame's contacts with fn > 0.

    Args:
        frame: the Frame.
        tess: for ``k_interior`` (its ``interior`` flags) (Tessellation, optional).

    Returns:
        Coordination: with ``gap_tol_m = gap_tol_dmax = None``.
    """
    on = frame.fn > 0
    return coordination(frame.n, frame.i[on], frame.j[on],
                        None if tess is None else tess.interior)


def gap_coordination(frame: Frame, tolerances=DEFAULT_TOLERANCES,
                     tess: Tessellation | None = None) -> tuple[Coordination, ...]:
    """Coordination of geometric contact networks, one per gap tolerance.

    Args:
        frame: the Frame.
        tolerances: gap tolerances in units of D_max (dimensionless); ``GAP_SLACK`` is added to
            each (sequence of float).
        tess: for ``k_interior`` (Tessellation, optional).

    Returns:
        tuple of Coordination: one per tolerance, in the given order.
    """
    tols = np.asarray(tolerances, float).reshape(-1)
    dmax = 2 * frame.radius.max()
    limit = (tols + GAP_SLACK) * dmax
    i, j, gap = near_pairs(frame.pos, frame.radius, frame.width,
                            float(limit.max()) if len(tols) else 0.0)
    base_gap = frame.pos[:, 1] - frame.radius
    interior = None if tess is None else tess.interior
    out = []
    for t, lim in zip(tols, limit):
        on = gap <= lim
        b = np.flatnonzero(base_gap <= lim)
        out.append(coordination(frame.n, np.concatenate([i[on], b]),
                                np.concatenate([j[on], np.full(len(b), -1)]),
                                interior, gap_tol_m=t * dmax, gap_tol_dmax=t))
    return tuple(out)
