"""Unloading beyond elasticity: the paper's piles cycled by steps and by ramps, the
incremental quasi-static path against the DEM, and the onset predicted from the rest state.

    .venv/bin/python studies/unload.py [--ensemble results/ensemble]
        [--large results/convergence/width_25] [--jobs 2] [--docs docs]

(a) ``--ensemble`` (the 8 piles of ``make reproduce-ensemble``): every pile's cycles at
    the default factors (0.99 ... 0.5), each change of gravity a step (the paper's) and,
    separately, a ramp of ``[perturb] ramp_time`` (0.05 s), with the incremental
    quasi-static path of each rest state (:func:`diskpile.unload.run_ensemble`, into
    ``seed_<s>/unload/`` and ``seed_<s>/unload_ramp/``; finished runs are reused).
(b) ``--large`` (the 64 piles of ``make study-convergence``'s first width, where they
    exist): the step cycles (each pile's ``unload/unload.json`` reused where it belongs to
    its run file) and the incremental path's breakdown (followed down to 50 %, no
    reloads), and the onset of dissipation regressed on each rest-state predictor
    (:func:`diskpile.unload.predict`), the breakdown among them.

Writes ``OUT/unload_study.json`` (OUT: the ensemble folder's parent; ``--parts`` updates
the parts it runs) and the figures
``DOCS/figures/unload_25.png`` (steps), ``unload_ramp_25.png`` (ramps),
``unload_contacts_25.png`` (the first pile's map at 10 %) and
``unload_onset_prediction.png`` (onset against breakdown, the large ensemble), each
atomically; prints the tables of docs/unloading.md.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from diskpile import unload
from diskpile.runfile import atomic_write_bytes, atomic_write_text, load_run

ROOT = Path(__file__).resolve().parent.parent


def complete_seeds(folder: Path) -> list[int]:
    """The seeds of ``folder/seed_<s>/run.h5`` whose protocol is complete."""
    seeds = []
    for p in sorted(folder.glob("seed_*/run.h5"), key=lambda p: int(p.parent.name[5:])):
        if load_run(p).status == "complete":
            seeds.append(int(p.parent.name[5:]))
    return seeds


def paired(piles: dict, a: str, b: str) -> dict:
    """mean +- sem over the piles of (a - b) where both are finite, and n."""
    d = np.array([p[a] - p[b] for p in piles.values() if p.get(a) is not None
                  and p.get(b) is not None and np.isfinite(p[a] - p[b])], float)
    if len(d) < 2:
        return {"n": len(d)}
    return {"mean": float(d.mean()), "sem": float(d.std(ddof=1) / math.sqrt(len(d))),
            "n": len(d)}


def with_breakdown(piles: dict) -> dict:
    """Each pile's sweep with its path's breakdown as a top-level key."""
    return {s: p | {"breakdown": p["incremental"]["breakdown"]} for s, p in piles.items()}


def _breakdown(run_path: Path) -> float | None:
    """The unloading at which the incremental path of the run's rest state meets its
    first mechanism (None: not down to 50 %)."""
    from diskpile import analysis
    from diskpile.theory import incremental

    cfg, before, _ = analysis.frames(run_path)
    law = cfg.contact_law()
    path, st = incremental.start(before, law)
    try:
        incremental.advance(path, st, 0.5 * before.gravity, law,
                            step=unload.INCREMENTAL_STEP)
    except incremental.Breakdown as e:
        return 1.0 - e.gravity / before.gravity
    return None


def large_piles(folder: Path, seeds: list[int], jobs: int) -> dict:
    """Each pile's step sweep at the default factors (its ``unload/unload.json`` where it
    belongs to this run file, by its SHA-256; else :func:`diskpile.unload.sweep`) with the
    incremental path's breakdown, computed here down to 50 % without the reloads."""
    from diskpile.ensemble import map_seeds, seed_folder
    from diskpile.runfile import file_sha256

    piles = {}
    for s in seeds:
        run, done = seed_folder(folder, s) / "run.h5", seed_folder(folder, s) / "unload"
        cached = done / unload.FILE
        sweep = json.loads(cached.read_text()) if cached.exists() else None
        if sweep is None or sweep["sources"]["run"] != file_sha256(run) or [
                st["factor"] for st in sweep["steps"]] != list(unload.DEFAULT_FACTORS):
            sweep = unload.sweep(run, done, unload.DEFAULT_FACTORS, quiet=True)
        piles[s] = sweep
    broke = map_seeds(_breakdown, {s: (seed_folder(folder, s) / "run.h5",) for s in seeds},
                      jobs)
    for s, b in broke.items():
        piles[s] = piles[s] | {"breakdown": b, "predictors": piles[s]["predictors"]
                               | {"incremental_breakdown": math.nan if b is None else b},
                               "incremental": {"breakdown": b}}
    return piles


def table(summary: dict) -> str:
    """The per-factor table of docs/unloading.md (medians +- their errors)."""
    def med(st, key, shift=0.0):
        d = st[key]
        if not np.isfinite(d["median"]):
            return "-"
        err = d["median_sem"]
        return f"{d['median'] - shift:.3g}" + ("" if err is None else f" +- {err:.2g}")

    base = 0.0 if summary["mode"] == "ramp" else 1.0
    lines = ["| unloading | E'_secant / E'_network | E'_incremental / E'_DEM | strain_inc / "
             "strain_DEM | dissipation (irreversible) | dissipation (incremental) | "
             "residual fraction | opened DEM / incremental |", "|" + "---|" * 8]
    for st in summary["steps"]:
        lines.append(
            f"| {100 * st['unloading']:.3g} % | {med(st, 'ratio_secant_to_frozen_network')} "
            f"| {med(st, 'ratio_secant_incremental_to_dem')} "
            f"| {med(st, 'ratio_load_strain_incremental_to_dem')} "
            f"| {med(st, 'dissipated_energy_over_elastic', base)} "
            f"| {med(st, 'dissipated_energy_over_elastic_incremental')} "
            f"| {med(st, 'residual_fraction')} "
            f"| {st['opened']['mean']:.3g} / {st['opened_incremental']['mean']:.3g} |")
    return "\n".join(lines)


def scatter(piles: dict, path: Path) -> None:
    """Onset of dissipation against the incremental path's breakdown, one point per pile
    (piles that never reach an onset at the axis' top)."""
    from matplotlib.figure import Figure

    from diskpile.report.figures import save

    fig = Figure(figsize=(4.4, 4.0), layout="constrained")
    ax = fig.subplots()
    b = np.array([np.nan if p["breakdown"] is None else p["breakdown"] for p in piles.values()])
    o = np.array([np.nan if p["onset_dissipation"] is None else p["onset_dissipation"]
                  for p in piles.values()])
    top = 0.55
    ax.plot(100 * b[np.isfinite(o)], 100 * o[np.isfinite(o)], "ko", ms=4,
            label="piles with an onset")
    ax.plot(100 * b[~np.isfinite(o)], np.full((~np.isfinite(o)).sum(), 100 * top), "v",
            color="C3", ms=4, label="no onset up to 50 %")
    lim = [0, 100 * top]
    ax.plot(lim, lim, color="0.6", lw=0.8, label="onset = breakdown")
    ax.set_xlabel("incremental path's breakdown [% unloading]")
    ax.set_ylabel("DEM onset of dissipation [% unloading]")
    ax.legend(fontsize=7, frameon=False)
    save(fig, path.parent, path.stem)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensemble", default=str(ROOT / "results" / "ensemble"))
    ap.add_argument("--large", default=str(ROOT / "results" / "convergence" / "width_25"))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--docs", default=str(ROOT / "docs"))
    ap.add_argument("--parts", default="ensemble,large",
                    help="which parts to run: ensemble, large or both (comma-separated)")
    args = ap.parse_args(argv)
    parts = set(args.parts.split(","))
    ens, large, figs = Path(args.ensemble), Path(args.large), Path(args.docs) / "figures"
    study = ens.parent / "unload_study.json"
    out = json.loads(study.read_text()) if study.exists() else {}
    out["date"] = time.strftime("%Y-%m-%d")
    seeds = complete_seeds(ens) if "ensemble" in parts else []
    for mode in ("step", "ramp") if seeds else ():
        t = time.time()
        s = unload.run_ensemble(ens, seeds, args.jobs, mode=mode)
        name = unload.folder_name(mode)
        piles = with_breakdown(s["piles"])
        out[f"ensemble_{mode}"] = {
            "piles": len(seeds), "seconds": time.time() - t,
            "onset_dissipation": s["onset_dissipation"],
            "incremental_breakdown": s["incremental_breakdown"],
            "onset_minus_breakdown": paired(piles, "onset_dissipation", "breakdown"),
            "prediction": s["prediction"]}
        for ext in ("png", "pdf"):
            atomic_write_bytes(figs / f"{name}_25.{ext}", (ens / f"{name}.{ext}").read_bytes())
        print(f"## {len(seeds)} piles, {mode}s ({time.time() - t:.0f} s)\n\n{table(s)}\n")
        print(json.dumps(out[f"ensemble_{mode}"], indent=1))
    for ext in ("png", "pdf") if seeds else ():
        atomic_write_bytes(figs / f"unload_contacts_25.{ext}",
                           (ens / f"unload_contacts.{ext}").read_bytes())
    lseeds = complete_seeds(large) if large.exists() and "large" in parts else []
    if lseeds:
        t = time.time()
        piles = large_piles(large, lseeds, args.jobs)
        vals = list(piles.values())
        out["large_step"] = {
            "piles": len(lseeds), "seconds": time.time() - t,
            "onset_dissipation": unload.summarise(vals)["onset_dissipation"],
            "incremental_breakdown": unload.summarise(vals)["incremental_breakdown"],
            "onset_minus_breakdown": paired(piles, "onset_dissipation", "breakdown"),
            "prediction": unload.predict(vals)}
        scatter(piles, figs / "unload_onset_prediction.png")
        print(f"## {len(lseeds)} piles, steps ({time.time() - t:.0f} s)")
        print(json.dumps(out["large_step"], indent=1))
    atomic_write_text(study, json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
