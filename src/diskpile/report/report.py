"""A paper-vs-diskpile report of one run: figures, results.json, report.md, report.html.

``write_report(run_path, out_dir)`` analyses the run (:func:`run_results`), draws Figs. 1-9
into ``out_dir/figures/`` and writes ``results.json`` (the analysis results with the run's
wall time, resolved configuration, diskpile's version and the run file's SHA-256),
``slices.csv`` (the slice profiles), ``report.md`` (the comparison table and the paper's
errata measured on this run) and ``report.html`` (the same, with the figures embedded as
base64 PNG). Every file is written atomically. Written again from the same run file with
the same options, it reuses the analysis stored in ``results.json``
(:func:`cached_analysis`) instead of analysing again.

Room: the one-pile report (Markdown, HTML, results.json, slices.csv), reused while the run
file is unchanged. Imports ``analysis``, ``config``, ``frame``, ``report.elastic``,
``report.figures``, ``report.page``, ``results``, ``runfile``.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

from .. import __version__
from ..analysis import FACTORS, Options, analyse, slices_csv, voigt_factors
from ..config import loads
from ..frame import Frame
from ..runfile import Run, atomic_write_text, file_sha256, load_run
from ..results import PAPER  # the paper's numbers by results key, re-exported
from .elastic import load as load_elastic
from .elastic import sections as elastic_sections
from .elastic import unload_section
from .figures import CAPTIONS, make_figures
from .page import (html_document, html_figures, html_table, markdown_figures,
                   markdown_table, value_error)

__all__ = ["PAPER", "TABLE", "cached_analysis", "run_results", "write_report"]

#: (label, paper's value as printed, our results key, key of our value by the paper's
#: literal formula or None)
TABLE = [
    ("area fraction", "0.83", "area_fraction", None),
    ("contacts per disk (force-carrying, disk-disk)", "4.7", "contacts_per_disk", None),
    ("contacts per disk (gaps <= 0.05 D_max, base incl.)", "4.7",
     "contacts_per_disk_gap_005", None),
    ("Fig. 2 slope of dsigma22' per D_max", "-0.0664", "slope_dsigma22", None),
    ("Fig. 2 slope of dsigma11' per D_max", "-0.033", "slope_dsigma11", None),
    ("continuum slope of dsigma22'", "-0.0664 (gamma dg/g D/l)", "slope_dsigma22_continuum",
     None),
    ("Fig. 3 slope of dE22 per D_max", "-1.31e-5", "slope_dE22", "slope_dE22_paper_formula"),
    ("C22 = dsigma22/dE22, primary (ratio of height slopes)", "4.85e3", "C22", None),
    ("C12 = dsigma11/dE22, primary (ratio of height slopes)", "2.2e3", "C12", None),
    ("Fig. 4 slope C22 (dsigma22' regressed on dE22; attenuated)", "4.85e3",
     "C22_fig4_slope", None),
    ("Fig. 4 slope C12 (dsigma11' regressed on dE22; attenuated)", "2.2e3",
     "C12_fig4_slope", None),
    ("Poisson's ratio nu", "~0.5", "poisson_ratio", None),
    ("Young's modulus E', primary: (1 - nu^2) C22", "3.6e3", "youngs_modulus", None),
    ("E' from the Fig. 4 slope", "3.6e3", "youngs_modulus_fig4_slope", None),
    ("E' as the mean of the slices' E' (Fig. 7)", "3.6e3", "youngs_modulus_slice_mean",
     None),
    ("E' from the curvature of u_y (no strain field)", "-",
     "youngs_modulus_displacement_profile", None),
    ("predicted (mean strain) E'", "9.3e3", "youngs_modulus_voigt",
     "youngs_modulus_voigt_paper_formula"),
    ("predicted (mean strain) nu", "0.25", "poisson_ratio_voigt",
     "poisson_ratio_voigt_paper_formula"),
    ("predicted / measured E'", "2.58", "ratio_voigt_to_measured",
     "ratio_voigt_paper_formula_to_measured"),
    ("uniform-stress nu", "-", "poisson_ratio_uniform_stress", None),
    ("anisotropic Voigt E' (interior contacts)", "-", "youngs_modulus_voigt_anisotropic", None),
    ("particle-fluctuation E'", "-", "youngs_modulus_particle_fluctuation", None),
    ("particle-fluctuation nu", "-", "poisson_ratio_particle_fluctuation", None),
    ("pair-fluctuation E'", "-", "youngs_modulus_pair_fluctuation", None),
    ("pair-fluctuation nu", "-", "poisson_ratio_pair_fluctuation", None),
    ("measured / particle-fluctuation E' (paired)", "-",
     "ratio_measured_to_particle_fluctuation", None),
    ("measured / pair-fluctuation E' (paired)", "-", "ratio_measured_to_pair_fluctuation",
     None),
    ("frozen-network E'", "-", "youngs_modulus_frozen_network", None),
    ("frozen-network nu", "-", "poisson_ratio_frozen_network", None),
    ("unilateral frozen-network E' (no tension, Coulomb)", "-",
     "youngs_modulus_frozen_network_unilateral", None),
    ("measured / frozen-network E' (paired)", "-", "ratio_measured_to_frozen_network", None),
    ("measured / unilateral frozen-network E' (paired)", "-",
     "ratio_measured_to_frozen_network_unilateral", None),
    ("||u_DEM - u_frozen|| / ||u_DEM||", "-", "displacement_difference_frozen_network", None),
    ("||u_DEM - u_unilateral|| / ||u_DEM||", "-",
     "displacement_difference_frozen_network_unilateral", None),
    ("strain fluctuation (the paper's: per slice, / |slice mean|)",
     "0.65 (text) / 0.74 (Fig. 8)", "strain_fluctuation", None),
    ("strain fluctuation, robust (/ interior mean |fitted dE22|)", "-",
     "strain_fluctuation_robust", None),
]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, (int,)) and not isinstance(v, bool):
        return str(v)
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "nan" if not math.isfinite(v) else f"{v:.4g}"


def _with_error(results: dict, key: str) -> str:
    """The value of ``key`` with its standard error ``<key>_err`` where there is one."""
    v = results.get(key)
    if f"{key}_err" in results and isinstance(v, (int, float)) and not isinstance(v, bool):
        return value_error(float(v), results[f"{key}_err"])
    return _fmt(v)


def _table_rows(results: dict) -> list[list[str]]:
    return [[label, paper, _with_error(results, key),
             _fmt(results.get(lit)) if lit else "-", key]
            for label, paper, key, lit in TABLE]


def precision(results: dict) -> list[str]:
    """The paragraphs that say how the headline numbers and their errors were obtained,
    and how the Voigt overestimate splits into non-affine relaxation (Voigt / frozen
    network), contact opening and sliding (frozen / unilateral network) and the rest
    (unilateral network / DEM)."""
    r = results
    fig4_err = r.get("youngs_modulus_fig4_slope_err")
    out = [f"Primary estimator: the ratio of the height slopes of the slice profiles "
           f"(Figs. 2-3), nu = slope(dsigma11') / slope(dsigma22') and C22 = "
           f"slope(dsigma22') / slope(dE22), debiased for the noise of the strain slope "
           f"(docs/precision.md); E' = (1 - nu^2) C22 = "
           f"{value_error(r['youngs_modulus'], r.get('youngs_modulus_err'))}, nu = "
           f"{value_error(r['poisson_ratio'], r.get('poisson_ratio_err'))}. The Fig. 4 "
           f"slope regresses the stress on the noisy slice strain and is attenuated: "
           f"E' = {value_error(r['youngs_modulus_fig4_slope'], fig4_err)}."
           f" Errors (+-) are standard errors from a delete-one jackknife over "
           f"{r.get('jackknife_columns', '?')} columns of the pile; ratios to a "
           f"prediction are paired (the same column left out of both)."]
    fac = voigt_factors(r)
    if fac is not None and fac["voigt_to_frozen_network"] * fac["frozen_network_to_unilateral"] \
            * fac["unilateral_to_measured"] > 1:
        a, b, c = (fac[k] for k in FACTORS)
        total = math.log(a * b * c)
        out.append(f"Voigt / measured E' = {a * b * c:.3g} = (Voigt / frozen network "
                   f"{a:.3g}) x (frozen / unilateral network {b:.3g}) x (unilateral "
                   f"network / DEM {c:.3g}): of the logarithm of the overestimate, "
                   f"{100 * math.log(a) / total:.0f} % is non-affine relaxation of the "
                   f"bonded network, {100 * math.log(b) / total:.0f} % contact opening and "
                   f"sliding, {100 * math.log(c) / total:.0f} % what the unilateral network "
                   f"still misses.")
    return out


def _errata(results: dict, collisions) -> list[tuple[str, str]]:
    """(title, text) of each of the paper's slips with its size on this run."""
    r = results
    f_strain = r["slope_dE22_paper_formula"] / r["slope_dE22"]
    f_voigt = r["youngs_modulus_voigt"] / r["youngs_modulus_voigt_paper_formula"]
    nu, c22 = r["poisson_ratio"], r["C22"]
    inverted = (1 - nu**2) / c22
    e_pairs = ", ".join(
        f"{c.d1 * 1e3:.1f}-{'base' if c.d2 is None else f'{c.d2 * 1e3:.1f}'} mm: "
        f"{c.e_clamped:.3f}" for c in collisions)
    eta = collisions[0].eta_n if collisions else float("nan")
    return [
        ("Per-disk strain formula (docs/errata.md#strain)",
         f"The paper's printed formula (gamma/(pi a^2)) sum u n l is about +-2x the "
         f"divergence-theorem strain. On this run slope_dE22_paper_formula / slope_dE22 = "
         f"{f_strain:.3g}."),
        ("Mean-strain (Voigt) moduli a factor 2 too small (docs/errata.md#voigt)",
         f"The paper moves the contact point by a E n instead of the centres by 2 a E n. "
         f"Correct Voigt E' / paper-formula E' = {f_voigt:.3g} here (expected 2); nu_V = "
         f"{_fmt(r['poisson_ratio_voigt'])} is unaffected "
         f"(paper formula: {_fmt(r['poisson_ratio_voigt_paper_formula'])})."),
        ("Eq. (young) is inverted (docs/errata.md#young)",
         f"Printed: E = (1-nu^2) dE22/dsigma22; correct: (1-nu^2) dsigma22/dE22. The printed "
         f"form gives {inverted:.4g} (a compliance, units 1/(m g / l)) on this run instead of "
         f"E' = {_fmt(r['youngs_modulus'])}; the paper's quoted 3.6e3 follows only from the "
         f"correct form (4.85e3 x (1 - 0.5^2) = 3.64e3)."),
        ("Fig. 2 caption swaps the slopes (docs/errata.md#fig2)",
         f"sigma22' has -0.0664 and sigma11' -0.033 (nu = 0.497). Here slope_dsigma22 = "
         f"{_fmt(r['slope_dsigma22'])}, slope_dsigma11 = {_fmt(r['slope_dsigma11'])}; read "
         f"as in the caption they would give nu = {1 / nu:.3g} instead of {nu:.3g}."),
        ("Restitution 0.6 is not what eta = 1 kg/s gives (docs/errata.md#restitution)",
         f"With eta_n = {eta:.3g} kg/s the clamped normal restitution of this run's "
         f"collisions is {e_pairs}, not the stated 0.6."),
        ("Normalisation length (docs/errata.md#units)",
         f"The round dimensionless numbers need l = 1 cm although the text says D_max = 1. "
         f"Units here: {r['units']['stress']}; heights in {r['units']['height']}."),
        ("Strain fluctuation 65 % vs 74 % (docs/errata.md#fluctuation)",
         f"The text says 65 %, the Fig. 8 caption 74 %; this run: "
         f"{100 * r['strain_fluctuation']:.3g} %."),
    ]


_HEADER = ["quantity", "paper", "diskpile", "diskpile, paper's literal formula", "key"]


def _markdown(run_path, results, rows, errata, figs, extra=()) -> str:
    out = [f"# diskpile report: {Path(run_path).name}", "",
           f"{results['n_disks']} disks, pile height {results['pile_height_dmax']:.3g} D_max, "
           f"gravity {results['gravity_before']:.4g} -> {results['gravity_after']:.4g} m/s^2. "
           f"Stresses and moduli in {results['units']['stress']}; slopes per D_max of "
           f"height; tension positive.", "",
           "## Paper vs diskpile", "", *markdown_table(_HEADER, rows, code=4), "",
           *[p for para in precision(results) for p in (para, "")]]
    out += ["", "## Errata of the paper, measured on this run", ""]
    out += [f"- **{t}.** {x}" for t, x in errata]
    out += ["", *extra, "## Figures", "", *markdown_figures(figs, CAPTIONS)]
    return "\n".join(out) + "\n"


def _html(run_path, results, rows, errata, figs, extra=()) -> str:
    e = html.escape
    return html_document(f"diskpile report: {Path(run_path).name}", [
        f"<p>{results['n_disks']} disks, pile height "
        f"{results['pile_height_dmax']:.3g} D_max. Stresses and moduli in "
        f"{e(results['units']['stress'])}; slopes per D_max; tension positive.</p>",
        "<h2>Paper vs diskpile</h2>", html_table(_HEADER, rows, code=4),
        *[f"<p>{e(p)}</p>" for p in precision(results)],
        "<h2>Errata of the paper, measured on this run</h2><ul>",
        *[f"<li><b>{e(t)}.</b> {e(x)}</li>" for t, x in errata],
        "</ul>", *extra, "<h2>Figures</h2>", html_figures(figs, CAPTIONS)])


def _source(run_path) -> dict:
    """The run file an analysis is of: its name and the SHA-256 of its bytes."""
    path = Path(run_path)
    return {"run_file": path.name, "sha256": file_sha256(path)}


def run_results(run: Run, options: Options = Options()) -> tuple[dict, list]:
    """:func:`diskpile.analysis.analyse` of ``run`` with, beside its numbers, the run's
    ``wall_time_s`` (the protocol's, all stages, [s]), ``config`` (the resolved
    configuration as nested dicts), ``version`` (diskpile's), ``source`` (the run file's
    name and SHA-256) and ``slices`` (the per-slice rows).

    Returns:
        (results, per-slice rows).
    """
    results, rows = analyse(run, options)
    wall = sum(r["wall_time"] for r in run.progress.get("results", {}).values())
    results.update(wall_time_s=float(wall), config=loads(run.config).to_dict(),
                   version=__version__, source=_source(run.path), slices=rows)
    return results, rows


def cached_analysis(run_path, out_dir, options: Options = Options()) -> tuple[dict, list] | None:
    """The (results, rows) stored in ``out_dir/results.json`` by a report of this very run
    file (same SHA-256) with the same ``options`` and this diskpile version; None when
    there is none or it is of something else."""
    try:
        results = json.loads((Path(out_dir) / "results.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(results, dict) or results.get("version") != __version__ \
            or results.get("options") != options.__dict__ \
            or results.get("source") != _source(run_path):
        return None
    return results, results["slices"]


def write_report(run_path, out_dir, options: Options = Options()) -> dict[str, Path]:
    """Write the report of ``run_path`` into ``out_dir``, reusing the analysis a previous
    report there stored for this run file and these options (:func:`cached_analysis`),
    analysing the run otherwise. Where ``diskpile elastic``, ``diskpile point-load`` and
    ``diskpile unload`` wrote into ``elastic/``, ``point_load/`` and ``unload/`` (or
    ``unload_ramp/``) beside the run file, the report has the sections "Anisotropy",
    "Point force" and "Unloading" (:mod:`diskpile.report.elastic`).

    Returns:
        {"results": results.json, "slices": slices.csv, "markdown": report.md,
        "html": report.html, "<figure>.png"/"<figure>.pdf": each figure}.
    """
    run = load_run(run_path)
    out_dir = Path(out_dir)
    results, rows = cached_analysis(run_path, out_dir, options) or run_results(run, options)
    st = run.stages["before"]
    before = Frame.from_state(st.state, float(st.attrs["gravity"]))
    figs = make_figures(before, results, rows, out_dir / "figures")
    table = _table_rows(results)
    errata = _errata(results, loads(run.config).collisions())
    md_extra, html_extra = elastic_sections(*load_elastic(Path(run_path).parent), out_dir)
    for name in ("unload", "unload_ramp"):
        sweep_file = Path(run_path).parent / name / "unload.json"
        if sweep_file.exists():
            md, frag = unload_section(json.loads(sweep_file.read_text()),
                                      sweep_file.with_suffix(".png"), out_dir)
            md_extra, html_extra = md_extra + md, html_extra + frag
    paths = {"results": atomic_write_text(out_dir / "results.json",
                                          json.dumps(results, indent=2) + "\n"),
             "slices": atomic_write_text(out_dir / "slices.csv", slices_csv(rows)),
             "markdown": atomic_write_text(out_dir / "report.md",
                                           _markdown(run_path, results, table, errata, figs,
                                                     md_extra)),
             "html": atomic_write_text(out_dir / "report.html",
                                       _html(run_path, results, table, errata, figs,
                                             html_extra))}
    for name, (png, pdf) in figs.items():
        paths[f"{name}.png"], paths[f"{name}.pdf"] = png, pdf
    return paths
