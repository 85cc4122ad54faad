"""The pile's full elastic tensor: three load cases from one rest state, for the DEM, the
frozen network and the anisotropic Voigt estimate, with reciprocity and isotropy tests.

The cases (``[perturb] case``, :mod:`diskpile.measure.tensor` for the estimators):

* ``gravity`` (a): the run itself (the paper's gravity change; C22, C12);
* ``shear`` (b): a horizontal gravity ``perturb.shear`` g added (C66);
* ``lateral`` (c): the period and every x scaled by 1 + ``perturb.strain`` (C11, C21).

:func:`run_cases` runs b and c from the run's "before" state as two resumable runs
(``OUT/shear/run.h5``, ``OUT/lateral/run.h5``: the protocol's stages "perturb" and
"relax_after", the run's configuration with the case set); :func:`measure` measures the
three with the analysis' own chain (tessellation of the "before" state, Love-Weber cell
stress, Delaunay strain, slice profiles), solves the same three increments on the frozen
network of the "before" state (:func:`diskpile.theory.frozen.solve`, bilateral) and
measures those the same way, and computes the Voigt tensor of the "before" contacts.

Beside the slice estimators it tests reciprocity without a continuum model: for any
linear elastic network the virial of the gravity case, Pi_a = sum (dF_x b_x), equals
dg sum m u_y of the lateral case over its strain e (Maxwell-Betti;
:func:`diskpile.theory.frozen.virial`); ``betti_ratio`` = Pi_a e / (dg sum m u_y) is 1 for
an elastic response (to solver precision on the frozen network, to the geometric
non-linearity, ~ the strain, on its measured frames), and its departure in the DEM is the
irreversibility of its contacts. In a homogeneous layer it is C12 / C21.

Errors: a delete-one jackknife over columns of disks, the same column left out of all
three cases (and of the frozen network's), so ratios of paired quantities get paired
errors. The Betti ratio is a ratio of whole-pile sums that holds only for the whole
pile: leaving a column out moves it for the network as much as for the DEM, so the DEM's
error is that of its ratio to the network's, paired by column, and the network's is its
departure from the exact linear value (its frames' geometric non-linearity). A case
whose response changes more than ``Options.max_changed_fraction`` of the contacts
(opened, closed, sliding) is flagged under ``warnings`` and its ``elastic`` false, never
silently fitted.

Room: the shear and lateral load cases of a rest state and the full in-plane stiffness
tensor from them, per pile and over an ensemble. Imports ``analysis``, ``config``,
``contacts``, ``ensemble``, ``frame``, ``measure.elastic``, ``measure.fabric``,
``measure.strain``, ``measure.stress``, ``measure.tensor``, ``protocol``, ``report.page``,
``results``, ``runfile``, ``theory.frozen``, ``theory.moduli``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__, analysis, config, contacts
from .analysis import Options, contact_changes
from .frame import Frame
from .runfile import atomic_write_text, file_sha256, load_run
from .measure import elastic, fabric, strain, stress, tensor
from .theory import frozen, moduli

__all__ = ["CASES", "FILE", "lammps_restart", "measure", "run_cases", "write"]

#: the load cases, in the order of the docstring
CASES = ("gravity", "shear", "lateral")
#: the file :func:`write` writes
FILE = "elastic.json"


def lammps_restart(src, run_path) -> Path:
    """The LAMMPS restart file of a LAMMPS run's "before" state, from which its load cases
    continue on LAMMPS with the contact history (:class:`diskpile.lammps.
    LammpsExperiment` ``restart_from``); RunError where there is none."""
    from .protocol import RunError

    restart = Path(run_path).parent / "lammps" / "stage_before.restart"
    if src.progress.get("backend") != "lammps" or not restart.exists():
        raise RunError(f"{run_path}: --backend lammps needs a run made on LAMMPS (its "
                       "lammps/stage_before.restart holds the contact history the cases "
                       "start from); run the pile with --backend lammps")
    return restart


def run_cases(run_path, out, *, shear: float | None = None, strain: float | None = None,
              threads: int | None = None, quiet: bool = False, lammps: dict | None = None
              ) -> dict[str, Path]:
    """Run the shear and lateral cases from the "before" state of the run file ``run_path``
    (a finished gravity-change run) into ``out/shear`` and ``out/lateral`` (resumed or
    reused like ``diskpile run``). Returns {case: run file} for the three cases.

    ``lammps``: keyword arguments of :class:`diskpile.lammps.LammpsExperiment` to run the
    shear case on LAMMPS from the run's restart (:func:`lammps_restart`); the lateral case
    has no LAMMPS form and runs natively."""
    from .protocol import RunError, case_start, run_case

    src, carry = case_start(run_path)
    cfg = config.loads(src.config)
    if cfg.perturb.case != "gravity":
        raise RunError(f"{run_path}: perturb.case = {cfg.perturb.case!r}; the tensor starts "
                       "from a gravity-change run (case a)")
    restart = None if lammps is None else lammps_restart(src, run_path)
    paths = {"gravity": Path(run_path)}
    for case in ("shear", "lateral"):
        case_cfg = config.override(cfg, {"perturb.case": case, "perturb.shear": shear,
                                         "perturb.strain": strain,
                                         "integration.threads": threads})
        on_lammps = restart is not None and case == "shear"
        paths[case] = run_case(case_cfg, Path(out) / case, src.stages["before"].state, carry,
                               quiet, lammps if on_lammps else None, restart).path
    return paths


def _case_fields(before: Frame, after: Frame, geo: analysis.Geometry) -> tensor.CaseFields:
    """The per-disk increments of one case (the period's change passed to the strain)."""
    u = after.pos - before.pos
    dsig = stress.increment(before, after, geo.tess.area)
    grad = strain.delaunay_gradient(geo.tess, u, period_displacement=(after.width
                                                                      - before.width, 0.0))
    e = strain.symmetric(grad)
    width, interior = analysis.slice_grid(before.pos[:, 1], geo)
    return tensor.CaseFields(
        y=before.pos[:, 1],
        stress=np.stack([dsig[:, 0, 0], dsig[:, 1, 1], dsig[:, 0, 1]], 1) / geo.stress_unit,
        strain=np.stack([e[:, 0, 0], e[:, 1, 1], 2 * e[:, 0, 1]], 1),
        cell_area=geo.tess.area, mesh_area=geo.tess.mesh_area, slice_width=width,
        interior=interior, d_max=geo.d_max, u=u - np.column_stack(
            [(after.width / before.width - 1.0) * before.pos[:, 0], np.zeros(before.n)]),
        inner=geo.inner)


def _div(a: float, b: float) -> float:
    """a / b, NaN (or inf) where b is 0 (e.g. C12 of a square lattice), without warning."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return float(np.float64(a) / np.float64(b))


def _virial_x(frame: Frame, col: np.ndarray, columns: int) -> np.ndarray:
    """(K + 1,) sum F_x b_x over the frame's contacts [N m]: all, then with each column of
    disk i left out (base contacts add nothing: their branch has no x)."""
    v = frame.force[:, 0] * frame.branch[:, 0]
    c = col[frame.i]
    return np.array([v.sum()] + [v[c != k].sum() for k in range(columns)])


def _tensor(before: Frame, afters: dict[str, Frame], geo: analysis.Geometry, e: float,
            dg: float) -> tuple[dict, list]:
    """The tensor of one set of three "after" frames: (estimates with errors, the column
    replicates of the raw tensor for paired ratios)."""
    fa = _case_fields(before, afters["gravity"], geo).gravity_fields()
    fb = _case_fields(before, afters["shear"], geo)
    fc = _case_fields(before, afters["lateral"], geo)
    col = elastic.columns_of(before.pos[:, 0], before.width, geo.columns)

    def parts(keep):
        return (elastic.estimate(fa, keep), tensor.estimate_shear(fb, keep),
                tensor.estimate_lateral(fc, keep))

    full = parts(None)
    loo = [parts(col != k) for k in range(geo.columns)]
    err_a = elastic.jackknife([p[0] for p in loo], full[0])
    err_b = elastic.jackknife([p[1] for p in loo], full[1])
    a, b = elastic.debias(full[0], err_a), tensor.debias_shear(full[1], err_b)
    raw = [tensor.combine(*p, e) for p in loo]  # type: ignore[call-arg]  # *p: 3 estimates
    # Maxwell-Betti without a continuum model: Pi_a e / (dg sum m u_y of case c)
    pi_a = _virial_x(afters["gravity"], col, geo.columns) - _virial_x(before, col, geo.columns)
    muy = before.mass * (afters["lateral"].pos[:, 1] - before.pos[:, 1])
    m_uy = np.array([muy.sum()] + [muy[col != k].sum() for k in range(geo.columns)])
    with np.errstate(divide="ignore", invalid="ignore"):
        betti = pi_a * e / (dg * m_uy)
    for r, v in zip(raw, betti[1:]):
        r["betti_ratio"] = v
    est = tensor.combine(a, b, full[2], e) | {"betti_ratio": float(betti[0])}
    err = elastic.jackknife(raw, est)
    diag = {k: full[1][k] for k in ("slope_dsigma12", "slope_dgamma", "slope_dsigma22_shear",
                                    "slope_dE22_shear", "compliance_66",
                                    "C66_displacement_profile")} | full[2]
    diag |= {"compliance_22": full[0]["compliance_22"], "compliance_66_err": err_b[
        "compliance_66"], "compliance_22_err": err_a["compliance_22"],
        "C66_displacement_profile_err": err_b["C66_displacement_profile"]}
    return est | {f"{k}_err": v for k, v in err.items()} | diag, raw


def _voigt(before: Frame, geo: analysis.Geometry, law) -> dict:
    """The anisotropic Voigt tensor of the "before" disk-disk contacts of the interior
    disks (those the estimators' slices hold; each contact counted half at each interior
    end, over the interior cells' area), with jackknife errors over the same columns (a
    contact end in the column of its disk)."""
    disk = ~before.base
    col = elastic.columns_of(before.pos[:, 0], before.width, geo.columns)
    jj = np.maximum(before.j, 0)
    ends = np.concatenate([np.flatnonzero(disk & geo.inner[before.i]),
                           np.flatnonzero(disk & geo.inner[jj])])
    end_col = np.concatenate([col[before.i], col[jj]])[
        np.concatenate([disk & geo.inner[before.i], disk & geo.inner[jj]])]

    def comps(keep_e, keep_d):
        area = 2.0 * float(np.sum(geo.tess.area[geo.inner & keep_d]))
        cv = moduli.voigt_tensor(before.branch[ends[keep_e]], area, law.kn, law.kt) \
            / geo.stress_unit
        return {"C11": float(cv[0, 0, 0, 0]), "C22": float(cv[1, 1, 1, 1]),
                "C12": float(cv[0, 0, 1, 1]), "C21": float(cv[1, 1, 0, 0]),
                "C66": float(cv[0, 1, 0, 1])}

    full = comps(np.ones(len(ends), bool), np.ones(before.n, bool))
    loo = [comps(end_col != k, col != k) for k in range(geo.columns)]
    ratios = [{"ratio_C11_to_C22": _div(v["C11"], v["C22"]),
               "ratio_C66_to_isotropic": _div(v["C66"], 0.5 * (v["C11"] - v["C12"]))}
              for v in [full] + loo]
    full |= ratios[0]
    for v, r in zip(loo, ratios[1:]):
        v |= r
    return full | {f"{k}_err": v for k, v in elastic.jackknife(loo, full).items()}


def _case_facts(before: Frame, after: Frame, law, options: Options) -> dict:
    """Contacts opened, closed and sliding, base contacts at the Coulomb limit, and the
    elastic flag of one case."""
    ch = contact_changes(before, after, law.mu, law.mu_base)
    changed = ch["opened"] + ch["closed"] + ch["sliding_after"]

    def base_at_limit(fr):
        b = fr.base & (fr.fn > 0)
        return int(np.sum(b & contacts.at_coulomb_limit(fr.fn, fr.ft, law.mu_base)))

    return ch | {"changed_fraction": changed / ch["contacts_before"],
                 "base_at_coulomb_limit_before": base_at_limit(before),
                 "base_at_coulomb_limit_after": base_at_limit(after),
                 "elastic": bool(changed <= options.max_changed_fraction
                                 * ch["contacts_before"])}


def measure(paths: Mapping[str, Path | str], options: Options = Options()) -> dict:
    """The tensor of the three cases' run files ({case: run file}, :func:`run_cases`).

    Returns:
        the contents of ``elastic.json``: ``dem``, ``frozen_network`` (each C11, C22,
        C12, C21, C66, the isotropy ratios, the anisotropic reading of E and nu,
        ``reciprocity_gap``, ``betti_ratio``, each with ``<key>_err``), ``voigt`` (the
        components and isotropy ratios), ``ratio_dem_to_frozen_network`` (paired, with
        errors), ``fabric`` (of the "before" disk contacts), ``cases`` (per case: the load,
        the contact changes, ``elastic``), ``elastic_response``, ``warnings``, ``units``,
        ``sources`` and ``version``.
    """
    runs = {c: load_run(paths[c]) for c in CASES}
    cfg, before, after_a = analysis.frames(runs["gravity"])
    law = cfg.contact_law()
    afters = {"gravity": after_a}
    for c in ("shear", "lateral"):
        c_cfg, b, afters[c] = analysis.frames(runs[c])
        if c_cfg.perturb.case != c or not np.array_equal(b.pos, before.pos):
            raise ValueError(f"{paths[c]}: not the {c} case of {paths['gravity']}'s "
                             "'before' state")
    geo = analysis.geometry(before, cfg, options)
    dg = after_a.gravity - before.gravity
    e = afters["lateral"].width / before.width - 1.0
    gx = float(runs["shear"].stages["after"].attrs.get("gravity_x", 0.0))
    dem, dem_raw = _tensor(before, afters, geo, e, dg)
    out = {"dem": dem}
    try:
        res = {"gravity": frozen.solve(before, dg, law),
               "shear": frozen.solve(before, 0.0, law, dgx=gx),
               "lateral": frozen.solve(before, 0.0, law, strain=e)}
        predicted = {c: frozen.frozen_after_frame(before, r) for c, r in res.items()}
    except frozen.FrozenError as err:
        out |= {"frozen_network": {"error": str(err)}, "ratio_dem_to_frozen_network": {}}
    else:
        frz, frz_raw = _tensor(before, predicted, geo, e, dg)
        # the exact (linear) Betti ratio of the network: 1 to solver precision
        frz["betti_ratio_linear"] = _div(frozen.virial(before, res["gravity"]) * e,
                                         dg * float(np.sum(before.mass
                                                           * res["lateral"].du[:, 1])))
        # paired by column: the DEM over the network for the components and the Betti
        # ratio (a global ratio whose column replicates move with the geometry, which
        # the pairing cancels), the DEM minus the network for the slice gap
        keys = tensor.COMPONENTS + ("betti_ratio",)
        ratio = {k: _div(dem[k], frz[k]) for k in keys}
        ratio["reciprocity_gap_difference"] = dem["reciprocity_gap"] - frz["reciprocity_gap"]
        loo = [{k: _div(a[k], b[k]) for k in keys}
               | {"reciprocity_gap_difference": a["reciprocity_gap"] - b["reciprocity_gap"]}
               for a, b in zip(dem_raw, frz_raw)]
        ratio |= {f"{k}_err": v for k, v in elastic.jackknife(loo, ratio).items()}
        dem["betti_ratio_err"] = ratio["betti_ratio_err"] * frz["betti_ratio"]
        frz["betti_ratio_err"] = abs(frz["betti_ratio"] - frz["betti_ratio_linear"])
        out |= {"frozen_network": frz, "ratio_dem_to_frozen_network": ratio}
    facts = {c: _case_facts(before, afters[c], law, options)
             | {"backend": runs[c].progress.get("backend", "native")} for c in CASES}
    facts["gravity"] |= {"dg": dg}
    facts["shear"] |= {"gravity_x": gx}
    facts["lateral"] |= {"strain": e}
    warnings = [f"case {c}: response not elastic: {f['opened']} contacts opened, "
                f"{f['closed']} closed, {f['sliding_after']} slid (of {f['contacts_before']}"
                "); the constants it gives are fitted to a partly plastic response"
                for c, f in facts.items() if not f["elastic"]]
    if facts["shear"]["base_at_coulomb_limit_after"]:
        warnings.append(f"case shear: {facts['shear']['base_at_coulomb_limit_after']} base "
                        "contacts at the Coulomb limit: the base may slide; use a smaller "
                        "perturb.shear")
    if "error" in out["frozen_network"]:
        warnings.append(f"{out['frozen_network']['error']}: no frozen-network tensor")
    fab = fabric.fabric(before)
    return out | {
        "voigt": _voigt(before, geo, law),
        "fabric": {"F11": float(fab.tensor[0, 0]), "F22": float(fab.tensor[1, 1]),
                   "F12": float(fab.tensor[0, 1]), "anisotropy": fab.anisotropy},
        "cases": facts, "elastic_response": all(f["elastic"] for f in facts.values()),
        "warnings": warnings, "jackknife_columns": geo.columns,
        "units": {"moduli": f"m g / l = {geo.stress_unit:.6g} N/m", "strain": "-"},
        "sources": {c: {"run_file": str(paths[c]), "sha256": file_sha256(paths[c])}
                    for c in CASES},
        "version": __version__}


def write(result: dict, out) -> Path:
    """Write ``out/elastic.json`` atomically."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(out / FILE, json.dumps(result, indent=2) + "\n")


def cached(paths: dict[str, Path], out) -> dict | None:
    """``out/elastic.json`` when it is of this version and of these run files (by
    SHA-256), else None."""
    path = Path(out) / FILE
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    same = data.get("version") == __version__ and all(
        data.get("sources", {}).get(c, {}).get("sha256") == file_sha256(paths[c])
        for c in CASES)
    return data if same else None


def pile(run_path, out, options: Options = Options(), *, shear: float | None = None,
         strain: float | None = None, threads: int | None = None, quiet: bool = False,
         lammps: dict | None = None) -> dict:
    """Run (or reuse) the cases of one pile and measure (or reuse) its tensor: writes
    ``out/shear/run.h5``, ``out/lateral/run.h5``, ``out/elastic.json`` and
    ``out/elastic.md``; returns the tensor (:func:`measure`)."""
    paths = run_cases(run_path, out, shear=shear, strain=strain, threads=threads,
                      quiet=quiet, lammps=lammps)
    result = cached(paths, out)
    if result is None:
        result = measure(paths, options)
        write(result, out)
        atomic_write_text(Path(out) / "elastic.md", markdown(result))
    return result


#: the rows of the tables: (key, what it is)
ROWS = (("C11", "C11 (case c with a)"), ("C22", "C22 (case a)"), ("C12", "C12 (case a)"),
        ("C21", "C21 (case c with a)"), ("C66", "C66 (case b)"),
        ("betti_ratio", "Maxwell-Betti ratio (1: reciprocal)"),
        ("reciprocity_gap", "(C12 - C21) / mean (slices)"),
        ("ratio_C11_to_C22", "C11 / C22"),
        ("ratio_C66_to_isotropic", "C66 / ((C11 - C12) / 2)"),
        ("youngs_modulus_isotropic", "E' isotropic reading (paper)"),
        ("youngs_modulus_vertical", "E_2 = C22 - C12 C21 / C11"),
        ("youngs_modulus_horizontal", "E_1 = C11 - C12 C21 / C22"),
        ("poisson_ratio_vertical", "nu_21 = C12 / C11"),
        ("poisson_ratio_horizontal", "nu_12 = C21 / C22"))
COLUMNS = ("dem", "frozen_network", "voigt", "ratio_dem_to_frozen_network")


def _cell(d: dict, key: str) -> str:
    """One table cell: value +- ``<key>_err`` (one pile) or mean +- sem (an ensemble's
    {mean, sem, ...}), in the style of the reports; "-" where absent."""
    from .report.page import value_error

    v: Any = d.get(key)
    if isinstance(v, dict):
        v, e = v.get("mean"), v.get("sem")
    else:
        e = d.get(f"{key}_err")
    return "-" if v is None else value_error(v, e)


def markdown(result: dict) -> str:
    """The tensor table (value +- error, or mean +- sem for an ensemble) as Markdown."""
    lines = ["| quantity | DEM | frozen network | Voigt | DEM / frozen |", "|---|---|---|---|---|"]
    for key, what in ROWS:
        cells = [_cell(result.get(c, {}), key) for c in COLUMNS]
        lines.append(f"| {what} | " + " | ".join(cells) + " |")
    pooled_ = result.get("pooled", {})
    if pooled_:
        lines += ["", "From the piles' mean compliances (robust to a pile whose strain slope is "
                  "near zero): " + ", ".join(f"{k} {_cell(pooled_, k)}" for k in pooled_)
                  + f" (DEM; {result.get('n_piles')} piles, the frozen network's statistics "
                  f"over {result.get('n_piles_frozen_network')})."]
    f = result.get("fabric", {})
    lines += ["", f"Fabric of the contacts before: F11 {_cell(f, 'F11')}, F22 "
              f"{_cell(f, 'F22')}, anisotropy {_cell(f, 'anisotropy')}. "
              f"Moduli in {result['units']['moduli']}."]
    lines += [f"- {w}" for w in result.get("warnings", [])]
    return "\n".join(lines) + "\n"


def _seed_pile(run_path: Path, out: Path, options: Options, shear, strain) -> dict:
    return pile(run_path, out, options, shear=shear, strain=strain, quiet=True)


def pooled(piles: list[dict]) -> dict:
    """C22 and C66 of an ensemble from the mean of the piles' compliances (1 / mean S,
    error by the delta method from the sem of S): a pile whose slope of strain is near
    zero has a huge 1 / S, which dominates a mean of moduli but not a mean of
    compliances (:func:`diskpile.ensemble.pooled` does the same for the paper's keys)."""
    out = {}
    for key, comp in (("C22", "compliance_22"), ("C66", "compliance_66")):
        s = np.array([p["dem"][comp] for p in piles if np.isfinite(p["dem"].get(comp, np.nan))])
        if len(s) < 2:
            continue
        mean, sem = float(s.mean()), float(s.std(ddof=1) / np.sqrt(len(s)))
        out[key] = {"mean": 1.0 / mean, "sem": sem / mean**2, "n": len(s)}
    return out


def run_ensemble(out, seeds, jobs: int = 1, options: Options = Options(), *,
                 shear: float | None = None, strain: float | None = None,
                 progress=None) -> dict:
    """The tensor of every pile of an ensemble folder (``out/seed_<s>/run.h5``, from
    ``diskpile reproduce``) into ``out/seed_<s>/elastic/``, and their statistics over the
    piles whose three cases are elastic, written to ``out/elastic.json`` and
    ``out/elastic.md``: for each of :data:`COLUMNS` and the fabric, {key: {mean, std,
    sem, n, err_rms}} (:func:`diskpile.ensemble.summarise`), with ``seeds``, ``excluded``
    ({seed: why}) and ``piles`` ({seed: tensor})."""
    from .ensemble import elastic_piles, map_seeds, seed_folder, summarise
    from .results import plain

    tasks = {s: (seed_folder(out, s) / "run.h5", seed_folder(out, s) / "elastic", options,
                 shear, strain) for s in seeds}
    piles = plain(map_seeds(_seed_pile, tasks, jobs,
                            None if progress is None else lambda s, _: progress(s)))
    kept, excluded = elastic_piles(piles)
    # the network's statistics over the piles where its solves hold (a load can drive a
    # mechanism of a network: that pile's DEM numbers still count)
    solved = [p for p in kept if "error" not in p["frozen_network"]]
    summary: dict           # of mixed values
    summary = {c: summarise([p[c] for p in (solved if c in COLUMNS[1::2] else kept)])
               for c in COLUMNS + ("fabric",)
               if all(p.get(c) for p in (solved if c in COLUMNS[1::2] else kept))}
    summary["pooled"] = pooled(kept)
    summary |= {"units": kept[0]["units"], "seeds": list(seeds), "excluded": excluded,
                "no_frozen_network": {str(s): p["frozen_network"]["error"]
                                      for s, p in piles.items()
                                      if "error" in p["frozen_network"]},
                "n_piles": len(kept), "n_piles_frozen_network": len(solved),
                "piles": piles, "version": __version__}
    atomic_write_text(Path(out) / FILE, json.dumps(summary, indent=2) + "\n")
    atomic_write_text(Path(out) / "elastic.md", markdown(summary))
    return summary
