"""Elastic constants of a pile from its slice profiles: the estimators, and their standard
errors by a jackknife over columns of disks.

Under a gravity change the continuum solution (the paper's eqs. (stry2), (hooksx), (ey3))
is linear in height: dsigma22 = rho dg (y - h), dsigma11 = nu dsigma22 (lateral
confinement, E11 = 0) and dE22 = dsigma22 / C22, with C22 = E / (1 - nu^2) and
C12 = nu C22. The slice stress follows its line closely; the slice strain scatters about
its line (the per-disk strain fluctuates by ~50 %), so an estimator that regresses on the
slice strain is attenuated (errors in the regressor). The estimators:

* **primary** (``C22``, ``C12``, ``poisson_ratio``, ``youngs_modulus``): the ratio of
  height slopes. Each profile is fitted by least squares against the slices' mean height,
  which carries no error; nu = (d dsigma11/dy) / (d dsigma22/dy) (the paper's eq. (young)
  with the slopes of Figs. 2-3), the compliance S = (d dE22/dy) / (d dsigma22/dy)
  (``compliance_22``), C22 = 1 / S, C12 = nu C22 and E = (1 - nu^2) C22. The strain noise
  enters S linearly, so S is unbiased; 1 / S keeps a second-order bias of relative size
  r^2, r = err(S) / S (~0.25 on one 25 D_max pile, i.e. +6 %), which :func:`debias`
  removes with the jackknife's r. For a pile whose modulus varies with height, S is the
  compliance of the slopes: for C22(y) = C0 (1 + g (y - y0)), to first order
  C22 = C0 / (1 + g (h - y0)), the local modulus near y = 2 y0 - h rather than at y0
  (docs/precision.md).
* diagnostics, as the paper implies them: ``*_fig4_slope``, the least-squares slope of
  slice dsigma against slice dE22 (Fig. 4; attenuated by the factor
  var(E22 line) / var(E22 slices)); ``youngs_modulus_slice_mean``, the mean over the
  interior slices of (1 - nu_s^2) dsigma22_s / dE22_s (Fig. 7; a mean of ratios, unstable
  where a slice's strain is near zero); ``*_reverse_regression``, the inverse slope of
  slice dE22 regressed on slice dsigma22 (unbiased where dsigma22 is exactly linear in y);
  ``*_displacement_profile``, the stress slope over the curvature of the vertical
  displacement, u_y = c0 + c1 y + c2 y^2 fitted to every interior disk (no strain field).
* strain fluctuation: the paper's per slice, mean |dE22_disk - slice mean| / |slice mean|
  averaged over the interior slices (``strain_fluctuation``; it blows up where a slice's
  mean strain is near zero), and ``strain_fluctuation_robust``, the interior mean
  absolute deviation over the interior mean |dE22| of the fitted line (a ratio of means).

Uncertainty: the pile is cut into ``columns`` vertical columns of equal width (x modulo
the period); each estimate is recomputed with one column left out, and the delete-one
jackknife gives its standard error, sqrt((K - 1)/K sum (theta_i - theta_mean)^2). Columns
at least :data:`COLUMN_DMAX` wide are nearly independent samples of the packing, so the
error covers both the strain noise of this pile and the pile-to-pile variation of the
packing that a column samples; on the paper's piles it agrees with the between-seed scatter
(docs/precision.md), while narrower columns, being correlated, give too small an error.

Stresses and moduli are in whatever stress unit the caller's stresses carry (the analysis
passes the paper's m g / l); heights in units of ``d_max`` for the slopes (per D_max, as
the paper's figures).

Room: the estimators of the elastic constants from slice profiles, with jackknife errors.
Imports ``measure.profiles``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .profiles import fit_line

__all__ = ["COLUMN_DMAX", "PRIMARY_MODULI", "Fields", "column_count", "columns_of",
           "debias", "estimate", "jackknife", "replicates", "slice_fluctuation", "slice_means",
           "with_errors"]

#: the moduli proportional to 1 / compliance, debiased by :func:`debias`
PRIMARY_MODULI = ("C22", "C12", "youngs_modulus")

#: the narrowest jackknife column [D_max]: adjacent columns of the paper's piles are
#: correlated below ~6 D_max (docs/precision.md)
COLUMN_DMAX = 6.0


@dataclass(frozen=True)
class Fields:
    """The per-disk fields of one frame pair that the estimators read.

    Attributes:
        y: (N,) height of each disk's centre before the load [m].
        stress: (N, 2) per-disk dsigma11, dsigma22 [stress unit].
        cell_area: (N,) Voronoi cell areas, the stress weights [m^2].
        e22: (N,) per-disk dE22 [-]; NaN where undefined.
        mesh_area: (N,) the strain weights (cell part inside the disk mesh) [m^2].
        uy: (N,) vertical displacement increment [m].
        inner: (N,) disks between the interior margins (the displacement-profile fit).
        slice_width: slice width [m]; slices start at y = 0.
        interior: (S,) bool over slice ids 0..S-1: the slices the fits use.
        d_max: the length unit of heights in the slopes [m].
    """

    y: np.ndarray
    stress: np.ndarray
    cell_area: np.ndarray
    e22: np.ndarray
    mesh_area: np.ndarray
    uy: np.ndarray
    inner: np.ndarray
    slice_width: float
    interior: np.ndarray
    d_max: float

    @property
    def slice_of(self) -> np.ndarray:
        """(N,) slice id of each disk."""
        return np.floor(self.y / self.slice_width).astype(int)


def slice_means(ids, values, weights, n_slices):
    """((S,) weighted means of ``values`` per slice id 0..n_slices-1 (NaN where a slice
    has no weight), (S,) the summed weights)."""
    w = np.bincount(ids, weights=weights, minlength=n_slices)
    s = np.bincount(ids, weights=weights * values, minlength=n_slices)
    with np.errstate(invalid="ignore", divide="ignore"):
        return s / w, w


def _strain_slices(f: Fields, keep: np.ndarray):
    """(slice id of each disk clipped to the grid, the grid's size, dE22 with 0 where
    undefined, the strain weights of the kept disks, the slice means of dE22 and their
    summed weights)."""
    ids = f.slice_of
    ns = len(f.interior)
    ok = np.isfinite(f.e22)
    we = np.where(keep & (ids >= 0) & (ids < ns) & ok, f.mesh_area, 0.0)
    ids_c = np.clip(ids, 0, ns - 1)
    e22 = np.where(ok, f.e22, 0.0)
    e_s, wsum = slice_means(ids_c, e22, we, ns)
    return ids_c, ns, e22, we, e_s, wsum


def _deviation(ids_c, ns, e22, we, e_s):
    """(S,) per slice, the mean over its counted disks of |dE22 - slice mean|, and the
    number of those disks."""
    counted = (we > 0).astype(float)
    return slice_means(ids_c, np.abs(e22 - e_s[ids_c]), counted, ns)


def slice_fluctuation(f: Fields) -> np.ndarray:
    """(S,) the paper's strain fluctuation of every slice of the grid: the mean
    |dE22_disk - slice mean| over the slice's disks / |slice mean| (NaN for a slice
    without strain)."""
    ids_c, ns, e22, we, e_s, _ = _strain_slices(f, np.ones(len(f.y), bool))
    mad, _ = _deviation(ids_c, ns, e22, we, e_s)
    with np.errstate(invalid="ignore", divide="ignore"):
        return mad / np.abs(e_s)


def estimate(f: Fields, keep: np.ndarray | None = None) -> dict[str, float]:
    """Every estimator on the disks ``keep`` ((N,) bool; all when None).

    Returns:
        {key: value}: the slopes (per D_max), the primary constants and the diagnostics
        named in the module docstring, and the two strain fluctuations.
    """
    keep = np.ones(len(f.y), bool) if keep is None else keep
    ids_c, ns, e22, we, e_s, wsum = _strain_slices(f, keep)
    ws = np.where(keep & (f.slice_of >= 0) & (f.slice_of < ns), f.cell_area, 0.0)
    s11, _ = slice_means(ids_c, f.stress[:, 0], ws, ns)
    s22, _ = slice_means(ids_c, f.stress[:, 1], ws, ns)
    yw, _ = slice_means(ids_c, f.y, ws, ns)
    use = f.interior & (wsum > 0) & np.isfinite(s22)
    y = yw[use] / f.d_max
    b11 = fit_line(y, s11[use]).slope
    b22 = fit_line(y, s22[use]).slope
    e_fit = fit_line(y, e_s[use])
    be, ae = e_fit.slope, e_fit.intercept
    nu = b11 / b22
    c22, c12 = b22 / be, b11 / be
    compliance = be / b22
    c22_f4 = fit_line(e_s[use], s22[use]).slope
    c12_f4 = fit_line(e_s[use], s11[use]).slope
    nu_f4 = c12_f4 / c22_f4
    rev22 = 1.0 / fit_line(s22[use], e_s[use]).slope
    # displacement profile: u_y quadratic over the interior disks, dE22/dy = 2 c2 (per D_max)
    m = f.inner & keep
    c2 = np.polyfit(f.y[m] / f.d_max, f.uy[m] / f.d_max, 2)[0]
    c22_disp = b22 / (2 * c2)
    # Fig. 7: per-slice E' = (1 - nu_s^2) dsigma22_s / dE22_s, averaged over the interior
    with np.errstate(invalid="ignore", divide="ignore"):
        nu_s = s11[use] / s22[use]
        e_slice = (1 - nu_s**2) * s22[use] / e_s[use]
    # strain fluctuation: per-disk |E22 - slice mean|, per slice and as a ratio of means
    mad, count = _deviation(ids_c, ns, e22, we, e_s)
    with np.errstate(invalid="ignore", divide="ignore"):
        fluct = mad[use] / np.abs(e_s[use])
    fitted = np.abs(be * y + ae)
    return {
        "slope_dsigma11": b11, "slope_dsigma22": b22, "slope_dE22": be,
        "poisson_ratio": nu, "compliance_22": compliance, "C22": c22, "C12": c12,
        "youngs_modulus": (1 - nu**2) * c22,
        "C22_fig4_slope": c22_f4, "C12_fig4_slope": c12_f4,
        "poisson_ratio_fig4_slope": nu_f4,
        "youngs_modulus_fig4_slope": (1 - nu**2) * c22_f4,
        "C22_reverse_regression": rev22,
        "youngs_modulus_reverse_regression": (1 - nu**2) * rev22,
        "C22_displacement_profile": c22_disp,
        "youngs_modulus_displacement_profile": (1 - nu**2) * c22_disp,
        "youngs_modulus_slice_mean": float(np.mean(e_slice)),
        "strain_fluctuation": float(np.nanmean(fluct)),
        "strain_fluctuation_robust": float(np.sum(mad[use] * count[use])
                                           / np.sum(fitted * count[use])),
    }


def columns_of(x: np.ndarray, width: float, columns: int) -> np.ndarray:
    """(N,) column id 0..columns-1 of each disk: equal-width columns of x modulo the
    period ``width`` [m]."""
    return np.minimum((np.mod(x, width) / width * columns).astype(int), columns - 1)


def jackknife(estimates: list[dict[str, float]], full: dict[str, float]
              ) -> dict[str, float]:
    """Delete-one jackknife standard errors over K groups.

    Args:
        estimates: K dicts of :func:`estimate` (or any {key: float}), each with one group
            left out.
        full: the estimate on all groups (its keys are the keys reported).

    Returns:
        {key: standard error, sqrt((K - 1)/K sum (theta_i - theta_mean)^2)}; NaN where
        K < 2 or a value is not finite.
    """
    k = len(estimates)
    err = {}
    for key, v in full.items():
        th = np.array([e[key] for e in estimates], float)
        ok = k >= 2 and bool(np.all(np.isfinite(th))) and bool(np.isfinite(v))
        err[key] = float(np.sqrt((k - 1) / k * np.sum((th - th.mean()) ** 2))) if ok \
            else float("nan")
    return err


def debias(full: dict[str, float], err: dict[str, float]) -> dict[str, float]:
    """The primary moduli with their second-order bias removed.

    C22, C12 and E are each proportional to 1 / S with S = ``compliance_22`` the
    compliance, which is linear in the strain noise (unbiased); for a relative error
    r = err(S) / S, E[1 / S] = (1 / S_true)(1 + r^2 + ...), so each is multiplied by
    (1 - r^2). Other keys are returned unchanged.
    """
    r2 = (err["compliance_22"] / full["compliance_22"]) ** 2
    factor = 1.0 - r2 if np.isfinite(r2) else 1.0
    return {k: v * factor if k in PRIMARY_MODULI else v for k, v in full.items()}


def replicates(f: Fields, x: np.ndarray, width: float, columns: int
               ) -> tuple[dict[str, float], list[dict[str, float]]]:
    """(:func:`estimate` on all disks, the ``columns`` estimates with one column left out)
    for columns of x [m] in the period ``width`` [m]."""
    col = columns_of(x, width, columns)
    return estimate(f), [estimate(f, col != c) for c in range(columns)]


def with_errors(f: Fields, x: np.ndarray, width: float, columns: int
                ) -> tuple[dict[str, float], dict[str, float]]:
    """:func:`estimate` on all disks, debiased (:func:`debias`), and its jackknife
    errors (:func:`replicates`, :func:`jackknife`)."""
    full, loo = replicates(f, x, width, columns)
    err = jackknife(loo, full)
    return debias(full, err), err


def column_count(width_dmax: float, column_dmax: float = COLUMN_DMAX) -> int:
    """Columns of at least ``column_dmax`` D_max in a pile ``width_dmax`` wide (>= 2)."""
    return max(2, int(width_dmax // column_dmax))
