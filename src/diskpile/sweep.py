"""Parameter studies: an ensemble of piles at every point of a grid (or list) of
configuration overrides, on local worker processes or a Dask cluster.

``run_sweep(cfg, out, sets, seeds)`` runs pile ``s`` of point ``p`` in
``out/<p.name>/seed_<s>/run.h5`` (the protocol of ``diskpile run``: resumable, a finished
pile reused), analyses it (cached in ``seed_<s>/analysis/results.json`` while the run file,
the options and diskpile's version are those it was made from), and writes

* ``out/sweep.json``: {"keys" (the swept keys), "points": [{"overrides", "folder",
  "seeds", "status" {seed: run status}, "excluded" {seed: why}, "summary" (the ensemble
  statistics of :func:`diskpile.ensemble.summarise`: {key: {mean, std, sem, n, err_rms}})}],
  "config" (the base configuration), "version", "scheduler"};
* ``out/sweep.csv``: one row per point, the swept keys and, for every numeric results key
  k, ``k_mean``, ``k_sem``, ``k_n``.

Scheduling is the executor's: every (point, seed) pile is one task, submitted at once to
``workers`` spawned processes (default; :func:`diskpile.ensemble.map_seeds`) or to the
Dask scheduler at ``scheduler`` (``distributed.Client``); diskpile only submits and
collects. A worker that dies mid-pile loses only the steps since the pile's last
checkpoint: locally the pool is rebuilt and the piles that were running are submitted
again (at most :data:`diskpile.ensemble.RETRIES` times each); on Dask the scheduler
reschedules them (its ``allowed-failures``; each task also retried that often on an
error). A resumed pile ends bit for bit
as an undisturbed one, so the sweep's results are those of an undisturbed sweep.

Overrides are ``section.key`` of the TOML configuration with values parsed as TOML
(``0.1``, ``"eta"``, ``[0.0076, 0.008]``; a bare word is taken as a string); every point's
configuration is validated before anything runs (:class:`diskpile.config.ConfigError`
naming the key).

Room: a grid of configuration overrides, an ensemble per point, on local processes or
Dask. Imports ``analysis``, ``config``, ``ensemble``, ``report.figures``, ``results``,
``runfile``.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import itertools
import json
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from . import __version__
from .analysis import Options
from .config import ConfigError, RunConfig, override
from .ensemble import RETRIES, elastic_piles, map_seeds, pile, seed_folder, summarise
from .results import plain
from .runfile import atomic_write_text

__all__ = ["FILE_CSV", "FILE_JSON", "Point", "load", "parse_set", "plot", "points",
           "run_sweep", "table"]

FILE_JSON, FILE_CSV = "sweep.json", "sweep.csv"


@dataclass(frozen=True)
class Point:
    """One point of a sweep: the overrides {"section.key": value} of the base config."""

    overrides: dict[str, Any]

    @property
    def name(self) -> str:
        """The point's folder name, e.g. ``contact.mu=0.1,contact.kt=2540.0``."""
        return ",".join(f"{k}={_show(v)}" for k, v in self.overrides.items())


def _show(v) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ";".join(_show(x) for x in v) + "]"
    return repr(v) if isinstance(v, float) else str(v)


def _value(text: str, key: str):
    """A TOML value (a bare word that is not one is a string)."""
    text = text.strip()
    if not text:
        raise ConfigError(f"--set {key}: an empty value")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if any(c in text for c in "[]{}\"'="):
            raise ConfigError(f"--set {key}={text}: not a TOML value") from None
        return text


def _split(text: str) -> list[str]:
    """Split at the commas outside brackets."""
    parts, depth, cur = [], 0, ""
    for c in text:
        depth += c == "["
        depth -= c == "]"
        if c == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += c
    return parts + [cur]


def parse_set(text: str) -> tuple[str, list]:
    """``"section.key=V1,V2,..."`` -> ("section.key", [V1, V2, ...])."""
    key, eq, values = text.partition("=")
    key = key.strip()
    if not eq or key.count(".") != 1 or not all(key.split(".")):
        raise ConfigError(f"--set {text!r}: expected section.key=V1,V2,... "
                          "(e.g. contact.mu=0.1,0.8)")
    vals = [_value(v, key) for v in _split(values)]
    return key, vals


def points(base: RunConfig, sets: Sequence[tuple[str, list]], zip_: bool = False
           ) -> list[tuple[Point, RunConfig]]:
    """Every point of the grid of ``sets`` (or, with ``zip_``, of their lists taken
    together) with its validated configuration (ConfigError naming the key)."""
    keys = [k for k, _ in sets]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--set: a key swept twice in {keys}")
    lists = [v for _, v in sets]
    if zip_:
        if len({len(v) for v in lists}) > 1:
            raise ConfigError("--zip: the --set lists differ in length "
                              f"({', '.join(f'{k}: {len(v)}' for k, v in sets)})")
        combos = list(zip(*lists))
    else:
        combos = list(itertools.product(*lists))
    out = []
    for combo in combos:
        changes = dict(zip(keys, combo))
        try:
            cfg = override(base, changes)
        except KeyError as e:
            raise ConfigError(f"--set: unknown section [{e.args[0]}]") from None
        out.append((Point(changes), cfg))
    names = [p.name for p, _ in out]
    if len(set(names)) != len(names):
        raise ConfigError(f"--set: repeated points {names}")
    return out


def _distributed():
    """The dask.distributed module (ConfigError where it is not installed)."""
    try:
        import distributed
    except ImportError:
        raise ConfigError("--scheduler needs dask.distributed: pip install 'diskpile[dask]'"
                          ) from None
    return distributed


def _dask(fn: Callable, tasks: dict, address: str, done_cb) -> dict:
    """{key: fn(*args)} on the Dask cluster at ``address`` (distributed.Client)."""
    distributed = _distributed()
    Client, as_completed = distributed.Client, distributed.as_completed
    done: dict = {}
    with Client(address, timeout="30s") as client:
        futures = {client.submit(fn, *args, key=f"diskpile-pile-{'-'.join(map(str, k))}",
                                 pure=False, retries=RETRIES): k for k, args in tasks.items()}
        for fut in as_completed(futures):
            key = futures[fut]
            done[key] = fut.result()
            done_cb(key, done[key])
    return done


def _number(v) -> str:
    return "" if v is None else repr(float(v)) if isinstance(v, float) else str(v)


def table(doc: dict) -> str:
    """``sweep.csv`` of a ``sweep.json`` document: one row per point, the swept keys,
    ``piles`` (in the statistics) and ``k_mean``, ``k_sem``, ``k_n`` of every numeric
    results key."""
    keys = doc["keys"]
    stats: list[str] = []
    for p in doc["points"]:
        stats += [k for k in p["summary"] if k not in stats]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([*keys, "piles", *(f"{k}_{f}" for k in stats for f in ("mean", "sem", "n"))])
    for p in doc["points"]:
        s = p["summary"]
        row = [_show(p["overrides"][k]) for k in keys]
        row.append(str(len(p["seeds"]) - len(p["excluded"])))
        for k in stats:
            e = s.get(k, {})
            row += [_number(e.get("mean")), _number(e.get("sem")), _number(e.get("n"))]
        w.writerow(row)
    return buf.getvalue()


def run_sweep(cfg: RunConfig, out, sets: Sequence[tuple[str, list]], seeds: Sequence[int],
              *, zip_: bool = False, workers: int = 1, scheduler: str | None = None,
              dt: float | None = None, options: Options = Options(),
              progress: Callable[[tuple, str], None] | None = None) -> dict:
    """Run, analyse and summarise an ensemble at every point of a sweep.

    Args:
        cfg: the base configuration (its seed replaced by each of ``seeds``).
        out: the sweep's folder (created).
        sets: [(section.key, [values])] (:func:`parse_set`).
        seeds: the seeds of every point's ensemble (distinct).
        zip_: the points are the lists taken together, not their grid.
        workers: local worker processes (1: in this process); unused with ``scheduler``.
        scheduler: the address of a Dask scheduler (e.g. ``tcp://host:8786``) to run the
            piles on instead.
        dt: time step [s] replacing ``integration.dt`` of every point.
        options: analysis options.
        progress: called as ``progress((point name, seed), status)`` as each pile is done.

    Returns:
        The contents of ``out/sweep.json`` (the module's docstring).
    """
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds: distinct seeds needed, got {seeds}")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if dt is not None:
        cfg = override(cfg, {"integration.dt": dt})
    grid = points(cfg, sets, zip_)
    if scheduler is not None:
        _distributed()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = {(p.name, s): (dataclasses.replace(c, seed=s), seed_folder(out / p.name, s), options)
             for p, c in grid for s in seeds}

    def told(key, result):
        if progress is not None:
            progress(key, result[0])

    if scheduler is None:
        done = map_seeds(pile, tasks, workers, told)
    else:
        done = _dask(pile, tasks, scheduler, told)
    doc_points = []
    for p, _ in grid:
        piles = {s: plain(done[(p.name, s)][1]) for s in seeds}
        kept, excluded = elastic_piles(piles)
        doc_points.append({"overrides": p.overrides, "folder": p.name, "seeds": seeds,
                           "status": {str(s): done[(p.name, s)][0] for s in seeds},
                           "excluded": excluded, "summary": summarise(kept)})
    doc = {"keys": [k for k, _ in sets], "points": doc_points, "config": cfg.to_dict(),
           "version": __version__, "scheduler": scheduler or f"local, {workers} workers"}
    atomic_write_text(out / FILE_JSON, json.dumps(doc, indent=1) + "\n")
    atomic_write_text(out / FILE_CSV, table(doc))
    return doc


def load(folder) -> dict:
    """The ``sweep.json`` of a sweep folder (ConfigError naming the file when it is not
    one)."""
    path = Path(folder) / FILE_JSON
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"{path}: not a sweep's results ({e})") from None
    if not isinstance(doc, dict) or "points" not in doc or "keys" not in doc:
        raise ConfigError(f"{path}: not a sweep's results (no keys or points)")
    return doc


def plot(doc: dict, x: str, ys: Sequence[str], out_dir, name: str | None = None) -> list[Path]:
    """A figure of the results keys ``ys`` (mean +- sem over each point's piles) against
    the swept key ``x``, one line per combination of the other swept keys; written as
    ``out_dir/<name>.png`` and ``.pdf`` (default name ``sweep_<ys>_vs_<x>``).

    Raises ConfigError naming ``x`` or a key of ``ys`` that the sweep does not hold."""
    from matplotlib.figure import Figure

    from .report.figures import save

    if x not in doc["keys"]:
        raise ConfigError(f"--x {x}: not a swept key (swept: {', '.join(doc['keys'])})")
    held = set().union(*(p["summary"] for p in doc["points"]))
    for y in ys:
        if y not in held:
            raise ConfigError(f"--y {y}: not a numeric results key of this sweep")
    others = [k for k in doc["keys"] if k != x]
    series: dict[tuple, list] = {}
    for p in doc["points"]:
        series.setdefault(tuple(p["overrides"][k] for k in others), []).append(p)
    fig = Figure(figsize=(5.0 + 1.2 * (len(ys) > 1), 3.6), layout="constrained")
    ax = fig.add_subplot()
    for y in ys:
        for combo, pts in series.items():
            pts = sorted(pts, key=lambda p: p["overrides"][x])
            xs = [p["overrides"][x] for p in pts]
            m = [p["summary"].get(y, {}).get("mean", float("nan")) for p in pts]
            e = [p["summary"].get(y, {}).get("sem") or 0.0 for p in pts]
            label = y + "".join(f", {k} = {_show(v)}" for k, v in zip(others, combo))
            ax.errorbar(xs, m, yerr=e, marker="o", ms=4, capsize=3, label=label)
    ax.set_xlabel(x)
    ax.set_ylabel(ys[0] if len(ys) == 1 else "value")
    ax.legend(fontsize=7)
    return save(fig, Path(out_dir), name or f"sweep_{'+'.join(ys)}_vs_{x}")
