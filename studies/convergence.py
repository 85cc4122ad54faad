"""Convergence of the elastic constants with pile width and ensemble size.

    .venv/bin/python studies/convergence.py [--widths 25 50 100 200] [--seeds 64 32 16 8]
        [--jobs 2] [--out results/convergence] [--docs docs]

For each width W (in D_max) the paper's pile (``configs/paper.toml``: 495 disks, 25 per
layer, 19.8 layers) is widened at the same height: n = round(19.8 W) disks, W per layer.
One ensemble per width runs into ``OUT/width_<W>/`` (:func:`diskpile.ensemble.run_ensemble`
at dt = 3.16e-6 s; finished piles are reused, so a rerun is cheap); the default seeds per
width (64, 32, 16, 8) hold the same number of disks at every width. The first width is the
reference (the paper's 25 D_max; its ensemble is the one ``diskpile reproduce configs/paper.toml
--seeds 64 --dt 3.16e-6 --out OUT/width_25`` makes, with its per-pile reports).

Over the piles whose response was elastic, for each of :data:`KEYS` that the piles carry:

(a) for the reference ensemble, the mean and its standard error sem = std / sqrt(n)
    against the number of piles (the first n seeds, n = 2, 4, ..., 64);
(b) per width, mean +- sem, the between-pile std (does it fall as 1/sqrt(W)?), the mean of
    the piles' own errors ``<key>_err`` where they carry one, and the difference of the
    means from the reference width in units of their combined sem.

Writes ``DOCS/convergence.md``, ``DOCS/figures/convergence_ensemble.png``,
``DOCS/figures/convergence_width.png`` and ``OUT/convergence.json``, each atomically.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "configs" / "paper.toml"
DT = 3.16e-6
WIDTHS = (25, 50, 100, 200)
SEEDS = (64, 32, 16, 8)
SIZES = (2, 4, 8, 16, 32, 64)

#: the quantities of the study, in order (a key the piles lack is left out)
KEYS = ("youngs_modulus", "poisson_ratio", "C22", "C12", "strain_fluctuation",
        "strain_fluctuation_robust", "ratio_measured_to_frozen_network",
        "ratio_voigt_to_measured")
#: the quantities of the ensemble-size figure (a)
SIZE_KEYS = ("youngs_modulus", "poisson_ratio", "ratio_measured_to_frozen_network")
#: axis labels (moduli in the paper's units: stress m g / l, l = 1 cm, per unit strain)
LABELS = {"youngs_modulus": "E' [m g / l]",
          "poisson_ratio": r"$\nu$ [-]",
          "C22": "C22 [m g / l]",
          "C12": "C12 [m g / l]",
          "strain_fluctuation": "strain fluctuation [-]",
          "strain_fluctuation_robust": "strain fluctuation, robust [-]",
          "ratio_measured_to_frozen_network": "E' measured / frozen network [-]",
          "ratio_voigt_to_measured": "E' Voigt / measured [-]"}
SHORT = {"youngs_modulus": "E'", "poisson_ratio": r"$\nu$", "C22": "C22", "C12": "C12",
         "strain_fluctuation": "fluct.", "strain_fluctuation_robust": "fluct. robust",
         "ratio_measured_to_frozen_network": "E'/E'_frozen",
         "ratio_voigt_to_measured": "E'_Voigt/E'"}


# --------------------------------------------------------------------------- pure functions

def width_config(base, width: int):
    """The paper's pile ``base`` widened to ``width`` D_max at the same height: the disk
    count and the disks per layer scaled by width / base width (the paper: n = round(19.8 W),
    W per layer). Raises ConfigError where the result does not validate."""
    scale = width / base.box.width_dmax
    return dataclasses.replace(
        base,
        particles=dataclasses.replace(base.particles, n=round(base.particles.n * scale)),
        box=dataclasses.replace(base.box, width_dmax=float(width)),
        deposition=dataclasses.replace(base.deposition,
                                       per_layer=round(base.deposition.per_layer * scale)))


def default_seeds(width: int, ref_width: int = WIDTHS[0], ref_seeds: int = SEEDS[0]) -> int:
    """Piles at ``width`` holding as many disks as ``ref_seeds`` piles at ``ref_width``."""
    return max(1, round(ref_seeds * ref_width / width))


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_)) and math.isfinite(float(v))


def elastic(piles: dict) -> tuple[list[tuple[int, dict]], list[int]]:
    """Split {seed: results} into the elastic piles, as [(seed, results)] in seed order,
    and the seeds left out (``elastic_response`` false; a pile without the key counts as
    elastic, as in :func:`diskpile.ensemble.elastic_piles`, but unlike it there is no
    fallback to all piles when none is elastic)."""
    order = sorted(piles, key=int)
    kept = [(int(s), piles[s]) for s in order if piles[s].get("elastic_response", True)]
    out = [int(s) for s in order if not piles[s].get("elastic_response", True)]
    return kept, out


def values(piles: list[dict], key: str) -> np.ndarray:
    """The finite numbers ``key`` takes over ``piles`` (missing or non-numeric skipped)."""
    return np.array([float(p[key]) for p in piles if _number(p.get(key))], float)


def stats(vals) -> dict:
    """{"mean", "std" (ddof=1), "sem" (std / sqrt(n)), "n"} of ``vals``; mean None for
    n = 0, std and sem None for n < 2 (never NaN)."""
    vals = np.asarray(vals, float)
    n = len(vals)
    mean = float(vals.mean()) if n else None
    std = float(vals.std(ddof=1)) if n > 1 else None
    return {"mean": mean, "std": std, "sem": None if std is None else std / math.sqrt(n),
            "n": n}


def agreement(a: dict, b: dict) -> float | None:
    """(mean_a - mean_b) / sqrt(sem_a^2 + sem_b^2), the difference of two means in units
    of its combined standard error; None where either sem is undefined or both are 0."""
    if a["sem"] is None or b["sem"] is None:
        return None
    combined = math.hypot(a["sem"], b["sem"])
    return None if combined == 0 else (a["mean"] - b["mean"]) / combined


def present(piles: list[dict], keys=KEYS) -> list[str]:
    """The ``keys`` that at least one of ``piles`` carries as a finite number."""
    return [k for k in keys if any(_number(p.get(k)) for p in piles)]


def size_rows(piles: dict, keys=SIZE_KEYS, sizes=SIZES) -> list[dict]:
    """The ensemble-size study of one ensemble {seed: results}: for each n of ``sizes``
    not above the number of piles (and the whole ensemble when it is not one of them), the
    first n seeds, their elastic piles, and per present key the :func:`stats` over them.

    Returns:
        [{"seeds": n, "elastic": the elastic piles among them, "excluded": their seeds
        left out, "key": key, **stats}], by key then n.
    """
    order = sorted(piles, key=int)
    counts = [n for n in sizes if n <= len(order)]
    if order and len(order) not in counts:
        counts.append(len(order))
    all_kept, _ = elastic(piles)
    rows = []
    for key in present([p for _, p in all_kept], keys):
        for n in counts:
            kept, out = elastic({s: piles[s] for s in order[:n]})
            rows.append({"key": key, "seeds": n, "elastic": len(kept), "excluded": out,
                         **stats(values([p for _, p in kept], key))})
    return rows


def width_rows(by_width: dict, keys=KEYS, reference=None) -> list[dict]:
    """The width study: for each width {W: {seed: results}} and each key that any elastic
    pile carries, the :func:`stats` over the elastic piles, the mean of the piles' own
    errors ``<key>_err`` (``err_mean``, with ``err_n``; None where none carries one), and
    ``z``, :func:`agreement` with the ``reference`` width (default: the first; None there).

    Returns:
        [{"key", "width", "piles" (run), "elastic", **stats, "err_mean", "err_n",
        "ref_n" (the reference's n), "z"}],
        by key then width.
    """
    widths = list(by_width)
    reference = widths[0] if reference is None else reference
    kept = {w: [p for _, p in elastic(by_width[w])[0]] for w in widths}
    keys = present([p for w in widths for p in kept[w]], keys)
    rows = []
    for key in keys:
        ref = stats(values(kept[reference], key)) if reference in kept else None
        for w in widths:
            s = stats(values(kept[w], key))
            err = values(kept[w], f"{key}_err")
            rows.append({"key": key, "width": w, "piles": len(by_width[w]),
                         "elastic": len(kept[w]), **s,
                         "err_mean": float(err.mean()) if len(err) else None,
                         "err_n": len(err), "ref_n": 0 if ref is None else ref["n"],
                         "z": None if w == reference or ref is None else agreement(s, ref)})
    return rows


def combined_rows(rows: list[dict]) -> list[dict]:
    """Per key, the widths' means combined with inverse-variance weights (each width's
    ensemble is an independent sample of the same material if there is no finite-size
    effect): {"key", "mean", "sem" (1 / sqrt(sum w)), "n" (piles), "widths", "chi2", "dof"
    (sum of ((mean_W - combined) / sem_W)^2 over the widths, and widths - 1: a chi2 well
    above dof says the widths disagree and the combination is not valid)}; only widths
    with a defined, positive sem count, and a key needs two of them.
    """
    out = []
    for key in dict.fromkeys(r["key"] for r in rows):
        rs = [r for r in rows if r["key"] == key and r["sem"] and r["mean"] is not None]
        if len(rs) < 2:
            continue
        w = np.array([1 / r["sem"] ** 2 for r in rs])
        m = np.array([r["mean"] for r in rs])
        mean = float(np.sum(w * m) / w.sum())
        out.append({"key": key, "mean": mean, "sem": float(1 / np.sqrt(w.sum())),
                    "n": int(sum(r["n"] for r in rs)), "widths": [r["width"] for r in rs],
                    "chi2": float(np.sum(w * (m - mean) ** 2)), "dof": len(rs) - 1})
    return out


def combined_table(rows: list[dict]) -> list[str]:
    """The combined rows as a Markdown table."""
    return markdown_table(
        ["quantity", "widths [D_max]", "piles", "mean +- sem", "sem / |mean|", "chi2 / dof"],
        [[r["key"], ", ".join(map(str, r["widths"])), str(r["n"]),
          f"{fmt(r['mean'])} +- {fmt(r['sem'], 2)}",
          f"{100 * r['sem'] / abs(r['mean']):.1f} %" if r["mean"] else "-",
          f"{r['chi2']:.2f} / {r['dof']}"] for r in rows])


def fmt(v, digits: int = 4) -> str:
    """A number to ``digits`` significant figures ("-" for None)."""
    return "-" if v is None else f"{v:.{digits}g}"


def fmt_pm(s: dict) -> str:
    """"mean +- sem (n)", or "undefined (n = k)" where the sem is undefined."""
    if s["n"] == 0:
        return "undefined (n = 0)"
    if s["sem"] is None:
        return f"{fmt(s['mean'])} +- undefined (n = {s['n']})"
    return f"{fmt(s['mean'])} +- {fmt(s['sem'], 2)} ({s['n']})"


def fmt_std(s: dict) -> str:
    """The std, or "undefined (n = k)"."""
    return f"undefined (n = {s['n']})" if s["std"] is None else fmt(s["std"], 3)


def fmt_z(row: dict, reference) -> str:
    """The agreement z-score of a width row ("reference" on the reference width)."""
    if row["width"] == reference:
        return "reference"
    if row["z"] is None:
        if row["n"] < 2:
            return f"undefined (n = {row['n']})"
        if row["ref_n"] < 2:
            return f"undefined (n = {row['ref_n']} at {reference} D_max)"
        return "undefined (both sem 0)"
    return f"{row['z']:+.2f}"


def markdown_table(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table (first column left, the rest right aligned)."""
    return ["| " + " | ".join(header) + " |", "|---|" + "---:|" * (len(header) - 1),
            *["| " + " | ".join(r) + " |" for r in rows]]


def size_table(rows: list[dict]) -> list[str]:
    """The ensemble-size rows as a Markdown table."""
    return markdown_table(
        ["quantity", "first n seeds", "elastic piles", "mean +- sem (n)", "std",
         "sem sqrt(n)"],
        [[r["key"], str(r["seeds"]), str(r["elastic"]), fmt_pm(r), fmt_std(r),
          fmt_std({**r, "std": None if r["sem"] is None else r["sem"] * math.sqrt(r["n"])})]
         for r in rows])


def width_table(rows: list[dict], reference) -> list[str]:
    """The width rows as a Markdown table."""
    return markdown_table(
        ["quantity", "width [D_max]", "elastic / piles", "mean +- sem (n)",
         "between-pile std", "mean per-pile error", f"z against {reference} D_max"],
        [[r["key"], str(r["width"]), f"{r['elastic']} / {r['piles']}", fmt_pm(r),
          fmt_std(r), "-" if r["err_mean"] is None else
          f"{fmt(r['err_mean'], 3)} ({r['err_n']})", fmt_z(r, reference)] for r in rows])


def timing_table(timing: list[dict]) -> list[str]:
    """Per width: disks, piles, elastic piles, this call's wall time and the piles' own."""
    return markdown_table(
        ["width [D_max]", "disks per pile", "piles", "elastic", "wall s (this call)",
         "sum of the piles' wall_time_s"],
        [[str(t["width"]), str(t["disks"]), str(t["piles"]), str(t["elastic"]),
          f"{t['wall_s']:.1f}", f"{t['piles_wall_s']:.1f}"] for t in timing])


def disagreements(rows: list[dict], limit: float = 2.0) -> list[str]:
    """"key at W D_max (z = ...)" of the width rows with |z| > ``limit``."""
    return [f"{r['key']} at {r['width']} D_max (z = {r['z']:+.2f})" for r in rows
            if r["z"] is not None and abs(r["z"]) > limit]


def markdown(study: dict, figures: dict) -> str:
    """docs/convergence.md from the study's JSON record and {name: path relative to the
    docs folder} of its figures."""
    ref = study["reference_width"]
    m = study["machine"]
    lines = [
        "# Convergence of the elastic constants with pile width and ensemble size", "",
        "Generated by `studies/convergence.py`; do not edit by hand.", "",
        f"- command: `{study['command']}`",
        f"- date: {study['date']}; diskpile {study['version']}",
        f"- machine: {m['cpu']} ({m['cores']} cores; platform.processor() = "
        f"`{m['processor'] or '(empty)'}`)",
        f"- piles: the paper's pile (`configs/paper.toml`) widened at the same height "
        f"(n = round({study['layers']:.3g} W) disks, W per layer), dt = {study['dt']:g} s, "
        f"seeds 1..N per width; statistics over the piles whose response to the gravity "
        f"change was elastic; n counts the piles with a finite value; sem = std / sqrt(n), "
        f"std the sample standard deviation (ddof = 1).",
        f"- quantities: {', '.join(study['keys']) or 'none'}"
        + (f"; not in the piles' results (skipped): {', '.join(study['missing_keys'])}"
           if study["missing_keys"] else ""), "",
        "## Runs", "", *timing_table(study["timing"]), "",
        "## (a) Ensemble size", "",
        f"The {ref} D_max ensemble, its first n seeds: if the piles are independent "
        f"samples the sem falls as 1/sqrt(n), i.e. sem sqrt(n) stays at the std.", "",
        *size_table(study["ensemble_size"]), "",
        f"![ensemble size]({figures['ensemble']})", "",
        "Fig. a. Top: mean +- sem over the elastic piles among the first n seeds, with the "
        "whole ensemble's mean (line) and its +- sem band. Bottom: the sem against n "
        "(log-log; error bars +- sem / sqrt(2 (n - 1))) with the reference std / sqrt(n) "
        "of the whole ensemble (dashed).", "",
        "## (b) Pile width", "",
        f"Per width the mean +- sem over its piles, the between-pile std (a self-averaging "
        f"scatter falls as 1/sqrt(W)), the mean of the piles' own standard errors "
        f"`<key>_err` where the piles carry them (comparable to the std if those errors "
        f"are right), and z = (mean_W - mean_{ref}) / sqrt(sem_W^2 + sem_{ref}^2): "
        f"|z| > 2 points to a finite-size effect.", "",
        *width_table(study["width"], ref), ""]
    off = disagreements(study["width"])
    lines += [("|z| > 2: " + "; ".join(off) + ".") if off else
              f"No mean differs from the {ref} D_max ensemble by more than 2 combined sem "
              f"(where defined).", "",
              f"![pile width]({figures['width']})", "",
              f"Fig. b. Left: the mean at each width over the {ref} D_max mean, error bars "
              f"+- sem / |mean_{ref}| (points shifted sideways a little per quantity). "
              f"Right: the between-pile std over the std at {ref} D_max (filled, error bars "
              f"+- std / sqrt(2 (n - 1))), the mean per-pile error over the same (open, "
              f"where carried), and the reference (W / {ref})^(-1/2) (dashed). All "
              f"dimensionless; the paper's per-slice strain fluctuation, which scatters by "
              f"its own size, only in the table.", "",
              "## (c) All widths combined", "",
              "Where the widths agree (chi2 near its degrees of freedom), their ensembles "
              "are independent samples of one material and their means combine with "
              "inverse-variance weights:", "",
              *combined_table(study.get("combined", [])), ""]
    for w, seeds in study["excluded"].items():
        if seeds:
            lines.append(f"Left out (response not elastic) at {w} D_max: seeds "
                         f"{', '.join(map(str, seeds))}.")
    return "\n".join(lines).rstrip() + "\n"


# --------------------------------------------------------------------------- figures

def _save(fig, path: Path) -> Path:
    """Save ``fig`` as PNG at ``path`` through a temporary file and os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        fig.savefig(tmp, format="png", dpi=150)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _rc():
    import matplotlib

    matplotlib.use("Agg")
    return matplotlib.rc_context({"font.size": 10, "axes.labelsize": 10,
                                  "legend.fontsize": 8, "axes.titlesize": 10})


def fig_ensemble(rows: list[dict], path: Path, reference) -> Path:
    """Fig. a: mean +- sem and the sem against the number of piles, per quantity."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    keys = [k for k in SIZE_KEYS if any(r["key"] == k for r in rows)]
    with _rc():
        fig = Figure(figsize=(3.6 * max(1, len(keys)), 5.6), layout="constrained")
        axes = fig.subplots(2, max(1, len(keys)), squeeze=False, sharex=True)
        for c, key in enumerate(keys):
            rs = [r for r in rows if r["key"] == key and r["mean"] is not None]
            if not rs:
                continue
            full = rs[-1]
            n = np.array([r["n"] for r in rs], float)
            mean = np.array([r["mean"] for r in rs])
            sem = np.array([np.nan if r["sem"] is None else r["sem"] for r in rs])
            top, bot = axes[0, c], axes[1, c]
            top.errorbar(n, mean, yerr=sem, fmt="o", color="C0", capsize=3,
                         label="first n seeds: mean +- sem")
            top.axhline(full["mean"], color="k", lw=1, label=f"all {full['n']}: mean")
            if full["sem"] is not None:
                top.axhspan(full["mean"] - full["sem"], full["mean"] + full["sem"],
                            color="k", alpha=0.12, lw=0, label="all: +- sem")
            top.set_ylabel(LABELS[key])
            top.set_title(f"{SHORT[key]}, {reference} D_max piles")
            ok = np.isfinite(sem)
            bot.errorbar(n[ok], sem[ok], yerr=sem[ok] / np.sqrt(2 * (n[ok] - 1)), fmt="o",
                         color="C1", capsize=3, label="sem = std / sqrt(n)")
            bot.set_yscale("log")
            if full["std"] is not None:
                nn = np.geomspace(max(1.5, n.min() * 0.8), n.max() * 1.25, 50)
                bot.loglog(nn, full["std"] / np.sqrt(nn), "--", color="k",
                           label="std(all) / sqrt(n)")
            bot.set_xlabel("number of elastic piles n")
            bot.set_ylabel(f"sem of {SHORT[key]} [{LABELS[key].split('[')[-1]}")
            top.set_xscale("log", base=2)
            top.set_xticks(n, [str(int(v)) for v in n])
            top.xaxis.set_minor_locator(NullLocator())
            for ax in (top, bot):
                if c == 0:
                    ax.legend(loc="best")
                ax.grid(alpha=0.3, which="both")
        if not keys:
            axes[0, 0].text(0.5, 0.5, "no data", ha="center", transform=axes[0, 0].transAxes)
        return _save(fig, path)


def fig_width(rows: list[dict], path: Path, reference) -> Path:
    """Fig. b: the means over the reference mean and the between-pile std over the
    reference std against the width, every quantity on the same two axes."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    # the paper's per-slice fluctuation scatters by its own size (it divides by slice
    # strains near zero): in the table, not on these axes
    keys = [k for k in dict.fromkeys(r["key"] for r in rows) if k != "strain_fluctuation"]
    widths = sorted({r["width"] for r in rows})
    with _rc():
        fig = Figure(figsize=(10.5, 4.4), layout="constrained")
        left, right = fig.subplots(1, 2)
        shift = np.linspace(-0.04, 0.04, max(1, len(keys)))
        for i, key in enumerate(keys):
            rs = {r["width"]: r for r in rows if r["key"] == key}
            ref = rs.get(reference)
            if ref is None or not ref["mean"]:
                continue
            color = f"C{i % 10}"
            w = np.array([x for x in widths if x in rs and rs[x]["mean"] is not None])
            x = w * np.exp(shift[i])
            m = np.array([rs[v]["mean"] for v in w]) / ref["mean"]
            e = np.array([np.nan if rs[v]["sem"] is None else rs[v]["sem"] for v in w]) \
                / abs(ref["mean"])
            left.errorbar(x, m, yerr=e, fmt="o-", color=color, capsize=3, lw=0.8,
                          label=SHORT[key])
            if ref["std"]:
                ws = [v for v in w if rs[v]["std"] is not None]
                s = np.array([rs[v]["std"] for v in ws]) / ref["std"]
                se = s / np.sqrt(2 * (np.array([rs[v]["n"] for v in ws]) - 1))
                right.errorbar(np.array(ws) * np.exp(shift[i]), s, yerr=se, fmt="o-",
                               color=color, capsize=3, lw=0.8, label=SHORT[key])
                we = [v for v in w if rs[v]["err_mean"] is not None]
                if we:
                    right.plot(np.array(we) * np.exp(shift[i]),
                               np.array([rs[v]["err_mean"] for v in we]) / ref["std"],
                               "o", mfc="none", color=color,
                               label=f"{SHORT[key]}: mean per-pile error")
        ww = np.geomspace(min(widths) * 0.85, max(widths) * 1.15, 50)
        right.plot(ww, np.sqrt(reference / ww), "--", color="k",
                   label=f"(W / {reference})$^{{-1/2}}$")
        left.axhline(1.0, color="k", lw=1)
        left.set_xscale("log")
        right.set_xscale("log")
        right.set_yscale("log")
        left.set_xlabel("pile width W [D_max]")
        right.set_xlabel("pile width W [D_max]")
        left.set_ylabel(f"mean / mean at {reference} D_max [-]")
        right.set_ylabel(f"between-pile std / std at {reference} D_max [-]")
        left.set_title("finite-size effect on the means (+- sem)")
        right.set_title("self-averaging of the scatter between piles")
        for ax in (left, right):
            ax.set_xticks(widths, [str(v) for v in widths])
            ax.xaxis.set_minor_locator(NullLocator())
            ax.grid(alpha=0.3, which="both")
            ax.legend(loc="best", ncol=2 if len(keys) > 4 else 1)
        return _save(fig, path)


# --------------------------------------------------------------------------- driver

def machine() -> dict:
    """The CPU model (/proc/cpuinfo), platform.processor(), the core count, the host."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "processor": platform.processor(), "cores": os.cpu_count(),
            "platform": platform.platform()}


def run_width(base, width: int, seeds: int, out: Path, jobs: int, reference) -> tuple:
    """Run (or reuse) the ensemble of ``width``; returns (its summary, timing record)."""
    from diskpile.ensemble import run_ensemble

    cfg = width_config(base, width)
    folder = out / f"width_{width}"
    t0 = time.perf_counter()
    done = []

    def progress(seed, status):
        done.append(seed)
        print(f"width {width}: seed {seed} {status} ({len(done)}/{seeds}, "
              f"{time.perf_counter() - t0:.0f} s)", flush=True)

    # the reference ensemble carries each pile's report, as `diskpile reproduce` makes
    # it; run without one there, each reused pile would be analysed again
    summary = run_ensemble(cfg, folder, range(1, seeds + 1), jobs=jobs, dt=DT,
                           report=width == reference, progress=progress)
    wall = time.perf_counter() - t0
    piles = summary["piles"]
    kept, _ = elastic(piles)
    timing = {"width": width, "disks": cfg.particles.n, "per_layer": cfg.deposition.per_layer,
              "piles": len(piles), "elastic": len(kept), "wall_s": wall,
              "piles_wall_s": float(sum(values(list(piles.values()), "wall_time_s")))}
    print(f"width {width}: {len(piles)} piles ({len(kept)} elastic) in {wall:.1f} s",
          flush=True)
    return summary, timing


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--widths", type=int, nargs="+", default=list(WIDTHS),
                    help="pile widths in D_max; the first is the reference (default "
                         "25 50 100 200)")
    ap.add_argument("--seeds", type=int, nargs="+",
                    help="piles per width, one per width (default 64 32 16 8: 1600 D_max "
                         "of pile per width)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "convergence")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    args = ap.parse_args(argv)
    seeds = args.seeds or [default_seeds(w, args.widths[0]) for w in args.widths]
    if len(seeds) != len(args.widths):
        ap.error(f"--seeds needs one count per width ({len(args.widths)}), got {len(seeds)}")
    if min(seeds) < 1 or min(args.widths) < 1 or args.jobs < 1:
        ap.error("widths, seeds and jobs must be >= 1")
    if len(set(args.widths)) != len(args.widths):
        ap.error(f"the widths must be distinct, got {args.widths}")

    from diskpile import __version__, config
    from diskpile.runfile import atomic_write_text

    base = config.load(PAPER)
    reference = args.widths[0]
    for w in args.widths:
        width_config(base, w)  # validate them all before running any
    by_width, timing = {}, []
    for w, n in zip(args.widths, seeds):
        summary, t = run_width(base, w, n, args.out, args.jobs, reference)
        by_width[w] = summary["piles"]
        timing.append(t)

    keys = present([p for piles in by_width.values() for _, p in elastic(piles)[0]])
    study = {
        "command": "python studies/convergence.py " + shlex.join(
            sys.argv[1:] if argv is None else argv),
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "version": __version__, "machine": machine(), "dt": DT,
        "layers": base.particles.n / base.deposition.per_layer,
        "widths": args.widths, "seeds": dict(zip(map(str, args.widths), seeds)),
        "reference_width": reference, "keys": keys,
        "missing_keys": [k for k in KEYS if k not in keys], "timing": timing,
        "excluded": {str(w): elastic(p)[1] for w, p in by_width.items()},
        "ensemble_size": size_rows(by_width[reference]),
        "width": width_rows(by_width, KEYS, reference)}
    study["combined"] = combined_rows(study["width"])
    figdir = args.docs / "figures"
    figs = {"ensemble": fig_ensemble(study["ensemble_size"],
                                     figdir / "convergence_ensemble.png", reference),
            "width": fig_width(study["width"], figdir / "convergence_width.png", reference)}
    rel = {k: os.path.relpath(p, args.docs) for k, p in figs.items()}
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "convergence.json",
                      json.dumps(study, indent=2, allow_nan=False) + "\n")
    atomic_write_text(args.docs / "convergence.md", markdown(study, rel))
    print(f"wrote {args.docs / 'convergence.md'}, {figs['ensemble']}, {figs['width']} and "
          f"{args.out / 'convergence.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
