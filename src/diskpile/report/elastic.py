"""The report's sections "Anisotropy", "Point force" and "Unloading", from the files
``diskpile elastic``, ``diskpile point-load`` and ``diskpile unload`` write (one pile:
value +- its jackknife error; an ensemble: mean +- sem, or median +- its error, over the
piles).

Room: the report sections of the stiffness tensor and the point force. Imports
``anisotropy``, ``report.page``.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from pathlib import Path

from .page import html_table, markdown_table, value_error

__all__ = ["load", "sections", "unload_section"]


def load(folder) -> tuple[dict | None, dict | None, Path | None]:
    """(elastic.json, point_load.json, point_load.png) found in ``folder`` (or in its
    sub-folders ``elastic/`` and ``point_load/``, the layout next to a run file); None
    for each that is not there."""
    folder = Path(folder)

    def find(*names):
        for sub in ("", "elastic", "point_load"):
            p = folder / sub / names[0]
            if p.exists():
                return p
        return None

    def read(p):
        try:
            return json.loads(p.read_text()) if p else None
        except (OSError, ValueError):
            return None

    return read(find("elastic.json")), read(find("point_load.json")), find("point_load.png")


def _ve(d: dict, key: str) -> tuple[float, float | None]:
    v = d.get(key)
    if isinstance(v, dict):
        return v.get("mean", math.nan), v.get("sem")
    return (math.nan if v is None else v), d.get(f"{key}_err")


def _tensor_text(t: dict) -> list[str]:
    """The findings of a tensor in sentences."""
    dem = t.get("dem", {})
    frz = t.get("frozen_network", {})
    b, be = _ve(dem, "betti_ratio")
    r, re_ = _ve(dem, "ratio_C11_to_C22")
    e_iso, _ = _ve(dem, "youngs_modulus_isotropic")
    ratio, ratio_e = _ve(dem, "ratio_isotropic_to_vertical")
    fb, _ = _ve(frz, "betti_ratio")
    z = (b - 1.0) / be if be else math.nan
    out = [f"Reciprocity (Maxwell-Betti, model-free: the gravity case's virial against the "
           f"lateral case's mean vertical displacement): DEM {value_error(b, be)} "
           f"({z:+.1f} errors from 1), frozen network {fb:.5g} (exact for any linear "
           f"elastic network; its linear solve gives 1 to round-off)."]
    out.append(f"Isotropy: C11 / C22 = {value_error(r, re_)} for the DEM. Read as "
               f"isotropic (the paper), E' = {e_iso:.4g}; the tensor's vertical modulus "
               f"E_2 is {value_error(ratio, ratio_e)} times smaller.")
    if t.get("warnings"):
        out.append("Warnings: " + "; ".join(t["warnings"]))
    return out


def _point_rows(p: dict) -> list[list[str]]:
    names = {"dem": "DEM", "frozen_network": "frozen network",
             "isotropic_elastic": "isotropic elastic layer",
             "anisotropic_elastic": "anisotropic elastic layer"}
    rows = []
    for key, name in names.items():
        d = p.get(key, {})
        if "error" in d or not d:
            rows.append([name, "-", "-", d.get("error", "")])
            continue
        piles = d.get("piles", {})
        spread = ""
        if piles:
            f, s = piles["fwhm_over_height"]["mean"], piles["fwhm_over_height"]["sem"]
            spread = f"piles' own: {value_error(f, s)}"
        rows.append([name, value_error(d["fwhm_over_height"], d.get("fwhm_over_height_err")),
                     value_error(d["peak"], d.get("peak_err")), spread])
    return rows


def sections(tensor: dict | None, point: dict | None, png: Path | None, where
             ) -> tuple[list[str], list[str]]:
    """(Markdown lines, HTML fragments) of the two sections (empty where neither file
    is given), for a report in the folder ``where`` (the Markdown links the figure
    relative to it)."""
    from ..anisotropy import markdown

    md: list[str] = []
    frags: list[str] = []
    e = html.escape
    if tensor:
        text = _tensor_text(tensor)
        table = markdown(tensor)
        md += ["## Anisotropy", "", table, *[p for t in text for p in (t, "")]]
        frags += ["<h2>Anisotropy</h2>", f"<pre>{e(table)}</pre>",
                  *[f"<p>{e(t)}</p>" for t in text]]
    if point:
        head = ["profile", "FWHM / h", "peak h t", "note"]
        rows = _point_rows(point)
        intro = (f"A force of {point.get('force_disk_weights', math.nan):.3g} mean disk "
                 f"weights on a surface disk; the base's vertical reaction per unit length "
                 f"t(x) against the distance from the load, in units of the pile height h "
                 f"(W / h = {point.get('width_over_height', math.nan):.3g}); FWHM at half "
                 f"the peak above the period's mean.")
        if point.get("width_over_height", math.inf) < 4:
            intro += (" This pile is too narrow for the width to mean much: the force "
                      "spreads over the whole period (widths from piles with W / h >~ 4, "
                      "docs/anisotropy.md).")
        md += ["## Point force", "", intro, "", *markdown_table(head, rows, code=-1), ""]
        frags += ["<h2>Point force</h2>", f"<p>{e(intro)}</p>",
                  html_table(head, rows, code=-1)]
        if png is not None and Path(png).exists():
            md += [f"![point force]({os.path.relpath(png, where)})", ""]
            data = base64.b64encode(Path(png).read_bytes()).decode("ascii")
            frags.append(f"<figure><img alt='point force' src='data:image/png;base64,"
                         f"{data}'></figure>")
    return md, frags


def unload_section(summary: dict, png: Path | None, where) -> tuple[list[str], list[str]]:
    """(Markdown lines, HTML fragments) of the section "Unloading": one pile's sweep
    (``diskpile unload``'s unload.json) or an ensemble's (:func:`diskpile.unload.
    run_ensemble`; medians over the piles +- their errors), with the incremental
    quasi-static path beside the DEM, and its contact map beside ``png``."""
    e = html.escape
    ramp = summary.get("mode") == "ramp"
    base = 0.0 if ramp else 1.0
    head = ["unloading", "E'_secant / E'_network", "E'_incremental / E'_DEM",
            "dissipation (irreversible)", "residual fraction", "residual (incremental)",
            "opened", "opened (incremental)"]

    def cell(st, key, shift=0.0):
        v = st.get(key, math.nan)
        if isinstance(v, dict):
            return value_error(v["median"] - shift, v["median_sem"])
        return value_error(v - shift, None)

    rows = []
    for st in summary["steps"]:
        if "ratio_secant_to_frozen_network" not in st and "secant_modulus" in st:
            st = st | {"ratio_secant_to_frozen_network": st["secant_modulus"]
                       / st["secant_modulus_frozen_network"],
                       "ratio_secant_incremental_to_dem":
                           st.get("secant_modulus_incremental", math.nan)
                           / st["secant_modulus"]}
        rows.append([f"{100 * st['unloading']:.3g} %",
                     cell(st, "ratio_secant_to_frozen_network"),
                     cell(st, "ratio_secant_incremental_to_dem"),
                     cell(st, "dissipated_energy_over_elastic", base),
                     *[cell(st, k) for k in ("residual_fraction",
                                             "residual_fraction_incremental", "opened",
                                             "opened_incremental")]])
    on = summary.get("onset_dissipation")
    if isinstance(on, dict):
        def stat(d):
            sem = None if d["sem"] is None else 100 * d["sem"]
            return (f"{value_error(100 * d['mean'], sem)} % unloading (mean +- sem over "
                    f"the {d['n']} piles that reach it; {d['never']} do not in the range)")
        where_on = stat(on)
        broke = stat(summary["incremental_breakdown"])
        who = f"each pile's rest state ({summary['n_piles']} piles; medians +- their errors)"
    else:
        def pct(v, err=None):
            return "none in the range" if v is None else \
                f"{value_error(100 * v, None if err is None else 100 * err)} % unloading"
        where_on = pct(on, summary.get("onset_dissipation_err"))
        broke = pct(summary.get("incremental", {}).get("breakdown"))
        who = "the pile's rest state"
    how = "ramps" if ramp else "steps"
    text = (f"Unloading-reloading cycles of growing amplitude from {who}, each change of "
            f"gravity by {how}: the onset of dissipation (a cycle dissipating 10 % of its "
            f"increment's elastic energy beyond its reversible part): {where_on}. The "
            f"incremental quasi-static path of the rest state meets its first mechanism at "
            f"{broke}. docs/unloading.md explains the columns.")
    title = f"Unloading ({how})"
    md = [f"## {title}", "", text, "", *markdown_table(head, rows, code=-1), ""]
    frags = [f"<h2>{e(title)}</h2>", f"<p>{e(text)}</p>", html_table(head, rows, code=-1)]
    if png is not None:
        png = Path(png)
        for fig, alt in ((png, "unloading"),
                         (png.with_name(png.stem + "_contacts.png"), "contact changes")):
            if fig.exists():
                md += [f"![{alt}]({os.path.relpath(fig, where)})", ""]
                data = base64.b64encode(fig.read_bytes()).decode("ascii")
                frags.append(f"<figure><img alt='{alt}' src='data:image/png;base64,{data}'>"
                             "</figure>")
    return md, frags
