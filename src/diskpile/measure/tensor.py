"""The pile's stiffness tensor from three load cases, with jackknife errors over columns.

Orthotropic 2D elasticity in Voigt notation (tension positive, gamma = 2 E12)::

    dsigma11 = C11 dE11 + C12 dE22        dsigma12 = C66 dgamma
    dsigma22 = C21 dE11 + C22 dE22

with C12 and C21 kept apart: an elastic (energy-conserving) response has C12 = C21
(Maxwell-Betti), which is what the three cases test. In a laterally periodic layer:

* **gravity** (case a, the paper's): E11 = 0 on average, dsigma22 = rho dg (y - h) linear in
  height, so C22 = slope(dsigma22) / slope(dE22) and C12 = slope(dsigma11) / slope(dE22)
  (:mod:`diskpile.measure.elastic`, ratios of height slopes, debiased);
* **shear** (case b, an added horizontal gravity g_x): dsigma12 = rho g_x (h - y) grows with
  depth and C66 = slope(dsigma12) / slope(dgamma), the same ratio-of-slopes estimator
  (:func:`estimate_shear`; the compliance slope(dgamma) / slope(dsigma12) is linear in the
  strain noise, 1 / compliance is debiased with the jackknife's relative error as C22 is);
* **lateral** (case c, the period and every x scaled by 1 + e): the free surface and the
  unchanged weight keep dsigma22 = 0, so the fields are uniform: dsigma11 = C11 e + C12 dE22
  and 0 = C21 e + C22 dE22. From the interior means (:func:`estimate_lateral`) and C22, C12
  of case a: C21 = (dsigma22 - C22 dE22) / e and C11 = (dsigma11 - C12 dE22) / e
  (:func:`combine`).

Read with the tensor, the paper's isotropic constants become: under a vertical uniaxial
stress E_2 = C22 - C12 C21 / C11 and nu_21 = C12 / C11; under a horizontal one
E_1 = C11 - C12 C21 / C22 and nu_12 = C21 / C22; the isotropic reading (the paper's)
E' = C22 - C12^2 / C22 with nu = C12 / C22. Isotropy ratios: C11 / C22 and
C66 / ((C11 - C12) / 2), both 1 for an isotropic solid.

The errors: every estimate is recomputed with one column of disks left out of *all three
cases at once* (the same disks: the cases start from one rest state), so the tensor, its
ratios and the reciprocity gap get a paired delete-one jackknife error
(:func:`diskpile.measure.elastic.jackknife`).

Room: the stiffness tensor from the slopes of several load cases. Imports
``measure.elastic``, ``measure.profiles``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .elastic import Fields, slice_means
from .profiles import fit_line

__all__ = ["CaseFields", "COMPONENTS", "combine", "debias_shear", "estimate_lateral",
           "estimate_shear"]

#: the tensor's components as reported
COMPONENTS = ("C11", "C22", "C12", "C21", "C66")


@dataclass(frozen=True)
class CaseFields:
    """The per-disk increments of one load case on the estimators' slice grid.

    Attributes:
        y: (N,) height of each disk's centre before the load [m].
        stress: (N, 3) per-disk dsigma11, dsigma22, dsigma12 [stress unit].
        strain: (N, 3) per-disk dE11, dE22, dgamma = 2 dE12 [-]; NaN where undefined.
        cell_area: (N,) Voronoi cell areas, the stress weights [m^2].
        mesh_area: (N,) the strain weights [m^2].
        slice_width: slice width [m]; slices start at y = 0.
        interior: (S,) bool over slice ids 0..S-1: the slices the estimators use.
        d_max: the length unit of heights in the slopes [m].
        u: (N, 2) displacement increments [m] (without the affine part of a lateral
            strain); inner: (N,) the disks between the interior margins.
    """

    y: np.ndarray
    stress: np.ndarray
    strain: np.ndarray
    cell_area: np.ndarray
    mesh_area: np.ndarray
    slice_width: float
    interior: np.ndarray
    d_max: float
    u: np.ndarray
    inner: np.ndarray

    def gravity_fields(self) -> Fields:
        """The same increments as :class:`diskpile.measure.elastic.Fields`, the input of
        the gravity case's estimators (:func:`diskpile.measure.elastic.estimate`)."""
        return Fields(y=self.y, stress=self.stress[:, :2], cell_area=self.cell_area,
                      e22=self.strain[:, 1], mesh_area=self.mesh_area, uy=self.u[:, 1],
                      inner=self.inner, slice_width=self.slice_width,
                      interior=self.interior, d_max=self.d_max)

    def profiles(self, keep: np.ndarray | None = None):
        """Slice means over the interior slices of the disks ``keep`` ((N,) bool; all when
        None): (U,) mean heights [d_max], (U, 3) stresses, (U, 3) strains."""
        keep = np.ones(len(self.y), bool) if keep is None else keep
        ns = len(self.interior)
        ids = np.floor(self.y / self.slice_width).astype(int)
        inside = keep & (ids >= 0) & (ids < ns)
        ids = np.clip(ids, 0, ns - 1)
        ws = np.where(inside, self.cell_area, 0.0)
        ok = np.isfinite(self.strain)
        yw, _ = slice_means(ids, self.y, ws, ns)
        stress = np.column_stack([slice_means(ids, self.stress[:, k], ws, ns)[0]
                                  for k in range(3)])
        strain, wsum = [], []
        for k in range(3):
            we = np.where(inside & ok[:, k], self.mesh_area, 0.0)
            m, w = slice_means(ids, np.where(ok[:, k], self.strain[:, k], 0.0), we, ns)
            strain.append(m)
            wsum.append(w)
        use = self.interior & (np.min(wsum, axis=0) > 0) & np.all(np.isfinite(stress), 1)
        return yw[use] / self.d_max, stress[use], np.column_stack(strain)[use]


def estimate_shear(f: CaseFields, keep: np.ndarray | None = None) -> dict[str, float]:
    """Case b (shear): the height slopes (per D_max) of dsigma12, dgamma, dsigma22 and
    dE22, the compliance ``compliance_66`` = slope(dgamma) / slope(dsigma12) and
    ``C66`` = 1 / compliance_66 (not yet debiased: :func:`debias_shear`); and the
    diagnostic ``C66_displacement_profile``: over a periodic row the mean of dgamma is
    d<u_x>/dy exactly (du_y/dx averages to zero), so u_x = c0 + c1 y + c2 y^2 fitted to
    the interior disks gives slope(dgamma) = 2 c2 without a strain field."""
    keep = np.ones(len(f.y), bool) if keep is None else keep
    y, s, e = f.profiles(keep)
    b12, bg = fit_line(y, s[:, 2]).slope, fit_line(y, e[:, 2]).slope
    m = f.inner & keep
    c2 = np.polyfit(f.y[m] / f.d_max, f.u[m, 0] / f.d_max, 2)[0]
    return {"slope_dsigma12": b12, "slope_dgamma": bg,
            "slope_dsigma22_shear": fit_line(y, s[:, 1]).slope,
            "slope_dE22_shear": fit_line(y, e[:, 1]).slope,
            "compliance_66": bg / b12, "C66": b12 / bg,
            "C66_displacement_profile": b12 / (2 * c2)}


def estimate_lateral(f: CaseFields, keep: np.ndarray | None = None) -> dict[str, float]:
    """Case c (lateral strain): the means over the interior slices of dsigma11, dsigma22
    (0 in the continuum), dE11 (the applied strain, on average) and dE22, and the height
    slope of dsigma11 (0 for a uniform pile; per D_max)."""
    y, s, e = f.profiles(keep)
    return {"dsigma11_lateral": float(np.mean(s[:, 0])),
            "dsigma22_lateral": float(np.mean(s[:, 1])),
            "dE11_lateral": float(np.mean(e[:, 0])), "dE22_lateral": float(np.mean(e[:, 1])),
            "slope_dsigma11_lateral": fit_line(y, s[:, 0]).slope}


def debias_shear(full: dict[str, float], err: dict[str, float]) -> dict[str, float]:
    """``C66`` times (1 - r^2), r = err / value of ``compliance_66`` (the second-order
    bias of 1 / compliance, as :func:`diskpile.measure.elastic.debias` for C22)."""
    r2 = (err["compliance_66"] / full["compliance_66"]) ** 2
    return full | {"C66": full["C66"] * (1.0 - r2 if np.isfinite(r2) else 1.0)}


def combine(a: dict[str, float], b: dict[str, float], c: dict[str, float], strain: float
            ) -> dict[str, float]:
    """The tensor and what it says, from the three cases' estimates.

    Args:
        a: the gravity case's estimates (``C22``, ``C12``: :func:`diskpile.measure.
            elastic.estimate`); b: :func:`estimate_shear`; c: :func:`estimate_lateral`.
        strain: the lateral case's applied strain e [-].

    Returns:
        {C11, C22, C12, C21, C66 [stress unit], ``reciprocity_gap`` (C12 - C21) /
        ((C12 + C21) / 2), ``ratio_C11_to_C22``, ``ratio_C66_to_isotropic`` C66 /
        ((C11 - C12) / 2), ``youngs_modulus_isotropic`` (the paper's reading, C22 -
        C12^2 / C22), ``youngs_modulus_vertical`` E_2, ``youngs_modulus_horizontal`` E_1,
        ``poisson_ratio_vertical`` nu_21 = C12 / C11, ``poisson_ratio_horizontal``
        nu_12 = C21 / C22, ``ratio_isotropic_to_vertical`` E' / E_2}.
    """
    c22, c12 = np.float64(a["C22"]), np.float64(a["C12"])
    e22 = np.float64(c["dE22_lateral"])
    with np.errstate(divide="ignore", invalid="ignore"):   # e.g. C12 = C21 = 0 (square)
        c21 = (c["dsigma22_lateral"] - c22 * e22) / strain
        c11 = (c["dsigma11_lateral"] - c12 * e22) / strain
        c66 = np.float64(b["C66"])
        e_iso = c22 - c12**2 / c22
        e_vert = c22 - c12 * c21 / c11
        out = {"C11": c11, "C22": c22, "C12": c12, "C21": c21, "C66": c66,
               "reciprocity_gap": (c12 - c21) / (0.5 * (c12 + c21)),
               "ratio_C11_to_C22": c11 / c22,
               "ratio_C66_to_isotropic": c66 / (0.5 * (c11 - c12)),
               "youngs_modulus_isotropic": e_iso, "youngs_modulus_vertical": e_vert,
               "youngs_modulus_horizontal": c11 - c12 * c21 / c22,
               "poisson_ratio_vertical": c12 / c11, "poisson_ratio_horizontal": c21 / c22,
               "ratio_isotropic_to_vertical": e_iso / e_vert}
    return {k: float(v) for k, v in out.items()}
