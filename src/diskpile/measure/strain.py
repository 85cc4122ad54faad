"""Per-disk strain increments between two rest states of the same disks.

Displacements come from unwrapped positions, ``u = pos_after - pos_before`` (N, 2) [m];
the geometry is the :class:`~diskpile.measure.tessellation.Tessellation` of the *before*
frame. Convention: the displacement gradient G_ij = du_i/dx_j, the strain
E = sym(G) (tension positive) and the rotation omega = (G_21 - G_12)/2 (anticlockwise
positive) [rad]. Strains are dimensionless.

The periodic image of disk j at ``pos[j] + s * (width, 0)`` moves by
``u[j] + s * period_displacement``, where ``period_displacement`` (2,) [m] is the change
of the period vector (width, 0) between the frames (zero in a fixed box). A uniform
field u = E.x with x-derivatives is periodic only with period_displacement = W E[:, 0].

Methods (docs/errata.md#strain):

* ``"delaunay"`` (primary): the piecewise-linear (P1) gradient G_T of each disk-mesh
  triangle, averaged over the disk's cell with the kite weights (signed Voronoi area of
  the disk inside T) or the barycentric weights A_T / 3. Exact for every disk, surface
  and base ones included, for a uniform field; the mesh-area-weighted mean is the mean
  P1 gradient over the disk mesh. Cell parts outside the mesh (between the base line or
  the top closing line and the disks) carry no displacement data and are left out.
* ``"voronoi"`` (diagnostic 1): E^A = (1/(2 V_A)) sum_B (u_B - u_A) (x) n^{AB} l^{AB},
  with V_A and l^{AB} the parts inside the disk mesh (the full Voronoi cell and edges for
  an interior disk). Exact for uniform fields only globally: sum_A V_A E^A equals the
  integral of the P1 gradient over the mesh, disk by disk it is not.
* ``"paper"`` (diagnostic 2): the paper's formula as printed,
  E^A = (gamma/(pi a_A^2)) sum_B u^{AB} (x) n^{AB} l^{AB}, u^{AB} = u_A - u_B,
  n^{AB} the unit vector from A to B, l^{AB} the full Voronoi edge, gamma the area
  fraction. It gives about -2 E for a uniform field (docs/errata.md#strain).

The independent check is :func:`profile_strain`: E22(y) = d<u_y>/dy from the
horizontally averaged displacement profile.

Room: strain from displacements on the tessellation (Delaunay, Voronoi, the paper's
formula). Imports ``errors``, ``frame``, ``measure.packing``, ``measure.tessellation``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DiskpileError
from ..frame import Frame
from . import packing
from .tessellation import Tessellation

METHODS = ("delaunay", "voronoi", "paper")
WEIGHTS = ("kite", "barycentric")


class StrainError(DiskpileError, ValueError):
    """Inputs that do not give a strain (one line naming the problem)."""


def symmetric(gradient: np.ndarray) -> np.ndarray:
    """Symmetric part of gradients.

    Args:
        gradient: ndarray, shape (..., 2, 2).

    Returns:
        ndarray, shape (..., 2, 2): (G + G^T) / 2, the strain (dimensionless, tension positive).
    """
    return 0.5 * (gradient + np.swapaxes(gradient, -1, -2))


def rotation(gradient: np.ndarray) -> np.ndarray:
    """Rotation of gradients.

    Args:
        gradient: ndarray, shape (..., 2, 2).

    Returns:
        ndarray, shape (...): (G_21 - G_12) / 2 [rad], anticlockwise positive.
    """
    return 0.5 * (gradient[..., 1, 0] - gradient[..., 0, 1])


def p1_gradient(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Gradient of the linear interpolant of vertex displacements in triangles.

    Args:
        x: vertex positions [m] (consistent unwrapped coordinates) (ndarray, shape (T, 3, 2)).
        u: vertex displacements [m] (ndarray, shape (T, 3, 2)).

    Returns:
        ndarray, shape (T, 2, 2): G_T = [u_B - u_A, u_C - u_A] [x_B - x_A, x_C - x_A]^-1,
            G_ij = du_i/dx_j.
    """
    dx = np.swapaxes(x[:, 1:] - x[:, :1], 1, 2)            # columns: edges from vertex 0
    du = np.swapaxes(u[:, 1:] - u[:, :1], 1, 2)
    det = dx[:, 0, 0] * dx[:, 1, 1] - dx[:, 0, 1] * dx[:, 1, 0]
    inv = np.stack([np.stack([dx[:, 1, 1], -dx[:, 0, 1]], -1),
                    np.stack([-dx[:, 1, 0], dx[:, 0, 0]], -1)], 1) / det[:, None, None]
    return du @ inv


def delaunay_gradient(tess: Tessellation, u: np.ndarray, period_displacement=(0.0, 0.0),
                      weights: str = "kite") -> np.ndarray:
    """Primary per-disk displacement gradient: P1 triangle gradients averaged per cell.

    Args:
        tess: tessellation of the reference (before) positions (Tessellation).
        u: displacements [m] (ndarray, shape (N, 2)).
        period_displacement: change of the period vector (width, 0) [m] (module docstring)
            (array_like, shape (2,)).
        weights: weight of triangle T for its vertex A: the signed Voronoi area of A inside T
            (``tess.kite``) or A_T / 3 ({"kite", "barycentric"}).

    Returns:
        ndarray, shape (N, 2, 2): G^A = sum_T w_AT G_T / sum_T w_AT (dimensionless); NaN for a
            disk in no mesh triangle.
    """
    if weights not in WEIGHTS:
        raise StrainError(f"strain: weights must be one of {WEIGHTS}, got {weights!r}")
    u = _displacements(tess, u)
    uv = u[tess.tri] + tess.tri_shift[..., None] * np.asarray(period_displacement, float)
    g = p1_gradient(tess.tri_vertices, uv)
    w = tess.kite if weights == "kite" else np.repeat(tess.tri_area[:, None] / 3, 3, 1)
    total = _scatter(tess.tri.ravel(), w[..., None, None] * g[:, None], tess.n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / np.bincount(tess.tri.ravel(), w.ravel(), tess.n)[:, None, None]


def voronoi_gradient(tess: Tessellation, u: np.ndarray,
                     period_displacement=(0.0, 0.0)) -> np.ndarray:
    """Diagnostic 1: the 1/2-corrected Voronoi edge sum (module docstring).

    Args:
        tess: tessellation of the reference (before) positions (Tessellation).
        u: displacements [m] (ndarray, shape (N, 2)).
        period_displacement: change of the period vector (width, 0) [m] (array_like, shape (2,)).

    Returns:
        ndarray, shape (N, 2, 2): E^A = (1 / (2 V_A)) sum_B (u_B - u_A) (x) n^{AB} l^{AB} with the
            mesh parts V_A = ``tess.mesh_area`` and l = ``tess.mesh_length``; NaN where V_A = 0.
    """
    total = _edge_sum(tess, u, period_displacement, tess.mesh_length)
    with np.errstate(invalid="ignore", divide="ignore"):
        return total / (2 * tess.mesh_area)[:, None, None]


def paper_gradient(tess: Tessellation, u: np.ndarray, radius: np.ndarray, gamma: float,
                   period_displacement=(0.0, 0.0)) -> np.ndarray:
    """Diagnostic 2: the paper's strain formula exactly as printed.

    Args:
        tess: tessellation of the reference (before) positions (Tessellation).
        u: displacements [m] (ndarray, shape (N, 2)).
        radius: disk radii a_A [m] (ndarray, shape (N,)).
        gamma: area fraction (see :func:`area_fraction`) (float).
        period_displacement: change of the period vector (width, 0) [m] (array_like, shape (2,)).

    Returns:
        ndarray, shape (N, 2, 2): E^A = (gamma / (pi a_A^2)) sum_B (u_A - u_B) (x) n^{AB}
            l^{AB}, summed over the Voronoi neighbours among the disks, n^{AB} from A to B,
            l^{AB} = ``tess.length``.
    """
    total = _edge_sum(tess, u, period_displacement, tess.length)
    return -gamma / (np.pi * np.asarray(radius, float) ** 2)[:, None, None] * total


def area_fraction(tess: Tessellation, radius: np.ndarray) -> float:
    """Area fraction of the pile, the default gamma of :func:`paper_gradient`.

    Args:
        tess: tessellation of the disk centres (Tessellation).
        radius: disk radii [m] (ndarray, shape (N,)).

    Returns:
        float: total disk area / (width x mean top), the mean top being the average of
            y_A + a_A over the surface cells weighted by their length on the top line [m].
    """
    radius = np.asarray(radius, float)
    top = np.sum(tess.top_length * (tess.pos[:, 1] + radius)) / tess.top_length.sum()
    return packing.area_fraction(radius, tess.width, top)


@dataclass(frozen=True)
class DisplacementProfile:
    """Horizontally averaged vertical displacement in B height bins.

    Attributes:
        edges: bin edges [m] (ndarray, shape (B + 1,)).
        count: disks per bin (ndarray of int64, shape (B,)).
        y: mean height of the disks in each bin [m] (NaN if empty) (ndarray, shape (B,)).
        uy: mean vertical displacement <u_y> [m] (NaN if empty) (ndarray, shape (B,)).
        duy_dy: d<u_y>/dy at ``y`` (dimensionless): the strain E22(y), by second-order differences
            over the non-empty bins (exact for a quadratic <u_y>(y)), ends included; NaN for empty
            bins and everywhere if fewer than 3 bins hold disks (ndarray, shape (B,)).
    """

    edges: np.ndarray
    count: np.ndarray
    y: np.ndarray
    uy: np.ndarray
    duy_dy: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        """(B,) bin centres [m]."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def profile_strain(y: np.ndarray, uy: np.ndarray, bin_width: float,
                   height: float | None = None) -> DisplacementProfile:
    """The independent check E22(y) = d<u_y>/dy from the displacement profile.

    Args:
        y: reference heights of the disk centres [m] (ndarray, shape (N,)).
        uy: vertical displacements [m] (ndarray, shape (N,)).
        bin_width: bin width [m]; bins start at the base y = 0 (float).
        height: upper end of the binned range [m] (default max(y)); disks above it are
            ignored (float, optional).

    Returns:
        The DisplacementProfile.
    """
    y, uy = np.asarray(y, float), np.asarray(uy, float)
    if not bin_width > 0:
        raise StrainError(f"strain: bin_width must be positive, got {bin_width!r}")
    height = y.max() if height is None else float(height)
    nbin = max(1, int(np.ceil(height / bin_width)))
    edges = np.arange(nbin + 1) * bin_width
    sel = (y >= 0) & (y <= height)
    b = np.minimum((y[sel] / bin_width).astype(np.int64), nbin - 1)
    count = np.bincount(b, minlength=nbin)
    with np.errstate(invalid="ignore", divide="ignore"):
        ymean = np.bincount(b, y[sel], nbin) / count
        umean = np.bincount(b, uy[sel], nbin) / count
    slope = np.full(nbin, np.nan)
    full = count > 0
    if full.sum() >= 3:
        slope[full] = np.gradient(umean[full], ymean[full], edge_order=2)
    return DisplacementProfile(edges, count, ymean, umean, slope)


@dataclass(frozen=True)
class StrainField:
    """Per-disk displacement gradient measured between two frames.

    Attributes:
        method: one of :data:`METHODS` (str).
        tessellation: tessellation of the before frame (Tessellation).
        displacement: u = pos_after - pos_before [m] (ndarray, shape (N, 2)).
        gradient: per-disk gradient G_ij = du_i/dx_j (dimensionless; NaN where undefined)
            (ndarray, shape (N, 2, 2)).
    """

    method: str
    tessellation: Tessellation
    displacement: np.ndarray
    gradient: np.ndarray

    @property
    def strain(self) -> np.ndarray:
        """(N, 2, 2) symmetric part of :attr:`gradient`, tension positive."""
        return symmetric(self.gradient)

    @property
    def rotation(self) -> np.ndarray:
        """(N,) rotation (G_21 - G_12)/2 [rad], anticlockwise positive."""
        return rotation(self.gradient)

    def mean(self, mask: np.ndarray | None = None) -> np.ndarray:
        """Mean gradient over disks, weighted by their mesh area.

        Args:
            mask: disks to include (default: all with a defined gradient; undefined ones are
                always left out) (ndarray of bool, shape (N,), optional).

        Returns:
            ndarray, shape (2, 2): sum_A V_A G^A / sum_A V_A, V_A = ``tessellation.mesh_area`` [m^2]
                (dimensionless). For ``"delaunay"`` and ``"voronoi"`` over all disks this is
                the area mean of the P1 gradient over the disk mesh.
        """
        ok = np.isfinite(self.gradient).all(axis=(1, 2))
        if mask is not None:
            ok &= np.asarray(mask, bool)
        w = self.tessellation.mesh_area[ok]
        return np.einsum("a,aij->ij", w, self.gradient[ok]) / w.sum()


def measure_strain(before: Frame, after: Frame, method: str = "delaunay",
                   weights: str = "kite", gamma: float | None = None,
                   top_gap: float = 0.0) -> StrainField:
    """Per-disk strain increment between two frames of the same disks.

    Args:
        before, after: the two rest states (same disks in the same order,
            unwrapped positions) (Frame).
        method: module docstring ({"delaunay", "voronoi", "paper"}).
        weights: triangle weights of the ``"delaunay"`` method ({"kite", "barycentric"}).
        gamma: area fraction of the ``"paper"`` method (default
            :func:`area_fraction`) (float, optional).
        top_gap: gap [m] above the highest disk of the top closing line
            (:meth:`Tessellation.from_frame`) (float).

    Returns:
        The StrainField.
    """
    if method not in METHODS:
        raise StrainError(f"strain: method must be one of {METHODS}, got {method!r}")
    if after.n != before.n or not np.array_equal(after.radius, before.radius):
        raise StrainError("strain: the frames do not hold the same disks")
    tess = Tessellation.from_frame(before, top_gap=top_gap)
    u = after.pos - before.pos
    dp = (after.width - before.width, 0.0)
    if method == "delaunay":
        g = delaunay_gradient(tess, u, dp, weights)
    elif method == "voronoi":
        g = voronoi_gradient(tess, u, dp)
    else:
        gamma = area_fraction(tess, before.radius) if gamma is None else gamma
        g = paper_gradient(tess, u, before.radius, gamma, dp)
    return StrainField(method, tess, u, g)


def _displacements(tess: Tessellation, u) -> np.ndarray:
    """u as an (N, 2) float array matching the tessellation."""
    u = np.asarray(u, float)
    if u.shape != (tess.n, 2):
        raise StrainError(f"strain: displacements have shape {u.shape}, "
                          f"expected ({tess.n}, 2)")
    return u


def _scatter(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum (K, 2, 2) tensors onto the disks ``index`` (K,): (N, 2, 2)."""
    flat = values.reshape(-1, 4)
    return np.stack([np.bincount(index, flat[:, k], n) for k in range(4)],
                    1).reshape(-1, 2, 2)


def _edge_sum(tess: Tessellation, u, period_displacement, length) -> np.ndarray:
    """(N, 2, 2) sum over each disk's pairs of (u_j - u_i) (x) n^{ij} l: the same tensor
    for both ends (n and u_j - u_i both flip)."""
    u = _displacements(tess, u)
    du = (u[tess.pairs[:, 1]] - u[tess.pairs[:, 0]]
          + tess.shift[:, None] * np.asarray(period_displacement, float))
    t = du[:, :, None] * tess.normal[:, None, :] * length[:, None, None]
    return _scatter(tess.pairs[:, 0], t, tess.n) + _scatter(tess.pairs[:, 1], t, tess.n)
