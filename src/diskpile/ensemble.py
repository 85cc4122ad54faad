"""An ensemble of piles: the paper's protocol for several seeds, with mean +- std.

``run_ensemble(cfg, out, seeds)`` runs one pile per seed into ``out/seed_<s>/run.h5``
(resumable and reused like a single ``diskpile run``), analyses each, writes each pile's
report into ``out/seed_<s>/report/`` and the ensemble's ``out/results.json`` and
``out/report.md``. Piles run in ``jobs`` worker processes ("spawn" context; ``jobs=1``
runs them in this process).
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
from . import config as config_mod
from .analysis import Options, analyse
from .config import RunConfig
from .io import atomic_write_text

__all__ = ["MAIN_KEYS", "paper_value", "run_ensemble", "seed_folder", "summarise"]

#: the quantities of the ensemble's report table, in order
MAIN_KEYS = ("area_fraction", "contacts_per_disk", "slope_dsigma11", "slope_dsigma22",
             "slope_dE22", "slope_dE22_paper_formula", "poisson_ratio", "C22", "C12",
             "youngs_modulus", "strain_fluctuation", "youngs_modulus_voigt",
             "youngs_modulus_voigt_paper_formula", "youngs_modulus_frozen_network",
             "poisson_ratio_frozen_network")

_PAPER_FORMULA = "_paper_formula"


def paper_value(key: str) -> float | None:
    """The paper's number for a results key (:data:`diskpile.report.report.PAPER`; a
    ``*_paper_formula`` key gets its base key's number, which the paper computed with its
    own formula), or None where the paper gives none."""
    from .report.report import PAPER

    if key in PAPER:
        return PAPER[key]
    if key.endswith(_PAPER_FORMULA):
        return PAPER.get(key[: -len(_PAPER_FORMULA)])
    return None


def seed_folder(out, seed: int) -> Path:
    """The run folder of one seed's pile."""
    return Path(out) / f"seed_{seed}"


def _pile(cfg: RunConfig, folder: Path, options: Options, quiet: bool,
          report: bool, lammps: dict | None = None) -> tuple[str, dict]:
    """Run (or reuse) one pile, analyse it, write its report; returns (status, results).
    ``lammps``: keyword arguments of :class:`diskpile.lammps.LammpsExperiment` to run it on
    LAMMPS, None for the native engine."""
    if lammps is None:
        from .protocol import Experiment

        outcome = Experiment(cfg, folder, quiet=quiet).run()
    else:
        from .lammps import LammpsExperiment

        outcome = LammpsExperiment(cfg, folder, quiet=quiet, **lammps).run()
    results, _ = analyse(outcome.run, options)
    if report:
        rep = folder / "report"
        html = rep / "report.html"
        if not html.exists() or html.stat().st_mtime < outcome.path.stat().st_mtime:
            from .report.report import write_report

            write_report(outcome.path, rep, options)
    return outcome.run.status, results


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(
        v, (bool, np.bool_))


def _plain(v):
    """A JSON-ready copy (NumPy scalars and arrays to Python)."""
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (np.bool_,)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    return v


def summarise(piles: list[dict]) -> dict[str, dict]:
    """{key: {"mean", "std" (ddof=1; 0 for one pile), "n"}} of every numeric top-level key
    of the per-pile results (n counts the finite values)."""
    keys = [k for k, v in piles[0].items() if _is_number(v)]
    out = {}
    for k in keys:
        vals = np.array([float(p[k]) for p in piles if _is_number(p.get(k))], float)
        vals = vals[np.isfinite(vals)]
        n = len(vals)
        mean = float(vals.mean()) if n else float("nan")
        std = float(vals.std(ddof=1)) if n > 1 else (0.0 if n == 1 else float("nan"))
        out[k] = {"mean": mean, "std": std, "n": n}
    return out


def _fmt(v) -> str:
    if v is None:
        return "-"
    return "nan" if not math.isfinite(v) else f"{v:.4g}"


def table(stats: dict) -> list[tuple[str, str, str]]:
    """(quantity, paper, "mean +- std (n)") of each of :data:`MAIN_KEYS`."""
    rows = []
    for k in MAIN_KEYS:
        s = stats.get(k)
        ours = "-" if s is None else f"{_fmt(s['mean'])} +- {_fmt(s['std'])} ({s['n']})"
        rows.append((k, _fmt(paper_value(k)), ours))
    return rows


def _markdown(summary: dict, rows) -> str:
    seeds = ", ".join(str(s) for s in summary["seeds"])
    lines = ["# diskpile ensemble report", "",
             f"{len(summary['seeds'])} piles (seeds {seeds}); diskpile {summary['version']}. "
             f"Mean +- sample standard deviation (ddof=1) over the piles, n = number of "
             f"piles with a finite value. Units as in each pile's report "
             f"(`seed_<s>/report/report.md`).", "",
             "| quantity | paper | mean +- std (n) |", "|---|---|---|"]
    lines += [f"| `{q}` | {p} | {m} |" for q, p, m in rows]
    bad = [s for s, st in summary["status"].items() if st != "complete"]
    if bad:
        lines += ["", f"Piles not complete at rest: seeds {', '.join(bad)}."]
    return "\n".join(lines) + "\n"


def run_ensemble(cfg: RunConfig, out, seeds, jobs: int = 1, dt: float | None = None,
                 options: Options = Options(), quiet: bool = True, report: bool = True,
                 progress=None, lammps: dict | None = None) -> dict:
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

    Returns:
        The contents of ``out/results.json``: {key: {"mean", "std", "n"}} of every numeric
        key of the per-pile results, plus "seeds", "piles" ({seed: results}), "status"
        ({seed: run status}), "config" (the resolved TOML, seed aside) and "version".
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
    tasks = {s: (dataclasses.replace(cfg, seed=s), seed_folder(out, s)) for s in seeds}
    done: dict[int, tuple[str, dict]] = {}
    if jobs == 1 or len(seeds) == 1:
        for s, (c, folder) in tasks.items():
            done[s] = _pile(c, folder, options, quiet, report, lammps)
            if progress:
                progress(s, done[s][0])
    else:
        ctx = multiprocessing.get_context("spawn")
        with cf.ProcessPoolExecutor(max_workers=min(jobs, len(seeds)), mp_context=ctx) as pool:
            futures = {pool.submit(_pile, c, folder, options, True, report, lammps): s
                       for s, (c, folder) in tasks.items()}
            try:
                for fut in cf.as_completed(futures):
                    s = futures[fut]
                    done[s] = fut.result()
                    if progress:
                        progress(s, done[s][0])
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    piles = [_plain(done[s][1]) for s in seeds]
    summary = summarise(piles)
    summary.update(seeds=seeds, piles={str(s): p for s, p in zip(seeds, piles)},
                   status={str(s): done[s][0] for s in seeds},
                   config=config_mod.dumps(cfg), version=__version__)
    atomic_write_text(out / "results.json", json.dumps(summary, indent=2) + "\n")
    atomic_write_text(out / "report.md", _markdown(summary, table(summary)))
    return summary
