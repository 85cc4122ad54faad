"""The results contract: every top-level key of a pile's results, with its unit, what it is
and how it is obtained, and the paper's value where the paper gives one.

A pile's results are the dict of :func:`diskpile.analysis.analyse` (``analysis.json``),
to which :func:`diskpile.report.report.run_results` adds the run's facts
(``results.json``); an ensemble's ``results.json`` holds one entry (:data:`ENTRY`) per
numeric key of its piles' results and the keys of :data:`ENSEMBLE`. This module is the one
place that declares them: the report's paper column (:data:`PAPER`), the ensemble's table
(:data:`HEADLINE`), the figures' reference lines and the tools' key lists read it, and
``docs/results.md`` is generated from it (:func:`markdown`).

Units are the paper's dimensionless ones (:data:`UNITS`; ``diskpile.units``, l = 1 cm):
stresses and moduli in m g / l with m = areal density x l^2, heights in D_max, slopes per
D_max of height; SI keys say so in their unit.

Room: the typed results contract: every key with its unit, meaning and the paper's value;
the checks against it, and plain JSON values; any layer can read it. Imports ``errors``.
Long because the contract is one table of every key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from numbers import Real

from .errors import DiskpileError

__all__ = ["ENSEMBLE", "ENTRY", "FIELDS", "GROUPS", "HEADLINE", "LADDER", "MEAN_FIELD",
           "MEAN_FIELD_CONSTANTS", "MEASURED", "NESTED",
           "PAIRED", "PAIRED_TAIL", "PAPER", "PREDICTED", "UNITS", "Field", "ResultsError", "check",
           "check_ensemble", "field", "markdown", "paper_value"]


class ResultsError(DiskpileError):
    """A results dict or key that the contract does not declare (one line naming it)."""


#: the unit strings a field may carry, with what each means
UNITS = {
    "-": "dimensionless",
    "count": "an integer count",
    "m g / l": "the paper's 2D stress unit (stresses and moduli): m = areal density x l^2, "
               "l = 1 cm",
    "1 / (m g / l)": "a compliance, the inverse of the stress unit",
    "(m g / l) / D_max": "a stress slope: stress unit per D_max of height",
    "1 / D_max": "a strain slope: per D_max of height",
    "D_max": "a length in largest disk diameters",
    "N/m": "SI 2D stress or modulus",
    "m/s^2": "SI acceleration",
    "s": "seconds",
    "bool": "true or false",
    "text": "a string or a list of strings",
    "nested": "a dict or list, its entries under 'Nested keys' (NESTED)",
}

#: the sections of the table (docs/results.md), in order
GROUPS = {
    "pile": "The pile at rest before the gravity change",
    "increments": "Slopes of the slice profiles of the increments (interior slices)",
    "elastic": "Elastic constants of the DEM and their diagnostics (measure.elastic)",
    "prediction": "Micromechanical predictions (theory.moduli, theory.frozen)",
    "response": "Contact changes: was the response elastic?",
    "run": "Settings, units and the run (the last five: results.json only)",
}

_JACKKNIFE = "delete-one jackknife over columns of the pile"
_PAIRED = "paired delete-one jackknife (the same column left out of the DEM and the prediction)"



def plain(value):
    """A JSON-ready copy of ``value``: NumPy scalars and arrays to Python numbers and
    lists, dict keys to str, records with an ``as_dict`` to their dict. (NumPy is
    imported here, once a call, not with the module: the CLI's parser reads this module.)"""
    import numpy as np

    def convert(v):
        if isinstance(v, dict):
            return {str(k): convert(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [convert(x) for x in v]
        if isinstance(v, np.ndarray):
            return convert(v.tolist())
        if hasattr(v, "as_dict"):
            return v.as_dict()
        if isinstance(v, np.bool_):
            return bool(v)
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.floating):
            return float(v)
        return v

    return convert(value)


@dataclass(frozen=True)
class Field:
    """One top-level key of a pile's results.

    Attributes:
        key: the results key.
        unit: one of :data:`UNITS`.
        description: one line: what it is and how it is obtained.
        paper: the paper's value (in ``unit``), None where the paper gives none.
        group: its section, one of :data:`GROUPS`.
        err: how its standard error ``<key>_err`` is obtained (a field of its own in
            :data:`FIELDS`), None where it has none.
        optional: only some results carry it (results.json does, analysis.json does not).
    """

    key: str
    unit: str
    description: str
    paper: float | None = None
    group: str = ""
    err: str | None = None
    optional: bool = False


def _f(key, unit, description, paper=None, err=None, optional=False) -> Field:
    return Field(key, unit, description, paper=paper, err=err, optional=optional)


def _j(key, unit, description, paper=None) -> Field:
    """A field with a jackknife error."""
    return _f(key, unit, description, paper=paper, err=_JACKKNIFE)


#: the numbers of each frozen-network prediction, with the unit and a label
_PREDICTED = (("poisson_ratio", "-", "Poisson's ratio"),
              ("compliance_22", "1 / (m g / l)", "the compliance S"),
              ("youngs_modulus", "m g / l", "E'"),
              ("C22", "m g / l", "C22"), ("C12", "m g / l", "C12"),
              ("strain_fluctuation", "-", "strain fluctuation (the paper's)"),
              ("strain_fluctuation_robust", "-", "robust strain fluctuation"))
#: the constants paired with the DEM and their key tails
_PAIRED_TAILS = (("youngs_modulus", "", "E'"), ("poisson_ratio", "_poisson_ratio", "nu"),
                 ("C22", "_C22", "C22"), ("C12", "_C12", "C12"))
#: the numbers a frozen-network prediction reports (each with ``_err``), in order
PREDICTED = tuple(k for k, _, _ in _PREDICTED)
#: the constants compared pile by pile with a prediction (ratio measured / predicted)
PAIRED = tuple(k for k, _, _ in _PAIRED_TAILS)
#: the tail of each paired constant's ratio key, ``ratio_measured_to_<prediction><tail>``
PAIRED_TAIL = {k: tail for k, tail, _ in _PAIRED_TAILS}


def _paired(name: str, what: str) -> list[Field]:
    """The keys ``ratio_measured_to_<name><tail>`` of a prediction compared pile by pile."""
    return [_f(f"ratio_measured_to_{name}{tail}", "-",
               f"DEM {label} / {label} of {what}, paired by column", err=_PAIRED)
            for _, tail, label in _PAIRED_TAILS]


def _prediction(name: str, what: str) -> list[Field]:
    """The keys of one frozen-network prediction (analysis._prediction_keys)."""
    out = [_f(f"{k}_{name}", unit, f"{label} of {what}, measured from its 'after' frame "
              f"by the DEM's code", err=_JACKKNIFE) for k, unit, label in _PREDICTED]
    out += _paired(name, what)
    out += [_f(f"displacement_difference_{name}", "-",
               f"||u_DEM - u|| / ||u_DEM|| of {what}, per-disk displacements over the disks "
               f"it supports"),
            _f(f"stress_difference_{name}", "-",
               f"||dsigma_DEM - dsigma|| / ||dsigma_DEM|| of {what}, Frobenius norms of the "
               f"per-disk stress increments over the disks it supports")]
    return out


#: the theory ladder's predictions, stiffest first: (label, the tail of their results keys,
#: ``youngs_modulus<tail>``, ``poisson_ratio<tail>``, ...)
LADDER = (("Voigt, isotropic", "_voigt"), ("Voigt, anisotropic", "_voigt_anisotropic"),
          ("particle fluctuation", "_particle_fluctuation"),
          ("pair fluctuation", "_pair_fluctuation"), ("frozen network", "_frozen_network"),
          ("unilateral network", "_frozen_network_unilateral"),
          ("uniform stress", "_uniform_stress"))

#: the mean-field rungs of the theory ladder: results name -> theory.fluctuation estimate
MEAN_FIELD = {"voigt_anisotropic": "voigt", "particle_fluctuation": "particle",
              "pair_fluctuation": "pair"}
_MEAN_FIELD_WHAT = {
    "voigt_anisotropic": "the anisotropic mean-strain (Voigt) tensor",
    "particle_fluctuation": "particle fluctuation (each disk relaxed in the mean field; the "
                            "energy of that field)",
    "pair_fluctuation": "pair fluctuation (each contact's two disks relaxed together in the "
                        "mean field; the average stress, symmetric part)"}
#: the constants each mean-field rung reports, with the unit and a label
_MEAN_FIELD_CONSTANTS = (("poisson_ratio", "-", "nu = C12 / C22"),
                         ("youngs_modulus", "m g / l", "E' = (1 - nu^2) C22"),
                         ("C11", "m g / l", "C1111"), ("C22", "m g / l", "C2222"),
                         ("C12", "m g / l", "C1122"), ("C66", "m g / l", "C1212"))
MEAN_FIELD_CONSTANTS = tuple(k for k, _, _ in _MEAN_FIELD_CONSTANTS)


def _mean_field(name: str) -> list[Field]:
    """The keys of one mean-field rung (analysis.mean_field)."""
    what = _MEAN_FIELD_WHAT[name]
    return [_j(f"{k}_{name}", unit, f"{label} of {what}, on the interior disks' contacts")
            for k, unit, label in _MEAN_FIELD_CONSTANTS] + _paired(name, what)


_FROZEN = "the frozen (bonded, linear) contact network, sparse solve K dq = dF"
_UNILATERAL = "the unilateral frozen network (no tension, Coulomb cap; active set)"

_TABLE = {
    "pile": [
        _f("n_disks", "count", "number of disks"),
        _f("gravity_before", "m/s^2", "gravity of the 'before' rest state"),
        _f("gravity_after", "m/s^2", "gravity of the 'after' rest state (the paper: 0.9 g)"),
        _f("pile_height_dmax", "D_max",
           "pile height: mean top of the free-surface disks weighted by their top Voronoi "
           "edge"),
        _f("area_fraction", "-",
           "area fraction gamma: disk area / tessellated (Voronoi) area of the pile", 0.83),
        _f("contacts_per_disk", "-",
           "force-carrying disk-disk contacts per disk, 2 C / N", 4.7),
        _f("contacts_per_disk_with_base", "-",
           "contacts_per_disk plus the base contacts per disk"),
        _f("area_fraction_interior", "-",
           "area fraction of the disks between the interior margins"),
        _f("pile_height_mass_equivalent_dmax", "D_max",
           "height of a uniform layer of the interior density with the pile's mass"),
        _f("X", "-",
           "(1/A) sum of squared branch lengths of the disk-disk contacts (the Voigt "
           "moduli's geometry)", err=_JACKKNIFE),
        _f("rattlers", "count", "disks without force-carrying contacts (measure.fabric)"),
        _f("contacts_per_disk_gap_005", "-",
           "contacts per disk counting gaps <= 0.05 D_max, base included (structure.gap)"),
        _f("structure", "nested", "structure of the 'before' pile (measure.fabric)"),
    ],
    "increments": [
        _j("slope_dsigma11", "(m g / l) / D_max",
           "height slope of the slice dsigma11' (Fig. 2), least squares on the interior "
           "slices", -0.033),
        _j("slope_dsigma22", "(m g / l) / D_max",
           "height slope of the slice dsigma22' (Fig. 2), least squares on the interior "
           "slices", -0.0664),
        _j("slope_dE22", "1 / D_max",
           "height slope of the slice dE22, Delaunay P1 strain (Fig. 3)", -1.31e-5),
        _f("slope_dE22_voronoi", "1 / D_max",
           "slope_dE22 of the 1/2-corrected Voronoi-sum strain"),
        _f("slope_dE22_paper_formula", "1 / D_max",
           "slope_dE22 of the paper's printed per-disk formula (about -2x the primary)"),
        _f("slope_dE22_displacement_profile", "1 / D_max",
           "2 c2 of the quadratic fit u_y = c0 + c1 y + c2 y^2 over the interior disks"),
        _f("slope_dsigma22_continuum", "(m g / l) / D_max",
           "the continuum slope gamma rho_s dg D_max / (m g / l) (the paper's)"),
        _f("slope_dsigma22_continuum_interior", "(m g / l) / D_max",
           "slope_dsigma22_continuum with the interior area fraction"),
        _f("slope_dsigma22_planes", "(m g / l) / D_max",
           "slope of the traction increment on horizontal planes at the slice centres"),
        _f("slope_dsigma22_cg", "(m g / l) / D_max",
           "slope of the coarse-grained slab dsigma22' (measure.stress.slab_stress)"),
        _f("slope_dsigma11_cg", "(m g / l) / D_max",
           "slope of the coarse-grained slab dsigma11'"),
        _f("slice_deviation_dsigma22_cells_to_weight", "-",
           "largest interior |cell-slice dsigma22 / weight above - 1|"),
        _f("slice_deviation_dsigma22_cg_to_weight", "-",
           "largest interior |slab dsigma22 / weight above - 1|"),
        _f("slice_deviation_dsigma22_cg_to_continuum", "-",
           "largest interior |slab dsigma22 / rho_in dg (y - h_mass) - 1|"),
        _f("slice_deviation_weight_to_continuum", "-",
           "largest interior |weight above / rho_in dg (y - h_mass) - 1|"),
        _f("fits", "nested", "the interior line fits of the slice profiles"),
    ],
    "elastic": [
        _j("poisson_ratio", "-",
           "nu = slope_dsigma11 / slope_dsigma22, primary estimator (ratio of height slopes)",
           0.5),
        _j("compliance_22", "1 / (m g / l)",
           "S = slope_dE22 / slope_dsigma22, unbiased (linear in the strain noise)"),
        _j("C22", "m g / l", "C22 = 1 / S, primary estimator (ratio of height slopes, "
           "debiased)", 4.85e3),
        _j("C12", "m g / l", "C12 = nu C22, primary estimator (debiased)", 2.2e3),
        _j("youngs_modulus", "m g / l",
           "E' = (1 - nu^2) C22, primary estimator (ratio of height slopes, debiased)",
           3.6e3),
        _j("C22_fig4_slope", "m g / l",
           "the paper's Fig. 4 estimator: least-squares slope of slice dsigma22' on slice "
           "dE22 (attenuated by the strain scatter)"),
        _j("C12_fig4_slope", "m g / l",
           "least-squares slope of slice dsigma11' on slice dE22 (Fig. 4; attenuated)"),
        _j("poisson_ratio_fig4_slope", "-", "C12_fig4_slope / C22_fig4_slope"),
        _j("youngs_modulus_fig4_slope", "m g / l",
           "(1 - nu_fig4^2) C22_fig4_slope, E' from the Fig. 4 slopes"),
        _j("C22_reverse_regression", "m g / l",
           "inverse slope of slice dE22 regressed on slice dsigma22'"),
        _j("youngs_modulus_reverse_regression", "m g / l",
           "(1 - nu^2) C22_reverse_regression"),
        _j("C22_displacement_profile", "m g / l",
           "slope_dsigma22 / slope_dE22_displacement_profile (no strain field)"),
        _j("youngs_modulus_displacement_profile", "m g / l",
           "(1 - nu^2) C22_displacement_profile"),
        _j("youngs_modulus_slice_mean", "m g / l",
           "mean over the interior slices of (1 - nu_s^2) dsigma22_s / dE22_s (Fig. 7)"),
        _j("strain_fluctuation", "-",
           "the paper's: per slice mean |dE22_disk - slice mean| / |slice mean|, averaged "
           "over the interior (0.74 in the Fig. 8 caption)", 0.65),
        _j("strain_fluctuation_robust", "-",
           "interior mean |dE22_disk - fitted line| / interior mean |fitted dE22|"),
        _f("poisson_ratio_coarse_grained", "-", "slope_dsigma11_cg / slope_dsigma22_cg"),
        _f("youngs_modulus_coarse_grained", "m g / l",
           "(1 - nu_cg^2) x slope of slab dsigma22' on slice dE22 (fits C22_cg)"),
        _f("jackknife_columns", "count", "columns of the delete-one jackknife (>= 6 D_max "
           "wide each)"),
        _f("youngs_modulus_si", "N/m", "youngs_modulus in N/m", err="youngs_modulus_err in N/m"),
    ],
    "prediction": [
        *_prediction("frozen_network", _FROZEN),
        *_prediction("frozen_network_unilateral", _UNILATERAL),
        _f("ratio_frozen_network_to_measured", "-",
           "youngs_modulus_frozen_network / youngs_modulus (debiased, not paired)"),
        _f("frozen_network", "nested", "facts of the frozen network's solve"),
        _f("frozen_network_unilateral", "nested", "facts of the unilateral network's solve"),
        _f("poisson_ratio_voigt", "-",
           "mean-strain (Voigt) nu = (K - G) / (K + G), K = X kn / 4, G = X (kn + kt) / 8",
           0.25),
        _f("youngs_modulus_voigt", "m g / l", "mean-strain (Voigt) E' = 4 K G / (K + G)",
           9.3e3, err="from X_err (E' is proportional to X)"),
        _f("youngs_modulus_voigt_paper_formula", "m g / l",
           "the paper's printed Voigt E' (X = gamma k / pi, a factor 2 low)"),
        _f("poisson_ratio_voigt_paper_formula", "-", "the paper's printed Voigt nu"),
        _f("poisson_ratio_uniform_stress", "-",
           "uniform-stress nu = (kn - kt) / (kn + 3 kt)"),
        _f("youngs_modulus_uniform_stress", "m g / l",
           "uniform-stress E', G = (X / 2) kn kt / (kn + kt)",
           err="from X_err (E' is proportional to X)"),
        *(f for name in MEAN_FIELD for f in _mean_field(name)),
        _f("asymmetry_pair_fluctuation", "-",
           "||C - C^T|| / ||C|| of the pair-fluctuation tensor before its symmetric part is "
           "taken (each contact sees its own trial field)"),
        _f("C22_voigt", "m g / l", "isotropic Voigt M = K + G"),
        _f("C12_voigt", "m g / l", "isotropic Voigt lambda = K - G"),
        _f("ratio_voigt_to_measured", "-", "youngs_modulus_voigt / youngs_modulus", 2.58,
           err=_PAIRED),
        _f("ratio_voigt_paper_formula_to_measured", "-",
           "youngs_modulus_voigt_paper_formula / youngs_modulus"),
        _f("theory", "nested", "the isotropic predictions' moduli"),
        _f("ratios_prediction_to_measured", "nested",
           "each prediction's E', nu, C22, C12 over the DEM's (not paired)"),
    ],
    "response": [
        _f("contacts_before", "count", "contacts (base included) of the 'before' state"),
        _f("contacts_after", "count", "contacts (base included) of the 'after' state"),
        _f("opened", "count", "contacts of 'before' not in 'after'"),
        _f("closed", "count", "contacts of 'after' not in 'before'"),
        _f("sliding_after", "count", "contacts of 'after' with |ft| >= (1 - 1e-3) mu fn"),
        _f("elastic_response", "bool",
           "opened + closed + sliding_after <= options.max_changed_fraction x "
           "contacts_before"),
        _f("warnings", "text", "one line per caveat (plastic response, a failed solve)"),
    ],
    "run": [
        _f("units", "nested", "the units of this pile's numbers, as text"),
        _f("si", "nested", "headline numbers in SI"),
        _f("options", "nested", "the analysis options (analysis.Options)"),
        _f("wall_time_s", "s", "wall time of the protocol, all stages", optional=True),
        _f("config", "nested", "the resolved run configuration", optional=True),
        _f("version", "text", "diskpile's version", optional=True),
        _f("source", "nested", "the run file analysed", optional=True),
        _f("slices", "nested", "the per-slice rows (slices.csv)", optional=True),
    ],
}


def _expand() -> tuple[Field, ...]:
    out = []
    for group, rows in _TABLE.items():
        for f in rows:
            out.append(replace(f, group=group))
            if f.err is not None:
                out.append(Field(f"{f.key}_err", f.unit, f"standard error of {f.key}: {f.err}",
                                 group=group, optional=f.optional))
    return tuple(out)


#: every top-level key of a pile's results, each ``<key>_err`` right after its key
FIELDS: tuple[Field, ...] = _expand()
_BY_KEY = {f.key: f for f in FIELDS}

#: the nested keys' meaning
NESTED = {
    "fits": "{profile: {slope, slope_err, intercept, intercept_err, n}} of each interior "
            "fit (dsigma11, dsigma22, dE22, ..., C22, C12; slopes per D_max); "
            "dE22_displacement_profile: {slope, intercept, n, method}",
    "structure": "measure.fabric.Structure.as_dict(): area fractions, coordination "
                 "(force network and per gap tolerance, 'gap'), contact-angle histograms; "
                 "lengths carry _m, angles _rad",
    "frozen_network": "n_sliding, unsupported (disks), local_modes, collective_modes, opened, "
                      "freed (contacts), iterations, residual (||K dq - dF|| / ||dF||), fits "
                      "(as 'fits', of the prediction); 'error' (text) where the solve failed "
                      "and the predictions are NaN",
    "frozen_network_unilateral": "as frozen_network, of the unilateral network",
    "units": "stress (m g / l in N/m and l), height (D_max in m), moduli, slopes: text",
    "si": "`<key>_N_per_m` (moduli, N/m), slope_*_N_per_m2 (stress slopes, N/m^2), "
          "slope_dE22_per_m (1/m)",
    "theory": "{voigt, voigt_paper_formula, uniform_stress: {K, G, E, nu, M, lambda}} "
              "(m g / l; nu dimensionless)",
    "ratios_prediction_to_measured": "{frozen_network, voigt, voigt_paper_formula, "
                                     "uniform_stress: {youngs_modulus, poisson_ratio, C22, "
                                     "C12}}: prediction / DEM, dimensionless",
    "options": "slice_dmax, exclude_base_dmax, exclude_top_dmax (D_max), "
               "max_changed_fraction (-)",
    "config": "RunConfig.to_dict(): the configuration's sections, SI",
    "source": "run_file (its name), sha256 (of its bytes): a cached analysis is reused "
              "while they match",
    "slices": "list of per-slice rows: y_centre_dmax, y_mean_dmax, disks, interior, "
              "area_fraction, dsigma*' (m g / l), dE22*, poisson_ratio, youngs_modulus, "
              "strain_fluctuation",
}

#: the fields of each entry of an ensemble's summary, one per numeric pile key
ENTRY = {
    "mean": "mean over the elastic piles with a finite value (the key's unit)",
    "std": "standard deviation between those piles (ddof = 1; 0 for one pile)",
    "sem": "std / sqrt(n); null (undefined) below 2 piles",
    "n": "number of piles with a finite value (count)",
    "err_rms": "root mean square of the piles' own `<key>_err` (where they carry one): it "
               "matches std when the errors are calibrated",
}
#: the entry fields every entry has ("err_rms" only where the piles carry errors)
_ENTRY_REQUIRED = ("mean", "std", "sem", "n")

#: an ensemble summary's top-level keys besides the entries
ENSEMBLE = {
    "pooled": "{C22<tail>, youngs_modulus<tail>, ratio_measured_to<tail>, "
              "ratio_voigt_to_measured: {value, sem, n}} from the piles' mean compliances "
              "(tail '' for the DEM, _frozen_network, _frozen_network_unilateral; sem by "
              "the delta method, ensemble.pooled)",
    "voigt_decomposition": "{`<factor>`, `share_<factor>`: {value, sem, n}} of Voigt / "
                           "measured E' = (Voigt / frozen) x (frozen / unilateral) x "
                           "(unilateral / DEM), from the pooled moduli",
    "seeds": "the seeds, in order",
    "piles": "{seed: that pile's results}, every pile",
    "excluded": "{seed: why} of the piles left out of the statistics (plastic response)",
    "status": "{seed: run status}",
    "config": "the resolved configuration (seed aside)",
    "unload": "with reproduce --unload [step|ramp]: {piles, file: the ensemble's "
              "unload.json (unload_ramp.json), mode, onset_dissipation and "
              "incremental_breakdown: {mean, std, sem, n, never}} (docs/unloading.md)",
    "elastic": "with reproduce --elastic: {tensor_piles, point_load_piles: the piles of the "
               "statistics, files: the ensemble's elastic.json and point_load.json "
               "(docs/anisotropy.md)}",
    "version": "diskpile's version",
    "slices": "the piles' slice profiles on their common grid (mean, `<key>_std`, piles)",
}

#: the ensemble report's quantities, in order (ensemble.MAIN_KEYS)
HEADLINE = ("area_fraction", "contacts_per_disk", "slope_dsigma11", "slope_dsigma22",
            "slope_dE22", "slope_dE22_paper_formula", "poisson_ratio", "C22", "C12",
            "youngs_modulus", "youngs_modulus_fig4_slope", "strain_fluctuation",
            "strain_fluctuation_robust", "youngs_modulus_voigt",
            "youngs_modulus_voigt_paper_formula", "youngs_modulus_voigt_anisotropic",
            "youngs_modulus_particle_fluctuation", "youngs_modulus_pair_fluctuation",
            "ratio_measured_to_particle_fluctuation", "ratio_measured_to_pair_fluctuation",
            "youngs_modulus_frozen_network",
            "poisson_ratio_frozen_network", "youngs_modulus_frozen_network_unilateral",
            "ratio_measured_to_frozen_network", "ratio_measured_to_frozen_network_unilateral",
            "ratio_voigt_to_measured", "displacement_difference_frozen_network",
            "displacement_difference_frozen_network_unilateral")

#: the paper's numbers by results key
PAPER: dict[str, float] = {f.key: f.paper for f in FIELDS if f.paper is not None}

#: the paper's measured numbers (its predictions aside), in the table's order
MEASURED = tuple(k for k in PAPER if _BY_KEY[k].group != "prediction")


def field(key: str) -> Field:
    """The declaration of a top-level results key.

    Raises:
        ResultsError: ``key`` is not declared.
    """
    try:
        return _BY_KEY[key]
    except KeyError:
        raise ResultsError(f"results key {key!r} is not declared in diskpile.results") \
            from None


_PAPER_FORMULA = "_paper_formula"


def paper_value(key: str) -> float | None:
    """The paper's number for a results key (:data:`PAPER`; a ``*_paper_formula`` key gets
    its base key's number, which the paper computed with its own formula), or None where
    the paper gives none."""
    if key in PAPER:
        return PAPER[key]
    if key.endswith(_PAPER_FORMULA):
        return PAPER.get(key[: -len(_PAPER_FORMULA)])
    return None


def _is_number(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool) and type(v).__name__ != "bool_"


def _fits_unit(f: Field, v) -> bool:
    if f.unit == "bool":
        return isinstance(v, bool) or type(v).__name__ == "bool_"
    if f.unit == "text":
        return isinstance(v, str) or (isinstance(v, list) and all(isinstance(x, str)
                                                                  for x in v))
    if f.unit == "nested":
        return isinstance(v, (dict, list))
    return _is_number(v)


def check(results: dict) -> None:
    """Check a pile's results against the contract: every key declared, every declared
    key (but the optional ones) present, every value of its unit's kind (a number, a
    bool, text or a nested dict or list).

    Args:
        results: one pile's results (``analysis.json`` or ``results.json``).

    Raises:
        ResultsError: one line naming the first undeclared key, the first missing key
            and the first value of the wrong kind, whichever there are.
    """
    problems = []
    extra = next((k for k in results if k not in _BY_KEY), None)
    if extra is not None:
        problems.append(f"undeclared key {extra!r}")
    missing = next((f.key for f in FIELDS if not f.optional and f.key not in results), None)
    if missing is not None:
        problems.append(f"missing key {missing!r}")
    wrong = next((k for k, v in results.items() if k in _BY_KEY
                  and not _fits_unit(_BY_KEY[k], v)), None)
    if wrong is not None:
        problems.append(f"key {wrong!r} is a {type(results[wrong]).__name__}, not of unit "
                        f"{_BY_KEY[wrong].unit!r}")
    if problems:
        raise ResultsError("results: " + "; ".join(problems))


def check_ensemble(summary: dict) -> None:
    """Check an ensemble's summary (``ensemble.run_ensemble``): every key one of
    :data:`ENSEMBLE` or a numeric pile field whose entry has the fields of :data:`ENTRY`
    (all but "err_rms" required).

    Raises:
        ResultsError: one line naming the first key or entry field out of place.
    """
    for key, entry in summary.items():
        if key in ENSEMBLE:
            continue
        f = field(key)
        if f.unit in ("bool", "text", "nested"):
            raise ResultsError(f"ensemble: key {key!r} is not a number of a pile")
        if not isinstance(entry, dict):
            raise ResultsError(f"ensemble: entry {key!r} is not a dict")
        odd = next((k for k in entry if k not in ENTRY), None) or next(
            (k for k in _ENTRY_REQUIRED if k not in entry), None)
        if odd is not None:
            raise ResultsError(f"ensemble: entry {key!r} has an undeclared or missing field "
                               f"{odd!r}")


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _paper(v: float | None) -> str:
    return "" if v is None or not math.isfinite(v) else f"{v:g}"


def markdown() -> str:
    """``docs/results.md``: every results key with its unit, description and the paper's
    value, the nested keys, the ensemble's summary and the units (regenerate with
    ``python -m diskpile.results > docs/results.md``)."""
    out = ["# The results of a pile", "",
           "Generated from `src/diskpile/results.py` (`python -m diskpile.results > "
           "docs/results.md`); a test keeps it current. A pile's `analysis.json` "
           "(`diskpile analyse`) holds every key below but the optional ones, its "
           "`results.json` (`diskpile report`) all of them. `<key>_err` is the standard "
           "error of `<key>`. Tension is positive; heights are measured from the base.", "",
           "## Units", "", "| unit | meaning |", "|---|---|",
           *[f"| `{u}` | {_cell(m)} |" for u, m in UNITS.items()], ""]
    for group, title in GROUPS.items():
        out += [f"## {title}", "", "| key | unit | description | paper |", "|---|---|---|---|"]
        out += [f"| `{f.key}`{' (optional)' if f.optional else ''} | `{f.unit}` | "
                f"{_cell(f.description)} | {_paper(f.paper)} |"
                for f in FIELDS if f.group == group]
        out.append("")
    out += ["## Nested keys", "", "| key | entries |", "|---|---|",
            *[f"| `{k}` | {_cell(v)} |" for k, v in NESTED.items()], "",
            "## An ensemble's results.json", "",
            "One entry per numeric key of the piles' results:", "",
            "| field | meaning |", "|---|---|",
            *[f"| `{k}` | {_cell(v)} |" for k, v in ENTRY.items()], "",
            "and besides them:", "", "| key | meaning |", "|---|---|",
            *[f"| `{k}` | {_cell(v)} |" for k, v in ENSEMBLE.items()], "",
            "The ensemble report's table: " + ", ".join(f"`{k}`" for k in HEADLINE) + "."]
    return "\n".join(out) + "\n"


def _validate() -> None:
    """The table's own consistency, at import: units declared, keys unique, the
    headline and nested keys declared."""
    keys = [f.key for f in FIELDS]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    bad = next((f.key for f in FIELDS if f.unit not in UNITS), None)
    loose = next((k for k in (*HEADLINE, *NESTED) if k not in _BY_KEY), None)
    unnested = next((f.key for f in FIELDS if f.unit == "nested" and f.key not in NESTED),
                    None)
    for what, k in (("twice", dup), ("with an undeclared unit", bad),
                    ("headline or nested but not declared", loose),
                    ("nested without a NESTED entry", unnested)):
        if k is not None:
            raise ResultsError(f"diskpile.results: key {k!r} {what}")


_validate()

if __name__ == "__main__":
    print(markdown(), end="")
