"""From two rest states to the paper's numbers: per-disk increments, slice profiles, fits,
elastic constants, and the micromechanical predictions beside them.

Conventions: tension positive; 2D stresses and moduli in N/m; heights from the base. The
paper's dimensionless units (``diskpile.units``, l = 1 cm by default) are reported next to
SI: stress' = stress / (m g / l) with m = areal density x l^2, heights in D_max, so a
slope of a stress increment against height is quoted per D_max as the paper's Fig. 2 does.

Interior fits use the slices whose centres lie at least ``exclude_base_dmax`` above the
base and ``exclude_top_dmax`` below the pile top (defaults: one slice width each).

Three references for the vertical stress increment of each slice: the weight above
(``dsigma22_weight``, the hydrostatic solution with the pile's own density profile, exact
at rest), the uniform continuum rho_in dg (y - h_mass) (``dsigma22_continuum``: rho_in
from the interior area fraction, h_mass the height of a uniform layer of that density
and the pile's mass) and, for the slopes, the paper's gamma dg (``slope_dsigma22_
continuum``). Beside the per-disk (cell) slices, the coarse-grained slab stress
(``dsigma*_cg``, :func:`diskpile.measure.stress.slab_stress`) carries the weight above
slice by slice; ``slice_deviation_*`` give the largest interior |slice / reference - 1|.

Room: one pile's measurements from its Frames (stress, strain, fabric, elastic constants
with errors) and the theory each is held against, as the results keys of
:mod:`diskpile.results`. Imports ``config``, ``contacts``, ``frame``, ``measure.elastic``,
``measure.fabric``, ``measure.profiles``, ``measure.strain``, ``measure.stress``,
``measure.tessellation``, ``results``, ``runfile``, ``theory.fluctuation``,
``theory.frozen``, ``theory.moduli``. Long because one function per results section, all
of one pile; split further, each would need the others' Frames and options.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import contacts
from .config import RunConfig, loads
from .frame import Frame
from .runfile import Run, load_run
from .measure import elastic, fabric, profiles, strain, stress
from .measure.tessellation import Tessellation
from .results import MEAN_FIELD, MEAN_FIELD_CONSTANTS, PAIRED, PAIRED_TAIL, PREDICTED
from .theory import fluctuation, frozen, moduli


@dataclass(frozen=True)
class Options:
    """Analysis settings (lengths in units of the largest diameter D_max).

    Attributes:
        slice_dmax: slice width (the paper: 1.5).
        exclude_base_dmax, exclude_top_dmax: interior-fit margins from the base and the top.
        max_changed_fraction: above this fraction of contacts opened, closed or sliding
            after the perturbation the response is flagged as not elastic.
    """

    slice_dmax: float = 1.5
    exclude_base_dmax: float = 1.5
    exclude_top_dmax: float = 1.5
    max_changed_fraction: float = 0.02


def _fit(x, v):
    x, v = np.asarray(x, float), np.asarray(v, float)
    keep = np.isfinite(x) & np.isfinite(v)
    f = profiles.fit_line(x[keep], v[keep])
    return {"slope": f.slope, "slope_err": f.slope_err, "intercept": f.intercept,
            "intercept_err": f.intercept_err, "n": f.n}


@dataclass(frozen=True)
class Geometry:
    """What the measurement of a frame pair needs besides the frames."""

    tess: Tessellation
    h: float
    gamma: float
    inner: np.ndarray       # (N,) disks whose centres lie between the interior margins
    gamma_interior: float   # area fraction of the interior disks [-]
    rho_interior: float     # areal density of the interior [kg/m^2]
    h_mass: float           # height of a uniform interior-density layer of the pile's mass [m]
    d_max: float
    stress_unit: float
    options: Options
    columns: int            # jackknife columns (measure.elastic.column_count)


def increments(before: Frame, after: Frame, tess: Tessellation):
    """Per-disk increments between two frames of the same disks.

    Returns:
        (u (N, 2) displacements [m], dsigma (N, 2, 2) Love-Weber stress increments [N/m]
        with the *before* cell areas, the primary (Delaunay P1) displacement gradient
        (N, 2, 2) [-]).
    """
    u = after.pos - before.pos
    return u, stress.increment(before, after, tess.area), strain.delaunay_gradient(tess, u)


@dataclass(frozen=True)
class _Raw:
    """What a paired comparison of two measurements needs: the estimates before the
    debiasing and their column replicates (measure.elastic), the per-disk displacement
    (N, 2) [m] and stress increments (N, 2, 2) [N/m]."""

    full: dict
    loo: list
    u: np.ndarray
    dsig: np.ndarray


def _measure(before: Frame, after: Frame, geo: Geometry) -> tuple[dict, list, _Raw]:
    """Increments, slice profiles, interior fits and elastic constants of one frame pair
    (the DEM's "after", or a prediction of it); returns (numbers, per-slice rows, the raw
    estimates for paired comparisons)."""
    tess, d_max, unit, options = geo.tess, geo.d_max, geo.stress_unit, geo.options
    y = before.pos[:, 1]
    u, dsig, primary = increments(before, after, tess)
    grad = {"delaunay": primary,
            "voronoi": strain.voronoi_gradient(tess, u),
            "paper": strain.paper_gradient(tess, u, before.radius, geo.gamma)}
    e22 = {k: strain.symmetric(g)[:, 1, 1] for k, g in grad.items()}
    width = options.slice_dmax * d_max
    ok = np.isfinite(e22["delaunay"])
    sl = profiles.slices(y, np.stack([dsig[:, 0, 0], dsig[:, 1, 1], dsig[:, 0, 1]], 1),
                         tess.area, width)
    se = {k: profiles.slices(y[ok], v[ok], tess.mesh_area[ok], width) for k, v in e22.items()}
    phi = profiles.slices(y, np.pi * before.radius**2 / tess.area, tess.area, width).value
    interior = (sl.centre >= options.exclude_base_dmax * d_max) & \
               (sl.centre <= geo.h - options.exclude_top_dmax * d_max)

    def slice_ids(p):
        return np.floor(p.centre / width).astype(int)

    # every strain profile shares the slices of the stress profile
    idx = {c: s for s, c in enumerate(slice_ids(sl))}
    e_sl = {k: np.full(len(sl.centre), np.nan) for k in e22}
    for k, p in se.items():
        for c, v in zip(slice_ids(p), p.value):
            e_sl[k][idx[c]] = v
    if interior.sum() < 3:
        raise ValueError(
            f"{interior.sum()} interior slice(s) of {options.slice_dmax:g} D_max in a pile "
            f"{geo.h / d_max:.3g} D_max tall (base {options.exclude_base_dmax:g}, top "
            f"{options.exclude_top_dmax:g} D_max left out): the fits need 3; use smaller "
            f"slices or margins (diskpile analyse --slice-dmax, --margin-dmax)")
    yi = sl.mean_y[interior] / d_max
    s11 = sl.value[interior, 0] / unit
    s22 = sl.value[interior, 1] / unit
    fits = {"dsigma11": _fit(yi, s11), "dsigma22": _fit(yi, s22),
            "dE22": _fit(yi, e_sl["delaunay"][interior]),
            "dE22_voronoi": _fit(yi, e_sl["voronoi"][interior]),
            "dE22_paper_formula": _fit(yi, e_sl["paper"][interior]),
            "C22": _fit(e_sl["delaunay"][interior], s22),
            "C12": _fit(e_sl["delaunay"][interior], s11)}
    # the independent check of E22 from displacements alone: in the interior the
    # continuum u_y is quadratic in y, so E22 = d<u_y>/dy has slope 2 c2 (per D_max: 2 c2 D)
    inner = geo.inner
    c2, c1, _ = np.polyfit(y[inner] / d_max, u[inner, 1] / d_max, 2)
    fits["dE22_displacement_profile"] = {
        "slope": 2 * c2, "intercept": c1, "n": int(inner.sum()),
        "method": "quadratic least-squares fit of u_y(y) over interior disks"}
    # the exact check of the vertical stress: method of planes at the slice centres
    planes = stress.plane_traction(after, sl.centre) - stress.plane_traction(before, sl.centre)
    fits["dsigma22_planes"] = _fit(sl.centre[interior] / d_max, planes[interior, 1] / unit)
    # the coarse-grained slab stress (no cells, exact momentum balance), the weight above
    # that it carries at rest, and the uniform continuum rho_in dg (y - h_mass)
    cg = stress.slab_stress(after, sl.centre, width) - stress.slab_stress(before, sl.centre, width)
    weight = stress.weight_stress(after, sl.centre, width) \
        - stress.weight_stress(before, sl.centre, width)
    continuum = geo.rho_interior * (after.gravity - before.gravity) * (sl.centre - geo.h_mass)
    fits["dsigma22_cg"] = _fit(yi, cg[interior, 1, 1] / unit)
    fits["dsigma11_cg"] = _fit(yi, cg[interior, 0, 0] / unit)
    fits["C22_cg"] = _fit(e_sl["delaunay"][interior], cg[interior, 1, 1] / unit)
    nu_cg = fits["dsigma11_cg"]["slope"] / fits["dsigma22_cg"]["slope"]
    # the estimators (measure.elastic) on a dense slice grid, with jackknife errors
    f = fields(before, u, dsig, e22["delaunay"], geo)
    full, loo = elastic.replicates(f, before.pos[:, 0], before.width, geo.columns)
    err = elastic.jackknife(loo, full)
    est = elastic.debias(full, err)
    fluct = elastic.slice_fluctuation(f)[slice_ids(sl)]   # per slice, for the rows

    def worst(value, ref):
        return float(np.max(np.abs(value[interior] / ref[interior] - 1.0)))

    numbers = {**est, **{f"{k}_err": v for k, v in err.items()},
               "poisson_ratio_coarse_grained": nu_cg,
               "youngs_modulus_coarse_grained": (1 - nu_cg**2) * fits["C22_cg"]["slope"],
               # the largest |slice / reference - 1| over the interior slices
               "slice_deviation_dsigma22_cells_to_weight": worst(sl.value[:, 1], weight),
               "slice_deviation_dsigma22_cg_to_weight": worst(cg[:, 1, 1], weight),
               "slice_deviation_dsigma22_cg_to_continuum": worst(cg[:, 1, 1], continuum),
               "slice_deviation_weight_to_continuum": worst(weight, continuum),
               "fits": fits}
    rows = []
    for s in range(len(sl.centre)):
        nu_s = sl.value[s, 0] / sl.value[s, 1]
        rows.append({"y_centre_dmax": sl.centre[s] / d_max, "y_mean_dmax": sl.mean_y[s] / d_max,
                     "disks": int(sl.count[s]), "interior": bool(interior[s]),
                     "area_fraction": phi[s],
                     "dsigma11": sl.value[s, 0] / unit, "dsigma22": sl.value[s, 1] / unit,
                     "dsigma12": sl.value[s, 2] / unit,
                     "dsigma22_planes": planes[s, 1] / unit,
                     "dsigma11_cg": cg[s, 0, 0] / unit, "dsigma22_cg": cg[s, 1, 1] / unit,
                     "dsigma12_cg": cg[s, 0, 1] / unit, "dsigma22_weight": weight[s] / unit,
                     "dsigma22_continuum": continuum[s] / unit,
                     "dE22": e_sl["delaunay"][s], "dE22_voronoi": e_sl["voronoi"][s],
                     "dE22_paper_formula": e_sl["paper"][s], "poisson_ratio": nu_s,
                     "youngs_modulus": (1 - nu_s**2) * sl.value[s, 1] / unit
                     / e_sl["delaunay"][s],
                     "strain_fluctuation": fluct[s]})
    return numbers, rows, _Raw(full, loo, u, dsig)


#: the largest relative residual accepted of the unilateral network's solve
UNILATERAL_RESIDUAL = 1e-3



def _predicted(before: Frame, solve, geo: Geometry, dem: _Raw) -> tuple[dict, dict]:
    """A frozen network's prediction (``solve()`` -> :class:`frozen.FrozenResponse`)
    measured as the DEM's increments and compared with the DEM pile by pile.

    Returns:
        (numbers: :data:`PREDICTED` with ``_err``, ``ratio_measured_to`` {key: ratio}
        and ``ratio_measured_to_err``, ``displacement_difference`` and
        ``stress_difference`` (||DEM - prediction|| / ||DEM|| over the disks the
        prediction supports, per-disk displacements and Frobenius norms of the per-disk
        stress increments); facts of the solve). When the load drives a mechanism of
        the network (the solve raises) the numbers are NaN and the solver's one-line
        reason is under "error".
    """
    nan = float("nan")
    try:
        res = solve()
        predicted = frozen.frozen_after_frame(before, res)
    except frozen.FrozenError as e:
        blank = {k: nan for k in PREDICTED} | {f"{k}_err": nan for k in PREDICTED}
        return blank | {"ratio_measured_to": {k: nan for k in PAIRED},
                        "ratio_measured_to_err": {k: nan for k in PAIRED},
                        "displacement_difference": nan, "stress_difference": nan,
                        "fits": {}}, {"error": str(e)}
    frz, _, raw = _measure(before, predicted, geo)
    # paired ratios: the same columns left out of both, so their common noise cancels
    ratio = {k: dem.full[k] / raw.full[k] for k in PAIRED}
    loo = [{k: a[k] / b[k] for k in PAIRED} for a, b in zip(dem.loo, raw.loo)]
    sup = np.ones(before.n, bool)
    sup[res.unsupported] = False
    numbers = {k: frz[k] for k in PREDICTED} | {f"{k}_err": frz[f"{k}_err"] for k in PREDICTED}
    numbers |= {
        "ratio_measured_to": ratio, "ratio_measured_to_err": elastic.jackknife(loo, ratio),
        "displacement_difference": float(np.linalg.norm(dem.u[sup] - raw.u[sup])
                                         / np.linalg.norm(dem.u[sup])),
        "stress_difference": float(np.linalg.norm(dem.dsig[sup] - raw.dsig[sup])
                                   / np.linalg.norm(dem.dsig[sup])),
        "fits": frz["fits"]}
    return numbers, {"n_sliding": int(res.n_sliding),
                     "unsupported": int(np.size(res.unsupported)),
                     "local_modes": int(res.local_modes),
                     "collective_modes": int(res.collective_modes),
                     "opened": int(np.sum(res.opened)), "freed": int(np.sum(res.freed)),
                     "iterations": int(res.iterations),
                     "residual": float(res.residual), "fits": frz["fits"]}


def _prediction_keys(name: str, numbers: dict) -> dict:
    """The results keys of one prediction (:func:`_predicted`) named ``name``."""
    out = {f"{k}_{name}": numbers[k] for k in PREDICTED}
    out |= {f"{k}_{name}_err": numbers[f"{k}_err"] for k in PREDICTED}
    for k in PAIRED:
        key = f"ratio_measured_to_{name}{PAIRED_TAIL[k]}"
        out[key] = numbers["ratio_measured_to"][k]
        out[f"{key}_err"] = numbers["ratio_measured_to_err"][k]
    out[f"displacement_difference_{name}"] = numbers["displacement_difference"]
    out[f"stress_difference_{name}"] = numbers["stress_difference"]
    return out


def mean_field(before: Frame, law, geo: Geometry, dem: _Raw) -> dict:
    """The mean-field rungs of the theory ladder (:data:`diskpile.results.MEAN_FIELD`:
    anisotropic Voigt, particle and pair fluctuation; :mod:`diskpile.theory.fluctuation`)
    on the "before" network's disk-disk springs, averaged over the contacts of the
    interior disks (half a contact per interior end, over the interior cells' area: the
    region of the DEM's slice fits), in the paper's stress unit.

    Errors: the delete-one jackknife over the DEM's columns (a contact end in the column
    of its disk, the column's cells out of the area), and the ratios DEM / prediction
    paired by column as the frozen network's.

    Returns:
        ``<constant>_<name>`` and ``_err`` for the constants of
        :data:`diskpile.results.MEAN_FIELD_CONSTANTS`, ``ratio_measured_to_<name><tail>``
        and ``_err`` (:data:`diskpile.results.PAIRED`), and ``asymmetry_pair_fluctuation``.
    """
    s = fluctuation.springs(before, law)
    col = elastic.columns_of(before.pos[:, 0], before.width, geo.columns)
    end_i, end_j = geo.inner[s.i], geo.inner[s.j]
    cells = geo.tess.area

    def weights(k):
        return 0.5 * ((end_i & (col[s.i] != k)).astype(float)
                      + (end_j & (col[s.j] != k)).astype(float))

    def area(k):
        return float(np.sum(cells[geo.inner & (col != k)]))

    out = {}
    for name, estimate in MEAN_FIELD.items():
        contribution = fluctuation.estimate(s, estimate).contribution / geo.stress_unit
        full = fluctuation.moduli(fluctuation.tensor(contribution, weights(-1), area(-1)))
        loo = [fluctuation.moduli(fluctuation.tensor(contribution, weights(k), area(k)))
               for k in range(geo.columns)]
        err = elastic.jackknife(loo, full)
        for key in MEAN_FIELD_CONSTANTS:
            out[f"{key}_{name}"], out[f"{key}_{name}_err"] = full[key], err[key]
        ratio = {k: dem.full[k] / full[k] for k in PAIRED}
        r_err = elastic.jackknife([{k: a[k] / b[k] for k in PAIRED}
                                   for a, b in zip(dem.loo, loo)], ratio)
        for k in PAIRED:
            key = f"ratio_measured_to_{name}{PAIRED_TAIL[k]}"
            out[key], out[f"{key}_err"] = ratio[k], r_err[k]
        if estimate == "pair":
            out[f"asymmetry_{name}"] = full["asymmetry"]
    return out


def contact_changes(before: Frame, after: Frame, mu: float, mu_base: float) -> dict:
    """Contacts opened, closed and at the Coulomb limit between two frames."""
    def keys(fr):
        return set(zip(fr.i.tolist(), fr.j.tolist()))

    kb, ka = keys(before), keys(after)
    return {"contacts_before": len(kb), "contacts_after": len(ka),
            "opened": len(kb - ka), "closed": len(ka - kb),
            "sliding_after": int(np.sum(contacts.sliding(after.fn, after.ft, after.base, mu,
                                                         mu_base)))}


def frames(run: Run | str | Path) -> tuple[RunConfig, Frame, Frame]:
    """(the configuration, the "before" and "after" Frames) of a run (file)."""
    run = run if isinstance(run, Run) else load_run(run)
    for name in ("before", "after"):
        if name not in run.stages:
            raise ValueError(f"{run.path}: no stage {name!r}; run the whole protocol first")
    before, after = (Frame.from_state(run.stages[s].state, float(run.stages[s].attrs["gravity"]))
                     for s in ("before", "after"))
    return loads(run.config), before, after


def geometry(before: Frame, cfg: RunConfig, options: Options) -> Geometry:
    """The tessellation, pile height, interior and densities of the "before" Frame."""
    d_max = cfg.d_max
    tess = Tessellation.from_frame(before)
    h = float(np.sum(tess.top_length * (before.pos[:, 1] + before.radius))
              / tess.top_length.sum())
    gamma = strain.area_fraction(tess, before.radius)
    y = before.pos[:, 1]
    inner = (y >= options.exclude_base_dmax * d_max) & (y <= h - options.exclude_top_dmax * d_max)
    gamma_in = float(np.sum(np.pi * before.radius[inner] ** 2) / np.sum(tess.area[inner])) \
        if inner.any() else gamma
    rho_in = cfg.particles.areal_density * gamma_in
    h_mass = float(before.mass.sum() / (rho_in * before.width))
    return Geometry(tess, h, gamma, inner, gamma_in, rho_in, h_mass, d_max,
                    cfg.units.stress2d, options, elastic.column_count(before.width / d_max))


def slice_grid(y: np.ndarray, geo: Geometry) -> tuple[float, np.ndarray]:
    """The estimators' dense slice grid for disk heights ``y`` (N,) [m]: (the slice width
    [m], (S,) the slices whose centres lie between the analysis' margins)."""
    d_max, options = geo.d_max, geo.options
    width = options.slice_dmax * d_max
    centre = (np.arange(int(np.floor(y.max() / width)) + 1) + 0.5) * width
    interior = (centre >= options.exclude_base_dmax * d_max) & \
               (centre <= geo.h - options.exclude_top_dmax * d_max)
    return width, interior


def fields(before: Frame, u, dsig, e22, geo: Geometry) -> elastic.Fields:
    """The estimators' per-disk fields (:class:`elastic.Fields`) of the increments ``u``
    (N, 2) [m], ``dsig`` (N, 2, 2) [N/m] and ``e22`` (N,) [-], on the dense slice grid
    (:func:`slice_grid`)."""
    d_max = geo.d_max
    y = before.pos[:, 1]
    width, interior = slice_grid(y, geo)
    return elastic.Fields(y=y, stress=np.stack([dsig[:, 0, 0], dsig[:, 1, 1]], 1)
                          / geo.stress_unit, cell_area=geo.tess.area, e22=e22,
                          mesh_area=geo.tess.mesh_area, uy=u[:, 1], inner=geo.inner,
                          slice_width=width, interior=interior, d_max=d_max)


def elastic_fields(run: Run | str | Path, options: Options = Options()
                   ) -> tuple[elastic.Fields, Frame]:
    """The estimators' fields of a run's gravity change as :func:`analyse` measures them
    (for studies of the estimators, e.g. studies/precision.py), and the "before" Frame."""
    cfg, before, after = frames(run)
    geo = geometry(before, cfg, options)
    u, dsig, grad = increments(before, after, geo.tess)
    return fields(before, u, dsig, strain.symmetric(grad)[:, 1, 1], geo), before


def analyse(run: Run | str | Path, options: Options = Options()) -> tuple[dict, list]:
    """Analyse the "before"/"after" stages of a run.

    Returns:
        (results dict, per-slice rows). Every number carries its unit in its key or in
        ``results["units"]``.
    """
    cfg, before, after = frames(run)
    law = cfg.contact_law()
    units = cfg.units
    d_max = cfg.d_max
    stress_unit = units.stress2d
    geo = geometry(before, cfg, options)
    tess, h, gamma, gamma_in = geo.tess, geo.h, geo.gamma, geo.gamma_interior
    rho_in, h_mass = geo.rho_interior, geo.h_mass
    struct = fabric.structure(before, tess=tess)
    dem, rows, raw = _measure(before, after, geo)
    g_b, g_a = before.gravity, after.gravity
    dg = g_a - g_b
    frz, frozen_info = _predicted(before, lambda: frozen.solve(before, dg, law), geo, raw)
    # the unilateral network releases the forces of opened contacts, which carry the rest
    # state's own imbalance (the rest criterion's ~1e-4): its residual is of that order
    uni, uni_info = _predicted(
        before, lambda: frozen.solve_unilateral(before, dg, law, max_residual=UNILATERAL_RESIDUAL),
        geo, raw)
    fits = dem["fits"]
    nu, C22, E = dem["poisson_ratio"], dem["C22"], dem["youngs_modulus"]

    # geometry for the theories: force-carrying disk-disk contacts over the tessellated area
    disk = ~before.base
    L2 = np.sum(before.branch[disk] ** 2, axis=1)
    A = float(np.sum(tess.area))
    X = float(L2.sum() / A)
    # X with one jackknife column left out (a contact belongs to the column of its disk i)
    col = elastic.columns_of(before.pos[:, 0], before.width, geo.columns)
    x_loo = np.array([np.sum(L2[col[before.i[disk]] != c]) / np.sum(tess.area[col != c])
                      for c in range(geo.columns)])
    x_err = elastic.jackknife([{"X": v} for v in x_loo], {"X": X})["X"]
    # Voigt / measured E', paired by column (E' ~ 1 / S before the debiasing, E_V ~ X)
    voigt_ratio = elastic.jackknife(
        [{"r": v / X / (e["youngs_modulus"] / raw.full["youngs_modulus"])}
         for v, e in zip(x_loo, raw.loo)], {"r": 1.0})["r"]
    k_contacts = 2 * disk.sum() / before.n
    kn_, kt_ = law.kn / units.stiffness, law.kt / units.stiffness
    th = {"voigt": moduli.voigt(X, kn_, kt_),
          "voigt_paper_formula": moduli.voigt_paper(gamma, k_contacts, kn_, kt_),
          "uniform_stress": moduli.uniform_stress(X, kn_, kt_)}
    rho = cfg.particles.areal_density * gamma
    cont_slope = rho * dg * d_max / stress_unit   # d(dsigma22')/d(y/D)

    results = {
        "n_disks": before.n,
        "gravity_before": g_b, "gravity_after": g_a,
        "pile_height_dmax": h / d_max,
        "area_fraction": gamma,
        "contacts_per_disk": k_contacts,
        "contacts_per_disk_with_base": 2 * disk.sum() / before.n + before.base.sum() / before.n,
        "slope_dE22_voronoi": fits["dE22_voronoi"]["slope"],
        "slope_dE22_paper_formula": fits["dE22_paper_formula"]["slope"],
        "slope_dE22_displacement_profile": fits["dE22_displacement_profile"]["slope"],
        "slope_dsigma22_continuum": cont_slope,
        "slope_dsigma22_continuum_interior": rho_in * dg * d_max / stress_unit,
        "slope_dsigma22_planes": fits["dsigma22_planes"]["slope"],
        "slope_dsigma22_cg": fits["dsigma22_cg"]["slope"],
        "slope_dsigma11_cg": fits["dsigma11_cg"]["slope"],
        "area_fraction_interior": gamma_in,
        "pile_height_mass_equivalent_dmax": h_mass / d_max,
        "poisson_ratio_coarse_grained": dem["poisson_ratio_coarse_grained"],
        "youngs_modulus_coarse_grained": dem["youngs_modulus_coarse_grained"],
        **{k: v for k, v in dem.items() if k.startswith("slice_deviation_")},
        **{k: dem[k] for k in raw.full}, **{f"{k}_err": dem[f"{k}_err"] for k in raw.full},
        "jackknife_columns": geo.columns,
        "youngs_modulus_si": E * stress_unit, "youngs_modulus_si_err": dem["youngs_modulus_err"]
        * stress_unit,
        **_prediction_keys("frozen_network", frz),
        **_prediction_keys("frozen_network_unilateral", uni),
        "ratio_frozen_network_to_measured": frz["youngs_modulus"] / E,
        "frozen_network": frozen_info,
        "frozen_network_unilateral": uni_info,
        "poisson_ratio_voigt": th["voigt"].nu, "youngs_modulus_voigt": th["voigt"].E,
        "youngs_modulus_voigt_paper_formula": th["voigt_paper_formula"].E,
        "poisson_ratio_voigt_paper_formula": th["voigt_paper_formula"].nu,
        "poisson_ratio_uniform_stress": th["uniform_stress"].nu,
        "youngs_modulus_uniform_stress": th["uniform_stress"].E,
        **mean_field(before, law, geo, raw),
        "C22_voigt": th["voigt"].M, "C12_voigt": th["voigt"].lam,
        "ratio_voigt_to_measured": th["voigt"].E / E,
        "ratio_voigt_to_measured_err": th["voigt"].E / E * voigt_ratio,
        "youngs_modulus_voigt_err": th["voigt"].E * x_err / X,
        "youngs_modulus_uniform_stress_err": th["uniform_stress"].E * x_err / X,
        "ratio_voigt_paper_formula_to_measured": th["voigt_paper_formula"].E / E,
        "X": X, "X_err": x_err,
        "rattlers": int(struct.contacts.n_rattlers),
        "contacts_per_disk_gap_005": next(
            g["k"] for g in struct.as_dict()["gap"] if abs(g["gap_tol_dmax"] - 0.05) < 1e-12),
        **contact_changes(before, after, law.mu, law.mu_base),
        "structure": struct.as_dict(),
        "fits": fits,
        "theory": {k: v.as_dict() for k, v in th.items()},
        "units": {"stress": f"m g / l = {stress_unit:.6g} N/m (l = {units.length} m)",
                  "height": f"D_max = {d_max} m", "moduli": "same as stress",
                  "slopes": "dimensionless stress (or strain) per D_max of height"},
        "options": options.__dict__,
    }
    stress_slope = stress_unit / d_max      # (m g / l) per D_max -> N/m per m
    changed = results["opened"] + results["closed"] + results["sliding_after"]
    results["elastic_response"] = bool(changed <= options.max_changed_fraction
                                       * results["contacts_before"])
    results["warnings"] = ([] if results["elastic_response"] else [
        f"response not elastic: {results['opened']} contacts opened, {results['closed']} "
        f"closed, {results['sliding_after']} slid (of {results['contacts_before']}); the "
        "elastic constants are fitted to a partly plastic response"]) + (
        [f"{frozen_info['error']}: its predictions are NaN"] if "error" in frozen_info else []) \
        + ([f"unilateral {uni_info['error']}: its predictions are NaN"]
           if "error" in uni_info else [])
    results["si"] = {
        "slope_dsigma11_N_per_m2": results["slope_dsigma11"] * stress_slope,
        "slope_dsigma22_N_per_m2": results["slope_dsigma22"] * stress_slope,
        "slope_dsigma22_continuum_N_per_m2": cont_slope * stress_slope,
        "slope_dE22_per_m": results["slope_dE22"] / d_max,
        **{f"{k}_N_per_m": results[k] * stress_unit
           for k in ("C22", "C12", "youngs_modulus", "youngs_modulus_frozen_network",
                     "youngs_modulus_voigt", "youngs_modulus_voigt_paper_formula",
                     "youngs_modulus_uniform_stress", "C22_frozen_network",
                     "C12_frozen_network")},
    }
    results["ratios_prediction_to_measured"] = {
        name: {"youngs_modulus": pred["E"] / E, "poisson_ratio": pred["nu"] / nu,
               "C22": pred["M"] / C22, "C12": pred["lambda"] / dem["C12"]}
        for name, pred in [("frozen_network", {"E": frz["youngs_modulus"],
                                               "nu": frz["poisson_ratio"], "M": frz["C22"],
                                               "lambda": frz["C12"]})]
        + [(k, v.as_dict()) for k, v in th.items()]}
    return results, rows


#: the factors of the Voigt overestimate, Voigt / DEM = (Voigt / frozen network) x
#: (frozen / unilateral network) x (unilateral network / DEM)
FACTORS = ("voigt_to_frozen_network", "frozen_network_to_unilateral", "unilateral_to_measured")


def voigt_factors(p: dict) -> dict[str, float] | None:
    """The three factors of one pile's (``results``) Voigt / measured E' (:data:`FACTORS`) from its
    paired ratios, or None where one of them is missing or not finite."""
    try:
        vd = float(p["ratio_voigt_to_measured"])
        df = float(p["ratio_measured_to_frozen_network"])
        du = float(p["ratio_measured_to_frozen_network_unilateral"])
    except (KeyError, TypeError, ValueError):
        return None
    if not all(math.isfinite(x) and x > 0 for x in (vd, df, du)):
        return None
    return dict(zip(FACTORS, (vd * df, du / df, 1.0 / du)))


def slices_csv(rows: list) -> str:
    """The per-slice rows as CSV text (a header line, one column per key)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def write(results: dict, rows: list, out: Path) -> tuple[Path, Path]:
    """Write ``analysis.json`` and ``slices.csv`` into ``out`` atomically."""
    from .runfile import atomic_write_text

    out.mkdir(parents=True, exist_ok=True)
    return (atomic_write_text(out / "analysis.json", json.dumps(results, indent=2) + "\n"),
            atomic_write_text(out / "slices.csv", slices_csv(rows)))
