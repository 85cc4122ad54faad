"""Contact angles and fabric of a pile, and :func:`structure`, every structure measurement
of one frame (packing, coordination, angles, fabric) in one record.

Everything is measured on one :class:`~diskpile.frame.Frame` (N disks, C contacts, a box
periodic in x with width W [m], a flat base at y = 0, a free top) and, where cells are
needed, its :class:`~diskpile.measure.tessellation.Tessellation` (default closure: the top
line on the highest disk top). The area fraction is defined in
:mod:`diskpile.measure.packing`, the coordination in :mod:`diskpile.measure.coordination`.

Definitions (docs/errata.md#other; the paper's §4.3: gamma = 0.83, k = 4.7, contact
angle peaks at pi/3, 2 pi/3 and pi):

**Contact angles**. The angle of a contact normal n = (cos phi, sin phi), folded into
[0, pi) (n and -n are the same contact direction) [rad]. Disk-disk contacts only unless
``include_base`` (a base contact has phi = pi/2). Angles are averaged over *contact
ends* of a set S of disks: every contact appears once for each of its disks in S, so for
S = all disks each disk-disk contact counts twice, which is the plain average over
contacts; for S = the interior disks (``region="interior"``), each interior disk
contributes its own star of contacts, which makes a perfect lattice exactly symmetric.
The **histogram** (:class:`AngleHistogram`) has ``bins`` equal bins of width
w = pi / bins *centred* on k w, k = 0 .. bins - 1: bin 0 is [-w/2, w/2) folded, i.e.
[pi - w/2, pi) together with [0, w/2), and holds both phi = 0 and phi = pi. The default
36 bins (5 degrees) put 0 (= pi), pi/3, pi/2 and 2 pi/3 on bin centres; any multiple of
6 does. The density [1/rad] integrates to 1 over [0, pi); ``force_weighted`` weights
every contact end by its normal force fn.

**Fabric** (:class:`Fabric`). Satake's F = <n (x) n> over the same contact ends (trace 1;
isotropic: I/2), eigenvalues lambda_1 >= lambda_2, the anisotropy
``2 (lambda_1 - lambda_2) / (lambda_1 + lambda_2)`` (= a_2 in the density
``(1 + a_2 cos 2 (phi - theta)) / pi``), the principal direction theta in [0, pi) [rad]
(meaningless when the anisotropy is ~0), and the moduli of the Fourier coefficients
``|<exp(2 m i phi)>|`` for m = 1, 2, 3: ``order2`` (= lambda_1 - lambda_2), ``order4``
(square order: 1 on a square lattice, 0 on a hexagonal one) and ``order6`` (hexatic
order: 1 on a hexagonal lattice, 0 on a square one). In the pi-periodic angle these are
the first three harmonics; ``order6`` is the hexagonal order indicator.

Room: contact angles, fabric and the structure record of one frame. Imports ``errors``,
``frame``, ``measure.coordination``, ``measure.packing``, ``measure.tessellation``,
``results``.
"""


from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..errors import DiskpileError
from ..frame import Frame
from ..results import plain
from .coordination import (DEFAULT_TOLERANCES, Coordination, force_coordination,
                           gap_coordination)
from .packing import bulk_area_fraction, pile_height, voronoi_area_fraction
from .tessellation import Tessellation

#: default number of contact-angle bins on [0, pi) (5 degrees)
DEFAULT_BINS = 36
REGIONS = ("all", "interior")


class FabricError(DiskpileError, ValueError):
    """Inputs that do not give a structure measurement (one line naming the problem)."""


def _freeze(obj):
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            value.flags.writeable = False
    return obj


# -------------------------------------------------------------------- contact angles


def fold_angle(normal: np.ndarray) -> np.ndarray:
    """Angle of unit vectors folded into [0, pi).

    Args:
        normal: ndarray, shape (C, 2).

    Returns:
        ndarray, shape (C,): phi with (cos phi, sin phi) = +-normal, 0 <= phi < pi [rad].
    """
    normal = np.asarray(normal, float).reshape(-1, 2)
    phi = np.mod(np.arctan2(normal[:, 1], normal[:, 0]), np.pi)
    return np.where(phi >= np.pi, 0.0, phi)   # mod can round up to exactly pi


def contact_ends(frame: Frame, region: str = "all", tess: Tessellation | None = None,
                 include_base: bool = False):
    """Contact normals and normal forces per contact end of a set of disks.

    Only force-carrying contacts (fn > 0) are used, as in :func:`force_coordination`.

    Args:
        frame: the Frame.
        region: the disk set S: all disks, or the tessellation's interior
            disks ({"all", "interior"}).
        tess: needed for ``region="interior"`` (built from the frame if not given)
            (Tessellation, optional).
        include_base: include base contacts (normal (0, -1), one end) (bool).

    Returns:
        normal: unit normals, one row per (disk in S, contact) incidence (ndarray, shape (M, 2)).
        fn: the contact's normal force [N] (ndarray, shape (M,)).
    """
    if region not in REGIONS:
        raise FabricError(f"fabric: region must be one of {REGIONS}, got {region!r}")
    base = frame.base
    use = (~base | include_base) & (frame.fn > 0)
    if region == "all":
        w = np.where(base, 1, 2)
    else:
        tess = Tessellation.from_frame(frame) if tess is None else tess
        inner = tess.interior
        w = inner[frame.i].astype(np.int64)
        w += np.where(base, False, inner[np.maximum(frame.j, 0)])
    w = np.where(use, w, 0)
    return np.repeat(frame.normal, w, axis=0), np.repeat(frame.fn, w)


@dataclass(frozen=True)
class AngleHistogram:
    """Probability density of the folded contact angle on [0, pi).

    Attributes:
        centers: bin centres k pi / B [rad]; bin 0 (centre 0) also holds angles near
            pi (ndarray, shape (B,)).
        edges: bin edges (k - 1/2) pi / B [rad], from -pi/(2B) to pi - pi/(2B); angles in
            [pi - pi/(2B), pi) are counted in bin 0 (ndarray, shape (B + 1,)).
        density: probability density [1/rad]; ``sum(density) * pi / B == 1`` (ndarray, shape (B,)).
        weight: total weight per bin (counts, or summed fn [N] when
            force-weighted) (ndarray, shape (B,)).
        n: number of angles (contact ends) histogrammed (int).
        force_weighted: bool.
    """

    centers: np.ndarray
    edges: np.ndarray
    density: np.ndarray
    weight: np.ndarray
    n: int
    force_weighted: bool

    @property
    def bin_width(self) -> float:
        """pi / B [rad]."""
        return float(np.pi / len(self.centers))

    def closed(self):
        """(B + 1,) centres with pi appended and (B + 1,) densities with bin 0 repeated
        there, to plot the distribution over the closed interval [0, pi] (Fig. 5)."""
        return (np.append(self.centers, np.pi), np.append(self.density, self.density[0]))

    def as_dict(self) -> dict:
        """JSON-able dict: centers_rad, edges_rad, density_per_rad, weight, n,
        force_weighted."""
        return {"centers_rad": plain(self.centers), "edges_rad": plain(self.edges),
                "density_per_rad": plain(self.density), "weight": plain(self.weight),
                "n": self.n, "force_weighted": self.force_weighted}


def angle_histogram(angles: np.ndarray, bins: int = DEFAULT_BINS,
                    weights: np.ndarray | None = None) -> AngleHistogram:
    """Histogram of folded angles as a probability density on [0, pi).

    Args:
        angles: angles [rad], any range (folded modulo pi here) (ndarray, shape (M,)).
        bins: number of bins B, centred on k pi / B (module docstring) (int).
        weights: non-negative weights (e.g. fn [N]); default 1 each (ndarray, shape (M,), optional).

    Returns:
        AngleHistogram: density all zero when there are no angles or the weights sum to zero.
    """
    if int(bins) < 1:
        raise FabricError(f"fabric: bins must be >= 1, got {bins!r}")
    bins = int(bins)
    phi = np.mod(np.asarray(angles, float).reshape(-1), np.pi)
    w = np.ones(len(phi)) if weights is None else np.asarray(weights, float).reshape(-1)
    if len(w) != len(phi):
        raise FabricError("fabric: weights and angles differ in length")
    width = np.pi / bins
    idx = np.floor(phi / width + 0.5).astype(np.int64) % bins
    weight = np.bincount(idx, w, minlength=bins)
    total = weight.sum()
    density = weight / (total * width) if total > 0 else np.zeros(bins)
    centers = np.arange(bins) * width
    edges = (np.arange(bins + 1) - 0.5) * width
    return _freeze(AngleHistogram(centers, edges, density, weight, int(len(phi)),
                                  weights is not None))


# ---------------------------------------------------------------------------- fabric


@dataclass(frozen=True)
class Fabric:
    """Satake fabric tensor and angular order of a set of contact normals.

    Attributes:
        tensor: F = <n (x) n> (dimensionless, trace 1); NaN when there are no
            normals (ndarray, shape (2, 2)).
        eigenvalues: lambda_1 >= lambda_2 (ndarray, shape (2,)).
        anisotropy: 2 (lambda_1 - lambda_2) / (lambda_1 + lambda_2) (float).
        direction: angle in [0, pi) of the eigenvector of lambda_1 [rad] (float).
        order2, order4, order6: |<exp(2 i phi)>|, |<exp(4 i phi)>|, |<exp(6 i phi)>| (weighted
            means); order6 is the hexatic order (float).
        n: number of normals (contact ends) (int).
    """

    tensor: np.ndarray
    eigenvalues: np.ndarray
    anisotropy: float
    direction: float
    order2: float
    order4: float
    order6: float
    n: int

    def as_dict(self) -> dict:
        """JSON-able dict: tensor (2x2 list), eigenvalues, anisotropy, direction_rad,
        order2, order4, order6, n (all dimensionless but the direction)."""
        d = {f.name: plain(getattr(self, f.name)) for f in fields(self)}
        d["direction_rad"] = d.pop("direction")
        return d


def fabric_from_normals(normal: np.ndarray, weights: np.ndarray | None = None) -> Fabric:
    """Fabric tensor of unit normals.

    Args:
        normal: unit normals (sign irrelevant) (ndarray, shape (M, 2)).
        weights: non-negative weights; default 1 each (ndarray, shape (M,), optional).

    Returns:
        The Fabric.
    """
    normal = np.asarray(normal, float).reshape(-1, 2)
    w = np.ones(len(normal)) if weights is None else np.asarray(weights, float).reshape(-1)
    if len(w) != len(normal):
        raise FabricError("fabric: weights and normals differ in length")
    total = w.sum()
    if len(normal) == 0 or not total > 0:
        nan = float("nan")
        return _freeze(Fabric(np.full((2, 2), nan), np.full(2, nan), nan, nan, nan, nan,
                              nan, int(len(normal))))
    tensor = np.einsum("c,ci,cj->ij", w, normal, normal) / total
    tensor = 0.5 * (tensor + tensor.T)
    val, vec = np.linalg.eigh(tensor)
    val, vec = val[::-1], vec[:, ::-1]
    phi = fold_angle(normal)
    order = [abs(np.sum(w * np.exp(2j * m * phi)) / total) for m in (1, 2, 3)]
    return _freeze(Fabric(
        tensor=tensor, eigenvalues=val.copy(),
        anisotropy=float(2 * (val[0] - val[1]) / (val[0] + val[1])),
        direction=float(fold_angle(vec[:, 0][None])[0]),
        order2=float(order[0]), order4=float(order[1]), order6=float(order[2]),
        n=int(len(normal))))


def fabric(frame: Frame, region: str = "all", tess: Tessellation | None = None,
           include_base: bool = False, force_weighted: bool = False) -> Fabric:
    """Fabric of a frame's contact network over the contact ends of a disk set.

    Args:
        frame: the Frame.
        region: see :func:`contact_ends` ({"all", "interior"}).
        tess: for ``region="interior"`` (Tessellation, optional).
        include_base: include base contacts (bool).
        force_weighted: weight by fn (bool).

    Returns:
        The Fabric.
    """
    normal, fn = contact_ends(frame, region, tess, include_base)
    return fabric_from_normals(normal, fn if force_weighted else None)


def contact_histogram(frame: Frame, bins: int = DEFAULT_BINS, region: str = "all",
                      tess: Tessellation | None = None, include_base: bool = False,
                      force_weighted: bool = False) -> AngleHistogram:
    """Contact-angle density of a frame (module docstring; the paper's Fig. 5).

    Args:
        frame: the Frame.
        bins: number of bins on [0, pi) (int).
        region, tess, include_base, force_weighted: as in :func:`fabric`.

    Returns:
        The AngleHistogram.
    """
    normal, fn = contact_ends(frame, region, tess, include_base)
    return angle_histogram(fold_angle(normal), bins, fn if force_weighted else None)


# ------------------------------------------------------------------------- structure


@dataclass(frozen=True)
class Structure:
    """All structure measurements of one frame (definitions in the module docstring).

    Attributes:
        n_disks: int.
        d_max: largest diameter D_max [m] (float).
        height: pile height h, mean top-surface height [m] (float).
        area_fraction_bulk: sum(pi a^2) / (W h) (float).
        area_fraction_voronoi: sum(pi a^2) / sum(cell area), all cells (float).
        area_fraction_voronoi_nonsurface: the same over interior and base cells (float).
        area_fraction_voronoi_interior: the same over interior cells only (float).
        n_interior, n_surface, n_base_cells: tessellation cell counts by kind (int).
        contacts: force network (fn > 0) (Coordination).
        gap: geometric networks, one per gap tolerance (tuple of Coordination).
        histogram, histogram_force: contact-angle density over all disk-disk contacts, by count and
            force-weighted (AngleHistogram).
        fabric: over all disk-disk contacts (Fabric).
        fabric_interior: over the contact ends of the interior disks (Fabric).
    """

    n_disks: int
    d_max: float
    height: float
    area_fraction_bulk: float
    area_fraction_voronoi: float
    area_fraction_voronoi_nonsurface: float
    area_fraction_voronoi_interior: float
    n_interior: int
    n_surface: int
    n_base_cells: int
    contacts: Coordination
    gap: tuple
    histogram: AngleHistogram
    histogram_force: AngleHistogram
    fabric: Fabric
    fabric_interior: Fabric

    def as_dict(self) -> dict:
        """JSON-able nested dict. Lengths carry ``_m`` in the key (d_max_m, height_m,
        gap_tol_m), angles ``_rad``, densities ``_per_rad``; everything else is
        dimensionless or a count."""
        d = {f.name: plain(getattr(self, f.name)) for f in fields(self)}
        d["d_max_m"] = d.pop("d_max")
        d["height_m"] = d.pop("height")
        return d


def structure(frame: Frame, tolerances=DEFAULT_TOLERANCES, bins: int = DEFAULT_BINS,
              tess: Tessellation | None = None) -> Structure:
    """Measure the structure of a frame.

    Args:
        frame: the Frame.
        tolerances: gap tolerances in units of D_max for
            :func:`gap_coordination` (sequence of float).
        bins: contact-angle bins on [0, pi) (int).
        tess: default ``Tessellation.from_frame(frame)`` (top line on the highest disk)
            (Tessellation, optional).

    Returns:
        The Structure.
    """
    tess = Tessellation.from_frame(frame) if tess is None else tess
    h = pile_height(frame)
    return Structure(
        n_disks=frame.n, d_max=float(2 * frame.radius.max()), height=h,
        area_fraction_bulk=bulk_area_fraction(frame, h),
        area_fraction_voronoi=voronoi_area_fraction(tess, frame.radius),
        area_fraction_voronoi_nonsurface=voronoi_area_fraction(tess, frame.radius,
                                                               ~tess.surface),
        area_fraction_voronoi_interior=voronoi_area_fraction(tess, frame.radius,
                                                             tess.interior),
        n_interior=int(tess.interior.sum()), n_surface=int(tess.surface.sum()),
        n_base_cells=int(tess.base.sum()),
        contacts=force_coordination(frame, tess),
        gap=gap_coordination(frame, tolerances, tess),
        histogram=contact_histogram(frame, bins),
        histogram_force=contact_histogram(frame, bins, force_weighted=True),
        fabric=fabric(frame, "all"),
        fabric_interior=fabric(frame, "interior", tess))
