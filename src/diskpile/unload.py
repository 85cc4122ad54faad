"""Beyond elasticity: unloading-reloading cycles of growing amplitude from one rest state.

For each gravity factor f of a strictly decreasing list in (0, 1), two resumable runs
from the run's "before" state (``OUT/f_<f>/unload/run.h5``: gravity times f, relaxed to
rest, stored as "after"; with ``cycle``, ``OUT/f_<f>/reload/run.h5``: from that state,
gravity times 1 / f, back to g, relaxed, stored as "after" beside "before" and
"unloaded"), step or ramp as ``[perturb] mode`` says. Each cycle starts from the same
rest state, so its amplitude 1 - f is the one variable. Measured per factor:

* ``secant_modulus``: E' of the unloading increment, the estimators of
  :mod:`diskpile.measure.elastic` (ratio of height slopes, debiased), and
  ``secant_modulus_frozen_network``: the same estimators on the frozen network's response
  to the same dg (the purely elastic prediction, linear in dg), and
  ``secant_modulus_unilateral``: on the unilateral network's (contacts that go into
  tension open, those over their Coulomb cap slide, :func:`diskpile.theory.frozen.
  solve_unilateral`: a prediction of the unloading curve from the rest state alone; NaN
  where that solve meets a mechanism);
* ``residual_fraction``: the mass-weighted mean vertical displacement left after the
  reload, sum m u_y, over that of the unloading (the displacement conjugate to the
  gravity load: the pile's residual strain weighted as the load weighs it), the measure
  of irreversibility the ``onset`` uses; beside it ``residual_median_fraction``, the
  median over the disks of |u| left over the median |u| of the unloading (a per-disk
  view; the rest criterion's residual motion sets its floor),
  ``residual_displacement`` = ||u after the reload|| / ||u unloaded||, and
  ``elastic_strain``, ``residual_strain``: the slopes of u_y against y over the interior
  disks (the mean vertical strains of the unloading and of what the reload leaves);
* ``opened``, ``closed``, ``sliding``: contacts opened and closed by the unloading and at
  the Coulomb limit after it (:func:`diskpile.analysis.contact_changes`), and after the
  reload ``opened_after_reload``, ``closed_after_reload``;
* ``dissipated_energy`` [J]: over the cycle, from the stored states alone: at a change of
  g the mechanical energy (elastic + m g y + kinetic) jumps by sum m y dg with no
  dissipation; in a relaxation at fixed g what it loses is dissipated; so
  D = [E(before, f g) - E(unloaded, f g)] + [E(unloaded, g) - E(reloaded, g)].
  A step change of the load dissipates, even in a linear elastic pile, the elastic energy
  of its increment (the pile overshoots and the dashpots take it), so a reversible step
  cycle dissipates |dg sum m u_y| (twice 1/2 |dg sum m u_y|);
  ``dissipated_energy_over_elastic`` = D / |dg sum m u_y| is then 1, and its excess over
  1 is the irreversible part (for a slow ramp, ``[perturb] mode = "ramp"``, the
  reversible part tends to zero instead).

The rest state's own ``predictors`` of the onset: ``mobilised_fraction``, the share of
the force-carrying contacts whose friction is mobilised beyond 0.8 (|ft| >= 0.8 mu fn;
base contacts with mu_base), and ``weak_fraction``, the share carrying less than 0.1 of
the mean normal force; an ensemble regresses the onsets on them (:func:`predict`).

The ``onset`` is the unloading fraction 1 - f at which ``residual_fraction`` first
exceeds ``threshold`` (default 0.05), interpolated linearly between the factors; None
where it never does (or NaN without ``cycle``). The residual of a small cycle is floored by
the rest criterion's own residual motion, which does not shrink with the load, so at small
amplitudes the fraction is noise of a few per cent: ``onset_dissipation``, where the
dissipation ratio's excess over 1 first exceeds ``dissipation_threshold`` (default 0.1),
is the robust one (docs/unloading.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import __version__, analysis, config
from .analysis import Options, contact_changes
from .engine import diagnostics
from .errors import DiskpileError
from .frame import Frame
from .io import Run, atomic_write_text, file_sha256, load_run
from .measure import elastic, strain, stress
from .theory import frozen

__all__ = ["DEFAULT_FACTORS", "FILE", "STEP_KEYS", "UnloadError", "check_factors", "figure",
           "measure", "onset", "predict", "run_ensemble", "summarise", "sweep"]

#: the file :func:`sweep` writes
FILE = "unload.json"


class UnloadError(DiskpileError, ValueError):
    """Bad unloading factors or run (one line)."""


def check_factors(factors) -> tuple[float, ...]:
    """The factors as a tuple, checked: finite, in (0, 1), strictly decreasing."""
    try:
        fs = tuple(float(f) for f in factors)
    except (TypeError, ValueError):
        raise UnloadError(f"factors: expected numbers, got {factors!r}") from None
    if not fs:
        raise UnloadError("factors: at least one is needed")
    for f in fs:
        if not (0.0 < f < 1.0):
            raise UnloadError(f"factor {f!r}: an unloading factor must lie in (0, 1)")
    if any(b >= a for a, b in zip(fs, fs[1:])):
        raise UnloadError(f"factors {list(fs)}: must be strictly decreasing (the unloading "
                          "grows)")
    return fs


def sweep(run_path, out, factors, *, cycle: bool = True, options: Options = Options(),
          threshold: float = 0.05, dissipation_threshold: float = 0.1,
          quiet: bool = False) -> dict:
    """Run (or reuse) the cycles of ``factors`` from the "before" state of ``run_path``
    into ``out`` and write ``out/unload.json`` (:func:`measure`) and the figure
    ``out/unload.png`` (:func:`figure`); returns its contents."""
    from .protocol import case_start, run_case

    fs = check_factors(factors)
    src, _ = case_start(run_path)
    cfg = config.loads(src.config)
    before = src.stages["before"]
    g = float(before.attrs["gravity"])

    def gravity_change(g0, factor):     # from g0, gravity times factor
        return config.override(cfg, {"gravity.g": g0, "perturb.case": "gravity",
                                     "perturb.factor": factor})

    runs = []
    for f in fs:
        folder = Path(out) / f"f_{f:.6g}"
        carry = {"before": (before.state, before.attrs)}
        unloaded = run_case(gravity_change(g, f), folder / "unload", before.state, carry,
                            quiet)
        reloaded = None
        if cycle and unloaded.run.status == "complete":
            st = unloaded.run.stages["after"]
            reloaded = run_case(gravity_change(f * g, 1.0 / f), folder / "reload", st.state,
                                carry | {"unloaded": (st.state, st.attrs)}, quiet)
        runs.append((f, unloaded.path, None if reloaded is None else reloaded.path))
    result = measure(run_path, runs, options, threshold, dissipation_threshold)
    Path(out).mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(out) / FILE, json.dumps(result, indent=2) + "\n")
    figure(result, Path(out))
    return result


def _frame(run: Run, stage: str) -> Frame:
    st = run.stages[stage]
    return Frame.from_state(st.state, float(st.attrs["gravity"]))


def _energy(run: Run, stage: str, law, g: float) -> float:
    """Mechanical energy (elastic + m g y + kinetic) [J] of a stored state under g."""
    d = diagnostics(run.stages[stage].state, law, g)
    return d.kinetic + d.elastic + d.potential


def _mean_strain(before: Frame, after: Frame, inner: np.ndarray) -> float:
    """The slope of u_y against y over the interior disks [-]: the mean vertical strain."""
    u = after.pos[inner, 1] - before.pos[inner, 1]
    return float(np.polyfit(before.pos[inner, 1], u, 1)[0])


def _secant(before: Frame, after: Frame, geo) -> float:
    """E' of one increment by the primary estimator (debiased, jackknife columns)."""
    u = after.pos - before.pos
    dsig = stress.increment(before, after, geo.tess.area)
    e22 = strain.symmetric(strain.delaunay_gradient(geo.tess, u))[:, 1, 1]
    est, _ = elastic.with_errors(analysis.fields(before, u, dsig, e22, geo), before.pos[:, 0],
                                 before.width, geo.columns)
    return float(est["youngs_modulus"])


def measure(run_path, runs: list, options: Options = Options(), threshold: float = 0.05,
            dissipation_threshold: float = 0.1) -> dict:
    """The sweep's numbers from its runs ([(factor, unload run file, reload run file or
    None)], :func:`sweep`); the contents of ``unload.json``: ``steps`` (one dict per
    factor, the keys of the module docstring), ``onset`` and ``threshold``,
    ``onset_dissipation`` and ``dissipation_threshold``, ``predictors``, ``gravity``,
    ``units`` and ``sources``."""
    cfg, before, _ = analysis.frames(run_path)
    law = cfg.contact_law()
    geo = analysis.geometry(before, cfg, options)
    g = before.gravity
    steps = []
    for f, unload_path, reload_path in runs:
        un = load_run(unload_path)
        row = {"factor": f, "unloading": 1.0 - f, "status": un.status}
        if un.status != "complete":
            steps.append(row)
            continue
        after = _frame(un, "after")
        dg = after.gravity - g
        row |= {"secant_modulus": _secant(before, after, geo)}
        for key, solve in (
                ("frozen_network", lambda: frozen.solve(before, dg, law)),
                ("unilateral", lambda: frozen.solve_unilateral(
                    before, dg, law, max_residual=analysis.UNILATERAL_RESIDUAL))):
            try:
                row[f"secant_modulus_{key}"] = _secant(
                    before, frozen.frozen_after_frame(before, solve()), geo)
            except frozen.FrozenError as e:
                row[f"secant_modulus_{key}"] = math.nan
                row[f"{key}_error"] = str(e)
        ch = contact_changes(before, after, law.mu, law.mu_base)
        e_el = _mean_strain(before, after, geo.inner)
        row |= {"elastic_strain": e_el, "opened": ch["opened"], "closed": ch["closed"],
                "sliding": ch["sliding_after"], "contacts_before": ch["contacts_before"]}
        u_el = after.pos - before.pos
        if reload_path is not None:
            re = load_run(reload_path)
            row["reload_status"] = re.status
            if re.status == "complete":
                back = _frame(re, "after")
                u_res = back.pos - before.pos
                e_res = _mean_strain(before, back, geo.inner)
                ch2 = contact_changes(before, back, law.mu, law.mu_base)
                d_unload = _energy(re, "before", law, f * g) - _energy(re, "unloaded", law,
                                                                        f * g)
                d_reload = _energy(re, "unloaded", law, g) - _energy(re, "after", law, g)
                m_uy = float(np.sum(before.mass * u_el[:, 1]))
                size = np.hypot(*u_el.T)
                row |= {"residual_strain": e_res,
                        "residual_fraction": float(np.sum(before.mass * u_res[:, 1]) / m_uy),
                        "residual_median_fraction": float(np.median(np.hypot(*u_res.T))
                                                          / np.median(size)),
                        "residual_displacement": float(np.linalg.norm(u_res)
                                                       / np.linalg.norm(u_el)),
                        "opened_after_reload": ch2["opened"],
                        "closed_after_reload": ch2["closed"],
                        "dissipated_energy": d_unload + d_reload,
                        "dissipated_energy_over_elastic": (d_unload + d_reload)
                        / abs(dg * m_uy)}
        steps.append(row)
    sources = {"run": file_sha256(run_path)}
    excess = [{"unloading": st["unloading"], "residual_fraction":
               st.get("dissipated_energy_over_elastic", np.nan) - 1.0} for st in steps]
    carrying = before.fn > 0
    mu_c = np.where(before.base, law.mu_base, law.mu)[carrying]
    fn, ft = before.fn[carrying], np.abs(before.ft[carrying])
    predictors = {"mobilised_fraction": float(np.mean(ft >= 0.8 * mu_c * fn)),
                  "weak_fraction": float(np.mean(fn < 0.1 * fn.mean()))}
    return {"steps": steps, "predictors": predictors,
            "onset": onset(steps, threshold), "threshold": threshold,
            "onset_dissipation": onset(excess, dissipation_threshold),
            "dissipation_threshold": dissipation_threshold,
            "gravity": g, "units": {"secant_modulus": f"m g / l = {geo.stress_unit:.6g} N/m",
                                    "dissipated_energy": "J", "strains": "-"},
            "sources": sources, "version": __version__}


def onset(steps: list[dict], threshold: float) -> float | None:
    """The unloading fraction 1 - f where |``residual_fraction``| first exceeds
    ``threshold``, linear between the neighbouring factors (the first factor's own
    fraction if it already does); None if it never does, NaN if no step has a reload."""
    pts = [(s["unloading"], s["residual_fraction"]) for s in steps
           if np.isfinite(s.get("residual_fraction", np.nan))]
    if not pts:
        return math.nan
    prev = (0.0, 0.0)
    for x, r in pts:
        if abs(r) > threshold:
            x0, r0 = prev
            return float(x0 + (threshold - abs(r0)) * (x - x0) / (abs(r) - abs(r0)))
        prev = (x, r)
    return None


#: the factors of ``diskpile reproduce --unload`` and of the docs' sweep
DEFAULT_FACTORS = (0.99, 0.98, 0.95, 0.9, 0.8, 0.7, 0.5)
#: the per-factor keys an ensemble summarises
STEP_KEYS = ("secant_modulus", "secant_modulus_frozen_network", "secant_modulus_unilateral",
             "ratio_secant_to_frozen_network", "residual_fraction",
             "residual_median_fraction", "dissipated_energy_over_elastic", "opened", "closed",
             "sliding")


def _with_median(stats: dict, rows: list[dict]) -> dict:
    """Each entry of ``stats`` with the median of the piles' finite values and its
    standard error from the median absolute deviation, 1.2533 x 1.4826 MAD / sqrt(n)
    (normal-equivalent): robust to a pile whose estimator breaks (a local collapse)."""
    for key, entry in stats.items():
        v = np.array([r[key] for r in rows], float)
        v = v[np.isfinite(v)]
        med = float(np.median(v)) if len(v) else math.nan
        mad = float(np.median(np.abs(v - med))) if len(v) else math.nan
        entry |= {"median": med,
                  "median_sem": 1.2533 * 1.4826 * mad / math.sqrt(len(v)) if len(v) > 1
                  else None}
    return stats


def summarise(piles: list[dict]) -> dict:
    """An ensemble's sweep: per factor {key: {mean, std, sem, n, median, median_sem}} of
    :data:`STEP_KEYS` over the piles (``ratio_secant_to_frozen_network`` paired pile by
    pile; the median robust to a pile whose estimator breaks), and the statistics of the
    piles' ``onset`` and ``onset_dissipation`` (n counts the piles that reach one;
    ``never`` those that do not in the range)."""
    from .ensemble import summarise as stats

    steps = []
    for k, f in enumerate(s["factor"] for s in piles[0]["steps"]):
        rows = [p["steps"][k] | {"ratio_secant_to_frozen_network": p["steps"][k].get(
            "secant_modulus", math.nan) / p["steps"][k].get("secant_modulus_frozen_network",
                                                           math.nan)}
                for p in piles if len(p["steps"]) > k]
        rows = [{key: r.get(key, math.nan) for key in STEP_KEYS} for r in rows]
        steps.append({"factor": f, "unloading": 1.0 - f} | _with_median(stats(rows), rows))
    out = {"steps": steps, "n_piles": len(piles)}
    for key in ("onset", "onset_dissipation"):
        vals = [p[key] for p in piles]
        out[key] = stats([{key: math.nan if v is None else v} for v in vals])[key] | {
            "never": sum(v is None for v in vals)}
    return out


def predict(piles: list[dict], key: str = "onset_dissipation") -> dict:
    """The onsets ``key`` of the piles regressed on each rest-state predictor, onset = a +
    b x predictor by least squares over the piles that reach one: {predictor: {slope,
    intercept, r (Pearson), loo_rms (the rms error of each pile's onset predicted from the
    others' fit), spread (the onsets' own std, the error of predicting their mean), n}}.
    A predictor predicts where ``loo_rms`` falls clearly below ``spread``."""
    out = {}
    for name in ("mobilised_fraction", "weak_fraction"):
        pts = np.array([(p["predictors"][name], p[key]) for p in piles
                        if p.get(key) is not None and np.isfinite(p[key])], float)
        n = len(pts)
        if n < 3:
            out[name] = {"n": n}
            continue
        x, y = pts.T
        b, a = np.polyfit(x, y, 1)
        loo = [y[k] - np.polyval(np.polyfit(np.delete(x, k), np.delete(y, k), 1), x[k])
               for k in range(n)]
        out[name] = {"slope": float(b), "intercept": float(a),
                     "r": float(np.corrcoef(x, y)[0, 1]),
                     "loo_rms": float(np.sqrt(np.mean(np.square(loo)))),
                     "spread": float(np.std(y, ddof=1)), "n": n}
    return out


def _seed_sweep(run_path: Path, out: Path, factors, options: Options) -> dict:
    return sweep(run_path, out, factors, options=options, quiet=True)


def run_ensemble(out, seeds, jobs: int = 1, options: Options = Options(),
                 factors=DEFAULT_FACTORS, progress=None) -> dict:
    """The cycles of every pile of an ensemble folder (``out/seed_<s>/run.h5``) into
    ``out/seed_<s>/unload/``, and their :func:`summarise` into ``out/unload.json`` (with
    ``prediction``: :func:`predict`, and ``piles``: {seed: sweep}) and the figure
    ``out/unload.png``."""
    from .ensemble import map_seeds, plain, seed_folder

    fs = check_factors(factors)
    tasks = {s: (seed_folder(out, s) / "run.h5", seed_folder(out, s) / "unload", fs, options)
             for s in seeds}
    piles = plain(map_seeds(_seed_sweep, tasks, jobs,
                            None if progress is None else lambda s, _: progress(s)))
    summary = summarise(list(piles.values())) | {
        "prediction": predict(list(piles.values())), "seeds": list(seeds), "piles": piles,
        "version": __version__}
    atomic_write_text(Path(out) / FILE, json.dumps(summary, indent=2) + "\n")
    figure(summary, Path(out))
    return summary


def figure(result: dict, folder: Path) -> Path:
    """Secant moduli (DEM, frozen and unilateral networks) and the dissipation ratio
    against the unloading, one pile's or an ensemble's (median +- its error), as
    ``folder/unload.png`` and ``.pdf``; returns the PNG's path."""
    from matplotlib.figure import Figure

    from .report.figures import save

    steps = result["steps"]
    x = 100 * np.array([s["unloading"] for s in steps])

    def series(key):     # one pile's values, or an ensemble's medians +- their errors
        v = [s.get(key, math.nan) for s in steps]
        if v and isinstance(v[0], dict):
            return (np.array([d["median"] for d in v], float),
                    np.array([math.nan if d["median_sem"] is None else d["median_sem"]
                              for d in v]))
        return np.array(v, float), None

    fig = Figure(figsize=(8.0, 3.4), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    for key, label, style in (("secant_modulus", "DEM", "ko-"),
                              ("secant_modulus_frozen_network", "frozen network", "s--"),
                              ("secant_modulus_unilateral", "unilateral network", "^:")):
        y, e = series(key)
        ax1.errorbar(x, y, yerr=e, fmt=style, ms=4, capsize=2, label=label)
    ax1.set_xscale("log")
    ax1.set_xlabel("unloading 1 - g'/g [%]")
    ax1.set_ylabel("secant E' [m g / l]")
    ax1.legend(fontsize=7, frameon=False)
    y, e = series("dissipated_energy_over_elastic")
    ax2.errorbar(x, y, yerr=e, fmt="ko-", ms=4, capsize=2,
                 label="dissipation / a reversible step cycle's")
    y, e = series("residual_fraction")
    ax2.errorbar(x, 1.0 + y, yerr=e, fmt="o--", ms=4, capsize=2, color="C3",
                 label="1 + residual fraction")
    ax2.axhline(1.0, color="0.7", lw=0.6)
    ax2.set_xscale("log")
    ax2.set_xlabel("unloading 1 - g'/g [%]")
    ax2.legend(fontsize=7, frameon=False)
    return save(fig, folder, "unload")[0]
