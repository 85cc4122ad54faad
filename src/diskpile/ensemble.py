"""An ensemble of piles: the paper's protocol for several seeds, with mean +- sem.

``run_ensemble(cfg, out, seeds)`` runs one pile per seed into ``out/seed_<s>/run.h5``
(resumable and reused like a single ``diskpile run``), analyses each, writes each pile's
report into ``out/seed_<s>/report/`` (reused while current) and the ensemble's
``out/results.json``, ``out/slices.csv`` (the piles' slice profiles on their common
height grid: mean, std and number of piles per slice), the profile figures with +-1 std
bands in ``out/figures/`` and ``out/report.md`` and ``out/report.html``. Piles run in
``jobs`` worker processes ("spawn" context; ``jobs=1`` runs them in this process).

Room: N piles of one configuration in worker processes: their analyses, mean +- sem,
pooled moduli, banded figures and the ensemble report. Imports ``analysis``,
``anisotropy``, ``config``, ``errors``, ``lammps``, ``pointload``, ``protocol``,
``report.elastic``, ``report.figures``, ``report.page``, ``report.report``, ``results``,
``runfile``, ``unload``. Long because the ensemble's statistics and its report are one
unit of N piles.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import math
import multiprocessing
from pathlib import Path

import numpy as np

from . import __version__
from .analysis import FACTORS, Options, slices_csv
from .config import RunConfig
from .errors import DiskpileError
from .runfile import atomic_write_text
from .results import HEADLINE, paper_value, plain

__all__ = ["MAIN_KEYS", "RETRIES", "binned_rows", "elastic_piles", "mean_results",
           "mean_sem", "delta", "map_seeds", "paper_value", "pile", "pooled", "run_ensemble",
           "seed_folder", "summarise", "table", "voigt_decomposition"]

#: the quantities of the ensemble's report table, in order (:data:`diskpile.results.HEADLINE`)
MAIN_KEYS = HEADLINE


def seed_folder(out, seed: int) -> Path:
    """The run folder of one seed's pile."""
    return Path(out) / f"seed_{seed}"


def pile(cfg: RunConfig, folder: Path, options: Options = Options(), quiet: bool = True,
         report: bool = False, lammps: dict | None = None) -> tuple[str, dict]:
    """Run (or reuse) one pile and analyse it; returns (status, results of
    :func:`diskpile.report.report.run_results`).

    The analysis is reused while current (:func:`diskpile.report.report.cached_analysis`:
    the same run file, options and version): with ``report`` from the pile's report in
    ``folder/report/`` (written unless current), else from ``folder/analysis/results.json``
    (written atomically). ``lammps``: keyword arguments of
    :class:`diskpile.lammps.LammpsExperiment` to run it on LAMMPS, None for the native
    engine."""
    from .report.report import cached_analysis, run_results, write_report

    if lammps is None:
        from .protocol import Experiment

        outcome = Experiment(cfg, folder, quiet=quiet).run()
    else:
        from .lammps import LammpsExperiment

        outcome = LammpsExperiment(cfg, folder, quiet=quiet, **lammps).run()
    status = outcome.status
    if report:
        rep = folder / "report"
        if cached_analysis(outcome.path, rep, options) is None or \
                not (rep / "report.html").exists():
            write_report(outcome.path, rep, options)
        return status, cached_analysis(outcome.path, rep, options)[0]  # type: ignore[index]  # written
    cache = folder / "analysis"
    cached = cached_analysis(outcome.path, cache, options)
    if cached is not None:
        return status, cached[0]
    results = plain(run_results(outcome, options)[0])
    cache.mkdir(exist_ok=True)
    atomic_write_text(cache / "results.json", json.dumps(results, indent=1) + "\n")
    return status, results


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_))


def elastic_piles(piles: dict[int, dict]) -> tuple[list[dict], dict[str, str]]:
    """The piles the statistics are taken over: those whose response to the gravity change
    was elastic (``elastic_response``); a partly plastic one (contacts opened, closed or
    sliding beyond the analysis' threshold: a local collapse can make E' 100x smaller) is
    left out and listed as {seed: its warning}. When every pile is plastic all are kept.

    Args:
        piles: {seed: one pile's results}.

    Returns:
        (the piles kept, in seed order; {str(seed): reason} of those left out).
    """
    out = {str(s): "; ".join(p.get("warnings", [])) or "response not elastic"
           for s, p in piles.items() if not p.get("elastic_response", True)}
    kept = [p for s, p in piles.items() if str(s) not in out]
    return (kept, out) if kept else (list(piles.values()), {})


def summarise(piles: list[dict]) -> dict[str, dict]:
    """{key: {"mean", "std" (ddof=1; 0 for one pile), "sem" (std / sqrt(n); None, i.e.
    undefined, below 2 piles), "n"}} of every numeric top-level key of the per-pile
    results (n counts the finite values). A key whose piles carry a standard error
    ``<key>_err`` also gets "err_rms", the root mean square of the piles' own errors:
    with calibrated errors it matches "std" (docs/precision.md)."""
    keys = [k for k, v in piles[0].items() if _is_number(v)]
    out = {}
    for k in keys:
        vals = np.array([float(p[k]) for p in piles if _is_number(p.get(k))], float)
        vals = vals[np.isfinite(vals)]
        n = len(vals)
        mean = float(vals.mean()) if n else float("nan")
        std = float(vals.std(ddof=1)) if n > 1 else (0.0 if n == 1 else float("nan"))
        out[k] = {"mean": mean, "std": std, "sem": std / math.sqrt(n) if n > 1 else None,
                  "n": n}
        errs = np.array([float(p[f"{k}_err"]) for p in piles
                         if _is_number(p.get(f"{k}_err"))], float)
        errs = errs[np.isfinite(errs)]
        if len(errs):
            out[k]["err_rms"] = float(np.sqrt(np.mean(errs**2)))
    return out


def delta(rows: np.ndarray, f) -> dict:
    """A function of the ensemble's means with its standard error by the delta method.

    Args:
        rows: (n, k) one row of k per-pile numbers per pile.
        f: f(means (k,)) -> float.

    Returns:
        {"value": f(means), "sem": std over the piles of the linearised f (its gradient,
        by central differences, dotted with each pile's row minus the means) / sqrt(n)
        (None below 2 piles), "n"}.
    """
    rows = np.asarray(rows, float)
    n = len(rows)
    mean = rows.mean(axis=0)
    value = float(f(mean))
    if n < 2:
        return {"value": value, "sem": None, "n": n}
    scale = np.maximum(np.abs(mean), rows.std(axis=0)) * 1e-6 + 1e-300
    grad = np.array([(f(mean + h) - f(mean - h)) / (2 * h[k])
                     for k, h in enumerate(np.diag(scale))])
    influence = (rows - mean) @ grad
    return {"value": value, "sem": float(influence.std(ddof=1) / math.sqrt(n)), "n": n}


def _columns(piles: list[dict], keys) -> np.ndarray:
    """(n, k) the numbers ``keys`` of the piles that have all of them finite."""
    rows = [[float(p[k]) for k in keys] for p in piles
            if all(_is_number(p.get(k)) and math.isfinite(float(p[k])) for k in keys)]
    return np.array(rows, float).reshape(-1, len(keys))


#: the measurements an ensemble pools: the DEM ("") and the frozen networks' predictions
_POOLED = ("", "_frozen_network", "_frozen_network_unilateral")


def _modulus(s, nu) -> float:
    """E' = (1 - nu^2) / S."""
    return (1 - nu**2) / s


def pooled(piles: list[dict]) -> dict[str, dict]:
    """The ensemble's moduli and ratios from its mean compliances, each as :func:`delta`
    ({"value", "sem", "n"}).

    S = ``compliance_22`` is linear in the strain noise, so <S> is unbiased and
    C22 = 1 / <S>, E' = (1 - <nu>^2) / <S> carry only the ensemble's (small) second-order
    bias, where the mean of the piles' own moduli or ratios carries each pile's: the mean
    of E'_V / E' over piles is biased high by the piles' r^2 (~+9 % at 25 D_max), that of
    measured / frozen by ~+2 %. Keys: ``C22<tail>`` and ``youngs_modulus<tail>`` for the
    DEM (tail "") and each frozen network; ``ratio_measured_to<tail>`` (E' measured /
    E' of the network, over the piles that have both, paired: the same piles in both
    means); ``ratio_voigt_to_measured``. Piles without the keys are left out of an entry;
    {} when no pile has a compliance.
    """
    out: dict[str, dict] = {}
    for tail in _POOLED:
        rows = _columns(piles, (f"compliance_22{tail}", f"poisson_ratio{tail}"))
        if len(rows):
            out[f"C22{tail}"] = delta(rows, lambda m: 1 / m[0])
            out[f"youngs_modulus{tail}"] = delta(rows, lambda m: _modulus(m[0], m[1]))
    for tail in _POOLED[1:]:
        rows = _columns(piles, ("compliance_22", "poisson_ratio", f"compliance_22{tail}",
                                f"poisson_ratio{tail}"))
        if len(rows):
            out[f"ratio_measured_to{tail}"] = delta(
                rows, lambda m: _modulus(m[0], m[1]) / _modulus(m[2], m[3]))
    rows = _columns(piles, ("youngs_modulus_voigt", "compliance_22", "poisson_ratio"))
    if len(rows):
        out["ratio_voigt_to_measured"] = delta(rows, lambda m: m[0] / _modulus(m[1], m[2]))
    return out


def voigt_decomposition(piles: list[dict]) -> dict:
    """How much of the Voigt overestimate of E' is non-affine relaxation of the bonded
    network, contact opening and sliding, and the rest, from the pooled moduli
    (:func:`pooled`) of the piles that have all of them: {factor of :data:`FACTORS`:
    {"value", "sem", "n"}} (Voigt / frozen, frozen / unilateral, unilateral / measured)
    and ``share_<factor>``, its share of log(Voigt / measured), each by :func:`delta`;
    {} when no pile has all the keys."""
    keys = ["youngs_modulus_voigt"] + [f"{k}{t}" for t in _POOLED
                                       for k in ("compliance_22", "poisson_ratio")]
    rows = _columns(piles, keys)
    if not len(rows):
        return {}

    def moduli(m):
        return m[0], _modulus(m[3], m[4]), _modulus(m[5], m[6]), _modulus(m[1], m[2])

    def factors(m):
        v, f, u, d = moduli(m)
        return v / f, f / u, u / d

    out = {}
    for k, name in enumerate(FACTORS):
        out[name] = delta(rows, lambda m, k=k: factors(m)[k])
        out[f"share_{name}"] = delta(
            rows, lambda m, k=k: math.log(factors(m)[k]) / math.log(math.prod(factors(m))))
    return out


def _means(stats: dict) -> dict:
    """{key: mean, key_std: std} of :func:`summarise`'s output."""
    out = {}
    for k, s in stats.items():
        out[k], out[f"{k}_std"] = s["mean"], s["std"]
    return out


def mean_results(piles: list[dict]) -> dict:
    """The ensemble in the shape of one pile's results, for the figures: the mean of
    every numeric key with its std as ``<key>_std``, and the same of every number of
    each fit in ``"fits"``."""
    out = _means(summarise(piles))
    out["fits"] = {name: _means(summarise([p["fits"][name] for p in piles]))
                   for name in piles[0]["fits"]}
    return out


def binned_rows(piles: list[dict], slice_dmax: float) -> list[dict]:
    """The piles' slice profiles (``results["slices"]``) on their common height grid.

    Every pile's slices start at the base with the same width ``slice_dmax`` (D_max), so
    slice k covers the same heights in each pile; a slice is kept where at least half the
    piles have it (the pile heights differ). Each row holds the mean over the piles of
    every numeric column with its std (ddof=1; 0 for one pile) as ``<key>_std``, the
    number of piles (``piles``) and ``interior`` (interior in at least half of them).
    """
    by_slice: dict[int, list[dict]] = {}
    for p in piles:
        for r in p["slices"]:
            by_slice.setdefault(round(r["y_centre_dmax"] / slice_dmax - 0.5), []).append(r)
    rows = []
    for k in sorted(by_slice):
        group = by_slice[k]
        if 2 * len(group) >= len(piles):
            rows.append({**_means(summarise(group)), "piles": len(group),
                         "interior": 2 * sum(r["interior"] for r in group) >= len(group)})
    return rows


def _fmt(v) -> str:
    if v is None:
        return "-"
    return "nan" if not math.isfinite(v) else f"{v:.4g}"


def mean_sem(s: dict | None) -> str:
    """"mean +- sem (n)" of one :func:`summarise` entry; "mean (n = 1, sem undefined)"
    below 2 piles; "-" for a missing key."""
    if s is None:
        return "-"
    from .report.page import value_error

    if s.get("sem") is None:
        return f"{_fmt(s['mean'])} (n = {s['n']}, sem undefined)"
    if s["sem"] == 0 or not math.isfinite(s["mean"]):
        return f"{_fmt(s['mean'])} +- 0 ({s['n']})"
    return f"{value_error(s['mean'], s['sem'])} ({s['n']})"


def table(stats: dict) -> list[tuple[str, str, str, str]]:
    """(quantity, paper, "mean +- sem (n)", std between piles) of each of
    :data:`MAIN_KEYS`."""
    rows = []
    for k in MAIN_KEYS:
        s = stats.get(k)
        rows.append((k, _fmt(paper_value(k)), mean_sem(s), "-" if s is None else _fmt(s["std"])))
    return rows


_HEADER = ["quantity", "paper", "mean +- sem (n)", "std between piles"]


def _intro(summary: dict) -> list[str]:
    """The report's opening sentences (and the piles not at rest)."""
    from .report.page import value_error

    seeds = ", ".join(str(s) for s in summary["seeds"])
    out = [f"{len(summary['seeds'])} piles (seeds {seeds}); diskpile {summary['version']}. "
           f"Mean +- standard error of the mean (sem = std / sqrt(n), std with ddof=1) "
           f"over the piles, n = number of piles with a finite value; the last column is "
           f"the standard deviation between piles. Units as in each pile's report "
           f"(seed_<s>/report/report.md)."]
    kept = len(summary["seeds"]) - len(summary.get("excluded", {}))
    if kept < 2:
        out.append(f"sem undefined: {kept} elastic pile (an ensemble needs 2).")
    pool = summary.get("pooled", {})
    said = [f"{label} {value_error(pool[k]['value'], pool[k]['sem'])}"
            for k, label in (("youngs_modulus", "E'"), ("C22", "C22"),
                             ("ratio_measured_to_frozen_network", "measured / frozen network"),
                             ("ratio_measured_to_frozen_network_unilateral",
                              "measured / unilateral network"),
                             ("ratio_voigt_to_measured", "Voigt / measured"))
            if k in pool and pool[k]["sem"] is not None]
    if said:
        out.append("From the piles' mean compliances (unbiased, where a mean of the piles' "
                   "own moduli or ratios is biased by each pile's noise; docs/precision.md): "
                   + ", ".join(said) + ".")
    dec = summary.get("voigt_decomposition", {})
    if dec and dec[FACTORS[0]]["sem"] is not None:
        f = [value_error(dec[k]["value"], dec[k]["sem"]) for k in FACTORS]
        sh = [value_error(100 * dec[f"share_{k}"]["value"], 100 * dec[f"share_{k}"]["sem"])
              for k in FACTORS]
        out.append(f"Voigt / measured E' = (Voigt / frozen network {f[0]}) x (frozen / "
                   f"unilateral network {f[1]}) x (unilateral network / DEM {f[2]}) over the "
                   f"{dec[FACTORS[0]]['n']} piles where all exist; shares of log(Voigt / "
                   f"measured): non-affine relaxation of the bonded network {sh[0]} %, "
                   f"contact opening and sliding {sh[1]} %, the rest {sh[2]} %.")
    return out


def _captions(summary: dict, slice_dmax: float) -> dict:
    from .report.figures import CAPTIONS, PROFILE_FIGURES

    note = (f"Ensemble of {len(summary['seeds'])} piles: markers are the mean over the "
            f"piles of each slice ({slice_dmax:g} D_max, from the base; slices that at "
            f"least half the piles have; filled where interior in at least half of them), "
            f"the shaded band and the error bars +-1 standard deviation between piles; "
            f"fitted and predicted lines and legend values are the means (+- std) of the "
            f"piles' own. Per pile: ")
    return {name: note + CAPTIONS[name] for name in PROFILE_FIGURES}


def _markdown(summary: dict, rows, figs, captions, extra=()) -> str:
    from .report.page import markdown_figures, markdown_table

    piles = ", ".join(f"[seed {s}](seed_{s}/report/report.md)" for s in summary["seeds"])
    lines = ["# diskpile ensemble report", "", *_intro(summary), "",
             *markdown_table(_HEADER, [list(r) for r in rows], code=0), "",
             f"Each pile's report, with Figs. 1-8 and the errata: {piles}.", "", *extra,
             "## Figures", "", *markdown_figures(figs, captions)]
    return "\n".join(lines) + "\n"


def _html(summary: dict, rows, figs, captions, extra=()) -> str:
    import html

    from .report.page import html_document, html_figures, html_table

    piles = ", ".join(f"<a href='seed_{s}/report/report.html'>seed {s}</a>"
                      for s in summary["seeds"])
    return html_document("diskpile ensemble report", [
        *[f"<p>{html.escape(p)}</p>" for p in _intro(summary)],
        html_table(_HEADER, [list(r) for r in rows], code=0),
        f"<p>Each pile's report, with Figs. 1-8 and the errata: {piles}.</p>", *extra,
        "<h2>Figures</h2>", html_figures(figs, captions)])


#: how many times a task is submitted again after its worker process died
RETRIES = 2


def map_seeds(fn, tasks: dict, jobs: int = 1, progress=None) -> dict:
    """{key: fn(*args)} for ``tasks`` = {key: args}, in this process (``jobs`` 1) or in
    ``jobs`` spawned worker processes (``fn`` and its arguments picklable); ``progress``
    is called as ``progress(key, result)`` as each finishes. A failure cancels the rest
    and is raised. A worker process that dies (killed, out of memory) breaks the pool:
    the pool is rebuilt and the tasks it had not finished are submitted again, each at
    most :data:`RETRIES` more times (the protocol resumes a pile from its checkpoint)."""
    done = {}
    if jobs == 1 or len(tasks) == 1:
        for s, args in tasks.items():
            done[s] = fn(*args)
            if progress:
                progress(s, done[s])
        return done
    ctx = multiprocessing.get_context("spawn")
    tries = dict.fromkeys(tasks, 0)
    while len(done) < len(tasks):
        todo = {s: args for s, args in tasks.items() if s not in done}
        with cf.ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=ctx) as pool:
            futures = {pool.submit(fn, *args): s for s, args in todo.items()}
            try:
                for fut in cf.as_completed(futures):
                    s = futures[fut]
                    try:
                        done[s] = fut.result()
                    except cf.process.BrokenProcessPool:
                        continue
                    if progress:
                        progress(s, done[s])
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        for s in todo:
            if s not in done:
                tries[s] += 1
                if tries[s] > RETRIES:
                    raise DiskpileError(f"task {s}: its worker process died "
                                        f"{tries[s]} times")
    return done


def run_ensemble(cfg: RunConfig, out, seeds, jobs: int = 1, dt: float | None = None,
                 options: Options = Options(), quiet: bool = True, report: bool = True,
                 progress=None, lammps: dict | None = None, elastic: bool = False,
                 unload: bool | str = False) -> dict:
    """Run, analyse and summarise one pile per seed.

    Args:
        cfg: the run configuration (its seed is replaced by each of ``seeds``).
        out: ensemble folder; pile ``s`` runs in ``out/seed_<s>/``.
        seeds: the seeds (distinct integers, at least one).
        jobs: worker processes (1: in this process).
        dt: time step replacing ``integration.dt`` when given.
        options: analysis options.
        quiet: no progress bars (worker processes are always quiet).
        report: also write each pile's report into ``out/seed_<s>/report/``.
        progress: called as ``progress(seed, status)`` when a pile is done.
        lammps: run the piles on LAMMPS with these keyword arguments of
            :class:`diskpile.lammps.LammpsExperiment` (``np_``, ``command``); None: native.
        elastic: also measure every pile's tensor and point-force response (natively,
            :func:`diskpile.anisotropy.run_ensemble`, :func:`diskpile.pointload.
            run_ensemble`: ``out/elastic.json``, ``out/point_load.json``), reported in the
            sections "Anisotropy" and "Point force" (``progress(seed, what)`` as each
            pile's is done).
        unload: also run every pile's unloading-reloading cycles
            (:func:`diskpile.unload.run_ensemble`, the default factors: ``out/unload.json``,
            ``out/unload.png``), reported in the section "Unloading"; "ramp": each change
            of gravity a ramp (``out/unload_ramp.*``); True or "step": a step.

    Returns:
        The contents of ``out/results.json``: {key: {"mean", "std", "sem", "n"}, and
        "err_rms" where the piles carry errors} of every numeric key of the per-pile
        results over the elastic piles (:func:`elastic_piles`; :func:`summarise`), plus
        "pooled" (:func:`pooled`), "voigt_decomposition" (:func:`voigt_decomposition`),
        "seeds", "piles" ({seed: results}, all of them), "excluded" ({seed: why}),
        "status" ({seed: run status}), "config" (the resolved configuration as nested dicts, seed
        aside), "version" and "slices" (:func:`binned_rows`).
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("an ensemble needs at least one seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"the seeds must be distinct, got {seeds}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if dt is not None:
        cfg = dataclasses.replace(cfg, integration=dataclasses.replace(cfg.integration, dt=dt))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = {s: (dataclasses.replace(cfg, seed=s), seed_folder(out, s), options,
                 quiet if jobs == 1 or len(seeds) == 1 else True, report, lammps)
             for s in seeds}
    done: dict[int, tuple[str, dict]] = map_seeds(
        pile, tasks, jobs, None if progress is None else lambda s, r: progress(s, r[0]))
    from .report.figures import PROFILE_FIGURES, make_figures

    piles = [plain(done[s][1]) for s in seeds]
    kept, excluded = elastic_piles(dict(zip(seeds, piles)))
    rows = binned_rows(kept, options.slice_dmax)
    summary: dict = summarise(kept)         # then values of other kinds
    summary.update(pooled=pooled(kept), voigt_decomposition=voigt_decomposition(kept),
                   seeds=seeds,
                   piles={str(s): p for s, p in zip(seeds, piles)},
                   status={str(s): done[s][0] for s in seeds}, excluded=excluded,
                   config=cfg.to_dict(), version=__version__, slices=rows)
    figs = make_figures(None, mean_results(kept), rows, out / "figures", PROFILE_FIGURES)
    captions = _captions(summary, options.slice_dmax)
    md_extra: list[str]
    html_extra: list[str]
    md_extra, html_extra = [], []
    complete = all(done[s][0] == "complete" for s in seeds)
    if elastic and complete:
        from . import anisotropy, pointload
        from .report.elastic import load, sections

        def told(what):
            return None if progress is None else lambda s: progress(s, what)

        tensor = anisotropy.run_ensemble(out, seeds, jobs, options,
                                         progress=told("tensor measured"))
        point = pointload.run_ensemble(out, seeds, jobs, options,
                                       progress=told("point force measured"))
        summary["elastic"] = {"tensor_piles": tensor["n_piles"],
                              "point_load_piles": point["n_piles"],
                              "files": [anisotropy.FILE, pointload.FILE]}
        md_extra, html_extra = sections(*load(out), out)
    if unload and complete:
        from . import unload as unload_mod
        from .report.elastic import unload_section

        mode = "ramp" if unload == "ramp" else "step"
        name = unload_mod.folder_name(mode)
        sweep = unload_mod.run_ensemble(out, seeds, jobs, options, progress=None if progress
                                        is None else lambda s: progress(s, "cycles done"),
                                        mode=mode)
        summary["unload"] = {"piles": sweep["n_piles"], "file": f"{name}.json", "mode": mode,
                             "onset_dissipation": sweep["onset_dissipation"],
                             "incremental_breakdown": sweep["incremental_breakdown"]}
        for other in ("unload", "unload_ramp"):     # both modes' sweeps where they exist
            if (out / f"{other}.json").exists():
                md, frag = unload_section(json.loads((out / f"{other}.json").read_text()),
                                          out / f"{other}.png", out)
                md_extra, html_extra = md_extra + md, html_extra + frag
    atomic_write_text(out / "results.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "slices.csv", slices_csv(rows))
    atomic_write_text(out / "report.md", _markdown(summary, table(summary), figs, captions,
                                                   md_extra))
    atomic_write_text(out / "report.html", _html(summary, table(summary), figs, captions,
                                                 html_extra))
    return summary
