"""The precision of the elastic constants: the estimators on synthetic increments with a
known answer, and the jackknife errors of one pile against the scatter between piles.

    .venv/bin/python studies/precision.py [--draws 1000]
        [--ensembles results/convergence/width_25 ...] [--out results/precision] [--docs docs]

(a) Synthetic: on the geometry of a real pile (tests/data/pile_seed1_before.npz, seed 1 of
    the paper's ensemble), ``--draws`` draws of the continuum solution for known C22 and nu
    plus the noise measured on the paper's piles (:mod:`diskpile.measure.synthetic`), for a
    uniform modulus and one falling by 3 % per D_max of height. For every estimator of
    :mod:`diskpile.measure.elastic`: the mean relative bias with its standard error, the
    scatter between draws and the rms of the jackknife errors. The bias of the debiased
    primary moduli is also given with the compliance as a control variate (it removes the
    noise that is linear in the strain, which has zero mean).
(b) Real piles: for each ensemble in ``--ensembles`` (default: the four widths of
    studies/convergence.py that exist; the piles' run files, re-measured here with
    K = 2, 4, 8, 16, 32 jackknife columns), the rms of the piles' jackknife errors
    against the standard deviation between the piles, per key: with calibrated errors the
    ratio is 1 within its own uncertainty (1 / sqrt(2 (n - 1)) for n piles).

Writes ``OUT/precision.json`` and ``DOCS/precision_tables.md`` (included by
docs/precision.md), atomically.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from diskpile.analysis import Options, elastic_fields
from diskpile.runfile import atomic_write_text
from diskpile.measure import elastic, strain, synthetic
from diskpile.measure.tessellation import Tessellation

ROOT = Path(__file__).resolve().parent.parent

GEOMETRY = ROOT / "tests" / "data" / "pile_seed1_before.npz"
C22, NU = 1.0e4, 0.4
KEYS = ("compliance_22", "C22", "youngs_modulus", "poisson_ratio", "C22_fig4_slope",
        "youngs_modulus_fig4_slope", "C22_reverse_regression", "C22_displacement_profile",
        "youngs_modulus_slice_mean")
REAL_KEYS = ("youngs_modulus", "C22", "C12", "poisson_ratio", "strain_fluctuation_robust",
             "youngs_modulus_fig4_slope")
COLUMNS = (2, 4, 8, 16, 32)


def fields(pos, radius, width, d, tess, options=Options()):
    """The elastic.Fields of a pile geometry without increments, and its height h [m]."""
    h = float(np.sum(tess.top_length * (pos[:, 1] + radius)) / tess.top_length.sum())
    y = pos[:, 1]
    w = options.slice_dmax * d
    centre = (np.arange(int(y.max() // w) + 1) + 0.5) * w
    interior = (centre >= options.exclude_base_dmax * d) & \
        (centre <= h - options.exclude_top_dmax * d)
    inner = (y >= options.exclude_base_dmax * d) & (y <= h - options.exclude_top_dmax * d)
    zero = np.zeros(len(y))
    return elastic.Fields(y=y, stress=np.zeros((len(y), 2)), cell_area=tess.area, e22=zero,
                          mesh_area=tess.mesh_area, uy=zero, inner=inner, slice_width=w,
                          interior=interior, d_max=d), h


def synthetic_study(draws: int) -> dict:
    g = np.load(GEOMETRY)
    pos, radius, width, d = g["pos"], g["radius"], float(g["width"]), float(g["d_max"])
    tess = Tessellation.from_points(pos, width, top_gap=float(np.max(pos[:, 1] + radius)
                                                              - pos[:, 1].max()))
    f0, h = fields(pos, radius, width, d, tess)
    k = elastic.column_count(width / d)
    out = {}
    for case, grad in (("uniform", 0.0), ("graded (-3 % per D_max)", -0.03)):
        truth = synthetic.Truth(C22=C22, nu=NU, load=0.069 / d, h=h, gradient=grad / d,
                                y_ref=0.5 * h)

        def one(noise, seed):
            u, sig = synthetic.draw(pos, width, d, truth, noise, seed, f0.inner)
            e22 = strain.symmetric(strain.delaunay_gradient(tess, u))[:, 1, 1]
            f = dataclasses.replace(f0, stress=sig, e22=e22, uy=u[:, 1])
            full, loo = elastic.replicates(f, pos[:, 0], width, k)
            err = elastic.jackknife(loo, full)
            return full, elastic.debias(full, err), err

        target = one(synthetic.Noise(smooth=0.0, white=0.0, stress_noise=0.0), 0)[0]
        runs = [one(synthetic.Noise(), s) for s in range(1, draws + 1)]
        s0 = target["compliance_22"]
        cv = np.array([r[0]["compliance_22"] / s0 - 1 for r in runs])
        rows = {}
        for key in KEYS:
            raw = np.array([r[0][key] for r in runs]) / target[key] - 1
            deb = np.array([r[1][key] for r in runs]) / target[key] - 1
            err = np.array([r[2][key] for r in runs]) / target[key]
            row = {"target": target[key], "bias": raw.mean(),
                   "bias_sem": raw.std(ddof=1) / np.sqrt(draws),
                   "scatter": raw.std(ddof=1), "jackknife_rms": float(np.sqrt(np.mean(err**2)))}
            if key in elastic.PRIMARY_MODULI:
                row["bias_debiased"] = deb.mean()
                row["bias_debiased_sem"] = deb.std(ddof=1) / np.sqrt(draws)
                x = deb + cv
                row["bias_debiased_cv"] = x.mean()
                row["bias_debiased_cv_sem"] = x.std(ddof=1) / np.sqrt(draws)
            rows[key] = {a: float(b) for a, b in row.items()}
        out[case] = {"C22_at_mid_height": C22, "columns": k, "draws": draws, "rows": rows,
                     "strain_fluctuation_robust": float(np.mean(
                         [r[0]["strain_fluctuation_robust"] for r in runs]))}
    return out


def real_study(folder: Path, options=Options()) -> dict:
    per_k: dict[int, list[tuple[dict, dict]]] = {k: [] for k in COLUMNS}
    seeds = []
    # the piles the ensemble left out (response not elastic), from its results.json
    excluded = json.loads((folder / "results.json").read_text()).get("excluded", {}) \
        if (folder / "results.json").exists() else {}
    for path in sorted(folder.glob("seed_*/run.h5"), key=lambda p: int(p.parent.name[5:])):
        seed = int(path.parent.name[5:])
        if str(seed) in excluded:
            continue
        f, before = elastic_fields(path, options)
        seeds.append(seed)
        for k in COLUMNS:
            full, loo = elastic.replicates(f, before.pos[:, 0], before.width, k)
            err = elastic.jackknife(loo, full)
            per_k[k].append((elastic.debias(full, err), err))
    n = len(seeds)
    table = {}
    for key in REAL_KEYS:
        row = {}
        for k in COLUMNS:
            vals = np.array([v[key] for v, _ in per_k[k]])
            errs = np.array([e[key] for _, e in per_k[k]])
            row[k] = {"mean": float(vals.mean()), "std": float(vals.std(ddof=1)),
                      "err_rms": float(np.sqrt(np.mean(errs**2))),
                      "ratio": float(np.sqrt(np.mean(errs**2)) / vals.std(ddof=1))}
        table[key] = row
    return {"piles": n, "seeds": seeds, "ratio_uncertainty": float(1 / np.sqrt(2 * (n - 1))),
            "keys": table}


def markdown(result: dict, command: str) -> str:
    lines = ["<!-- written by studies/precision.py: do not edit by hand -->", "",
             f"Command: `{command}`, {result['date']}, {result['wall_s']:.0f} s.", ""]
    for case, s in result["synthetic"].items():
        lines += [f"**Synthetic, {case}** ({s['draws']} draws, {s['columns']} jackknife "
                  f"columns; mean per-disk strain fluctuation of the draws "
                  f"{s['strain_fluctuation_robust']:.2f}). Bias relative to the noise-free "
                  f"value of each estimator (its target), +- its standard error:", "",
                  "| estimator | target | bias | bias, debiased | debiased, control variate "
                  "| scatter | rms jackknife error |", "|---|---|---|---|---|---|---|"]
        for key, r in s["rows"].items():
            deb = (f"{100 * r['bias_debiased']:+.2f} +- {100 * r['bias_debiased_sem']:.2f} %"
                   if "bias_debiased" in r else "-")
            cv = (f"{100 * r['bias_debiased_cv']:+.2f} +- {100 * r['bias_debiased_cv_sem']:.2f} %"
                  if "bias_debiased_cv" in r else "-")
            lines.append(f"| `{key}` | {r['target']:.4g} | {100 * r['bias']:+.2f} +- "
                         f"{100 * r['bias_sem']:.2f} % | {deb} | {cv} | "
                         f"{100 * r['scatter']:.1f} % | {100 * r['jackknife_rms']:.1f} % |")
        lines.append("")
    for name, real in result.get("real", {}).items():
        lines += [f"**Real piles** ({real['piles']} elastic piles of `{name}`): rms of the "
                  f"piles' jackknife errors / standard deviation between the piles, for K "
                  f"jackknife columns (1 within +-{real['ratio_uncertainty']:.2f} for "
                  f"calibrated errors):", "",
                  "| key | mean | std between piles | " + " | ".join(
                      f"K = {k}" for k in COLUMNS) + " |",
                  "|---|---|---|" + "---|" * len(COLUMNS)]
        for key, row in real["keys"].items():
            ref = row[COLUMNS[1]]
            lines.append(f"| `{key}` | {ref['mean']:.4g} | {ref['std']:.3g} | " + " | ".join(
                f"{row[k]['ratio']:.2f}" for k in COLUMNS) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=1000)
    ap.add_argument("--ensembles", nargs="+", default=[
        str(ROOT / "results" / "convergence" / f"width_{w}") for w in (25, 50, 100, 200)])
    ap.add_argument("--out", default=str(ROOT / "results" / "precision"))
    ap.add_argument("--docs", default=str(ROOT / "docs"))
    args = ap.parse_args(argv)
    if args.draws < 2:
        ap.error(f"--draws must be >= 2, got {args.draws}")
    t0 = time.perf_counter()
    result = {"date": datetime.date.today().isoformat(), "synthetic": synthetic_study(args.draws),
              "real": {}}
    for name in args.ensembles:
        ens = Path(name)
        if any(ens.glob("seed_*/run.h5")):
            result["real"][os.path.relpath(ens, ROOT)] = real_study(ens)
        else:
            print(f"{ens}: no piles; left out", file=sys.stderr)
    result["wall_s"] = time.perf_counter() - t0
    command = "python studies/precision.py " + " ".join(argv if argv is not None else sys.argv[1:])
    out, docs = Path(args.out), Path(args.docs)
    out.mkdir(parents=True, exist_ok=True)
    docs.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "precision.json", json.dumps(result, indent=2, default=str) + "\n")
    atomic_write_text(docs / "precision_tables.md", markdown(result, command.strip()))
    print(f"wrote {out / 'precision.json'} and {docs / 'precision_tables.md'} "
          f"({result['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
