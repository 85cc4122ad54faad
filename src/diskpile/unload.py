"""Beyond elasticity: unloading-reloading cycles of growing amplitude from one rest state.

For each gravity factor f of a strictly decreasing list in (0, 1), two resumable runs
from the run's "before" state (``OUT/f_<f>/unload/run.h5``: gravity times f, relaxed to
rest, stored as "after"; with ``cycle``, ``OUT/f_<f>/reload/run.h5``: from that state,
gravity times 1 / f, back to g, relaxed, stored as "after" beside "before" and
"unloaded"), each change a step or a ramp as ``[perturb] mode`` says (or ``mode``). Each
cycle starts from the same rest state, so its amplitude 1 - f is the one variable and the
unloaded states trace the envelope of the unloading curve. Measured per factor:

* ``secant_modulus``: E' of the unloading increment, the estimators of
  :mod:`diskpile.measure.elastic` (ratio of height slopes, debiased), and the same
  estimators on three predictions from the rest state alone:
  ``secant_modulus_frozen_network`` (the frozen network's response to the same dg: the
  purely elastic prediction, linear in dg), ``secant_modulus_unilateral`` (one active-set
  solve without tension or over-cap friction, :func:`diskpile.theory.frozen.
  solve_unilateral`) and ``secant_modulus_incremental`` (the incremental quasi-static
  path, :mod:`diskpile.theory.incremental`: the network updated step by step with the
  contacts that open, close, slide and stick again); NaN where a prediction meets a
  mechanism;
* ``load_strain`` = sum m u_y / sum m y, the mean vertical strain conjugate to the
  gravity load (exactly e for a uniform strain u_y = e y; no slice fit, so it is the
  precise comparison), with ``_frozen_network``, ``_unilateral``, ``_incremental``; the
  tangent stiffness between successive factors over the network's,
  ``tangent_ratio_to_frozen_network`` (``tangent_ratio_incremental``), from it;
* ``residual_fraction``: the load strain left after the reload over that of the
  unloading (``residual_load_strain`` itself; ``residual_fraction_incremental`` the
  path's), the measure of irreversibility the ``onset`` uses; beside it
  ``residual_median_fraction``, the median over the disks of |u| left over the median |u|
  of the unloading, ``residual_displacement`` = ||u after the reload|| / ||u unloaded||,
  and ``elastic_strain``, ``residual_strain``: the slopes of u_y against y over the
  interior disks. The rest criterion's residual motion floors the DEM's residuals (a few
  per cent at 1 %); the incremental path's have no floor;
* ``opened``, ``closed``, ``sliding``: contacts opened and closed by the unloading and at
  the Coulomb limit after it (:func:`diskpile.analysis.contact_changes`), and after the
  reload ``opened_after_reload``, ``closed_after_reload``; where they were in the rest
  state: ``opened_height`` (median contact height over the pile's), ``opened_force``
  (median fn over the mean), ``opened_mobilised`` (median |ft| / (mu fn)), and the same
  ``sliding_*`` for the contacts sliding after it; the path's ``opened_incremental``,
  ``closed_incremental``, ``sliding_incremental`` and ``opened_agreement_incremental``,
  |DEM's opened and the path's| / |either| (1: the same contacts);
* ``dissipated_energy`` [J]: over the cycle, from the stored states alone: each leg
  dissipates the mechanical energy (elastic + m g y + kinetic) at its start, plus the
  work of the change of g, minus the energy at its end (:func:`_leg`). A step changes g
  at fixed positions (work sum m y dg); the pile then overshoots and its dashpots take
  the elastic energy of the increment even where it is reversible, so a reversible step
  cycle dissipates |dg sum m u_y|. A quasi-static ramp's work is dg sum m (y_start +
  y_end) / 2, and its reversible cycle dissipates nothing. ``dissipated_energy_over_
  elastic`` = D / |dg sum m u_y|; its excess over ``dissipation_baseline`` (1 for steps,
  0 for ramps) is the irreversible part. ``dissipated_energy_incremental`` is the path's
  frictional dissipation (it has no dashpots), with its ratio.

The rest state's own ``predictors`` of the onset: ``mobilised_fraction``, the share of
the force-carrying contacts whose friction is mobilised beyond 0.8 (|ft| >= 0.8 mu fn;
base contacts with mu_base), ``weak_fraction``, the share carrying less than 0.1 of the
mean normal force, and ``incremental_breakdown``, the unloading at which the incremental
path meets its first mechanism (NaN where it does not within the factors); an ensemble
regresses the onsets on them (:func:`predict`).

The ``onset`` is the unloading fraction 1 - f at which ``residual_fraction`` first
exceeds ``threshold`` (default 0.05), interpolated linearly between the factors; None
where it never does (or NaN without ``cycle``); ``onset_dissipation``, where the
dissipation ratio's excess over its baseline first exceeds ``dissipation_threshold``
(default 0.1), is the robust one for steps (docs/unloading.md). Each comes with
``_bracket`` (the factors' unloadings around it) and ``_err`` (its width / sqrt(12)).

Room: unloading-reloading cycles from a rest state and their secant and tangent moduli,
residuals and onset. Imports ``analysis``, ``config``, ``contacts``, ``diagnostics``,
``ensemble``, ``errors``, ``frame``, ``measure.elastic``, ``measure.strain``,
``measure.stress``, ``protocol``, ``report.figures``, ``results``, ``runfile``,
``theory.frozen``, ``theory.incremental``. Long because the cycles, their measurements and
the figure share one set of run files.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from . import __version__, analysis, config, contacts
from .analysis import Options, contact_changes
from .diagnostics import diagnostics
from .errors import DiskpileError
from .frame import Frame
from .runfile import Run, atomic_write_bytes, atomic_write_text, file_sha256, load_run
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
          mode: str | None = None, ramp_time: float | None = None,
          incremental_reload: bool = True, quiet: bool = False) -> dict:
    """Run (or reuse) the cycles of ``factors`` from the "before" state of ``run_path``
    into ``out`` and write ``out/unload.json`` (:func:`measure`) and the figure
    ``out/unload.png`` (:func:`figure`); returns its contents. ``mode`` ("step" or
    "ramp") and ``ramp_time`` [s] override the run's ``[perturb]`` (None: the run's);
    ``incremental_reload`` as :func:`measure`."""
    from .protocol import case_start, run_case

    fs = check_factors(factors)
    src, _ = case_start(run_path)
    cfg = config.loads(src.config)
    before = src.stages["before"]
    g = float(before.attrs["gravity"])

    def gravity_change(g0, factor):     # from g0, gravity times factor
        return config.override(cfg, {"gravity.g": g0, "perturb.case": "gravity",
                                     "perturb.factor": factor, "perturb.mode": mode,
                                     "perturb.ramp_time": ramp_time})

    runs = []
    for f in fs:
        folder = Path(out) / f"f_{f:.6g}"
        carry = {"before": (before.state, before.attrs)}
        unloaded = run_case(gravity_change(g, f), folder / "unload", before.state, carry,
                            quiet)
        reloaded = None
        if cycle and unloaded.status == "complete":
            st = unloaded.stages["after"]
            reloaded = run_case(gravity_change(f * g, 1.0 / f), folder / "reload", st.state,
                                carry | {"unloaded": (st.state, st.attrs)}, quiet)
        runs.append((f, unloaded.path, None if reloaded is None else reloaded.path))
    result = measure(run_path, runs, options, threshold, dissipation_threshold,
                     incremental_reload=incremental_reload)
    Path(out).mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(out) / FILE, json.dumps(result, indent=2) + "\n")
    figure(result, Path(out))
    done = [(f, u) for f, u, _ in runs if load_run(u).status == "complete"]
    if done:
        f, u = min(done, key=lambda fu: abs(fu[0] - MAP_FACTOR))
        contact_map(run_path, u, Path(out))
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


def _keys(fr: Frame) -> dict:
    """{(i, j): index} of a Frame's contacts."""
    return {k: n for n, k in enumerate(zip(fr.i.tolist(), fr.j.tolist()))}


def _where(before: Frame, after: Frame, law, geo) -> dict:
    """Where the contacts that the increment opened, and those sliding after it, were in
    the rest state: medians of the contact point's height over the pile's (``_height``,
    y / h), of the normal force over the mean (``_force``) and of the mobilised friction
    |ft| / (mu fn) (``_mobilised``); NaN where there are none."""
    kb, ka = _keys(before), _keys(after)
    opened = np.array([k not in ka for k in kb], bool)
    at_cap = contacts.sliding(after.fn, after.ft, after.base, law.mu, law.mu_base)
    sliding = np.zeros(len(before.i), bool)
    for k, n in ka.items():
        if at_cap[n] and k in kb:
            sliding[kb[k]] = True
    y = (before.pos[before.i, 1] + before.arm_i[:, 1]) / geo.h
    carrying = before.fn > 0
    force = before.fn / before.fn[carrying].mean()
    mob = np.abs(before.ft) / np.maximum(np.where(before.base, law.mu_base, law.mu)
                                         * before.fn, 1e-300)

    def med(v, m):
        return float(np.median(v[m])) if m.any() else math.nan

    return {"opened_height": med(y, opened), "opened_force": med(force, opened),
            "opened_mobilised": med(mob, opened), "sliding_height": med(y, sliding),
            "sliding_force": med(force, sliding), "sliding_mobilised": med(mob, sliding)}


def _load_strain(before: Frame, du: np.ndarray) -> float:
    """sum m u_y / sum m y [-]: the mean vertical strain conjugate to the gravity load
    (the relative rise of the centre of mass; exactly e for a uniform strain u_y = e y)."""
    return float(np.sum(before.mass * du[:, 1]) / np.sum(before.mass * before.pos[:, 1]))


def _leg(run: Run, start: str, end: str, law, g_start: float, g_end: float,
         ramp: bool) -> float:
    """Energy dissipated [J] over one leg of a cycle, from its stored states: the
    mechanical energy at the start under g_start, plus the work of the change of g
    (step: sum m y_start dg at once; ramp, quasi-static: dg sum m (y_start + y_end) / 2),
    minus the energy at the end under g_end."""
    y0, y1 = (run.stages[s].state.unwrapped[:, 1] for s in (start, end))
    m = run.stages[start].state.mass
    dg = g_end - g_start
    work = dg * float(np.sum(m * (0.5 * (y0 + y1) if ramp else y0)))
    return _energy(run, start, law, g_start) + work - _energy(run, end, law, g_end)


def _incremental(before: Frame, factors, law, geo, cycle: bool, step: float) -> tuple:
    """Per factor the incremental quasi-static path's keys (:mod:`diskpile.theory.
    incremental`), and the path's summary (breakdown, step)."""
    from .theory import incremental

    paths = incremental.cycle_paths(before, law, factors, cycle=cycle, step=step)
    path = paths["path"]
    rows = {}
    for r in paths["rows"]:
        st = r["unloaded"]
        du = st.q.reshape(-1, 3)[:, :2]
        ch = path.changes(st)
        try:
            e_sec = _secant(before, path.frame_at(st), geo)
        except frozen.FrozenError:
            e_sec = math.nan
        row = {"secant_modulus_incremental": e_sec,
               "load_strain_incremental": _load_strain(before, du),
               "opened_incremental": ch["opened"], "closed_incremental": ch["closed"],
               "sliding_incremental": ch["sliding"],
               "_opened": ch["opened_mask"][:len(before.i)]}   # over before's contacts
        back = r["reloaded"]
        if back is not None:
            m_uy = float(np.sum(before.mass * du[:, 1]))
            res = back.q.reshape(-1, 3)[:, :2]
            dg = (r["factor"] - 1.0) * before.gravity
            row |= {"residual_fraction_incremental": float(np.sum(before.mass * res[:, 1])
                                                           / m_uy),
                    "dissipated_energy_incremental": back.dissipated,
                    "dissipated_energy_over_elastic_incremental":
                        back.dissipated / abs(dg * m_uy)}
        elif "reload_breakdown" in r:
            row["incremental_reload_error"] = r["reload_breakdown"]
        rows[r["factor"]] = row
    b = paths["breakdown"]
    summary = {"breakdown": None if b is None else b["unloading"],
               "breakdown_reason": None if b is None else b["reason"],
               "step": step, "min_step": paths["min_step"]}
    return rows, summary


def _tangents(steps: list[dict]) -> None:
    """Add to each step the tangent stiffness of the unloading curve between it and the
    previous factor (the rest state for the first), over the frozen network's, from the
    mean strain conjugate to the load: ``tangent_ratio_to_frozen_network`` = d(strain of
    the network) / d(strain of the DEM) (1: elastic; the network is linear), and
    ``tangent_ratio_incremental`` the same for the incremental path. Each factor's cycle
    starts from the rest state, so the DEM's curve is the envelope of the unloadings."""
    prev = {"load_strain": 0.0, "load_strain_incremental": 0.0,
            "load_strain_frozen_network": 0.0}
    for st in steps:
        d_net = st.get("load_strain_frozen_network", math.nan) - prev[
            "load_strain_frozen_network"]
        for key, out in (("load_strain", "tangent_ratio_to_frozen_network"),
                         ("load_strain_incremental", "tangent_ratio_incremental")):
            st[out] = d_net / (st.get(key, math.nan) - prev[key]) if key in st else math.nan
        prev = {k: st.get(k, math.nan) for k in prev}


#: load step of the incremental prediction (fraction of g): the breakdown moves by < 1 %
#: of g between 0.0025 and 0.00125 (tests/test_incremental.py)
INCREMENTAL_STEP = 0.0025


def measure(run_path, runs: list, options: Options = Options(), threshold: float = 0.05,
            dissipation_threshold: float = 0.1, incremental_step: float = INCREMENTAL_STEP,
            incremental_reload: bool = True) -> dict:
    """The sweep's numbers from its runs ([(factor, unload run file, reload run file or
    None)], :func:`sweep`); the contents of ``unload.json``: ``steps`` (one dict per
    factor, the keys of the module docstring), ``onset`` and ``threshold``,
    ``onset_dissipation`` and ``dissipation_threshold`` (each with ``_err`` and
    ``_bracket``), ``incremental`` (the quasi-static path's breakdown), ``predictors``,
    ``mode``, ``gravity``, ``units`` and ``sources``. Without ``incremental_reload`` the
    incremental path is followed down only (no ``_incremental`` residual or dissipation:
    about half the cost, for studies of its breakdown)."""
    cfg, before, _ = analysis.frames(run_path)
    law = cfg.contact_law()
    geo = analysis.geometry(before, cfg, options)
    g = before.gravity
    modes = {config.loads(load_run(u).config).perturb.mode for _, u, _ in runs}
    mode = modes.pop() if len(modes) == 1 else "mixed"
    ramp = mode == "ramp"
    inc_rows, inc = _incremental(before, [f for f, _, _ in runs], law, geo,
                                 incremental_reload and any(r is not None for _, _, r in runs),
                                 incremental_step)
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
                res = solve()
                row[f"secant_modulus_{key}"] = _secant(
                    before, frozen.frozen_after_frame(before, res), geo)
                row[f"load_strain_{key}"] = _load_strain(before, res.du)
            except frozen.FrozenError as e:
                row[f"secant_modulus_{key}"] = math.nan
                row[f"{key}_error"] = str(e)
        ch = contact_changes(before, after, law.mu, law.mu_base)
        u_el = after.pos - before.pos
        row |= {"elastic_strain": _mean_strain(before, after, geo.inner),
                "load_strain": _load_strain(before, u_el), "opened": ch["opened"],
                "closed": ch["closed"], "sliding": ch["sliding_after"],
                "contacts_before": ch["contacts_before"]} | _where(before, after, law, geo)
        inc_row = dict(inc_rows.get(f, {}))
        if "_opened" in inc_row:
            ka = _keys(after)
            dem = np.array([k not in ka for k in _keys(before)], bool)
            both, either = np.sum(dem & inc_row["_opened"]), np.sum(dem | inc_row["_opened"])
            inc_row["opened_agreement_incremental"] = float(both / either) if either else 1.0
        inc_row.pop("_opened", None)
        row |= inc_row
        if reload_path is not None:
            re = load_run(reload_path)
            row["reload_status"] = re.status
            if re.status == "complete":
                back = _frame(re, "after")
                u_res = back.pos - before.pos
                ch2 = contact_changes(before, back, law.mu, law.mu_base)
                dissipated = (_leg(re, "before", "unloaded", law, g, f * g, ramp)
                              + _leg(re, "unloaded", "after", law, f * g, g, ramp))
                m_uy = float(np.sum(before.mass * u_el[:, 1]))
                row |= {"residual_strain": _mean_strain(before, back, geo.inner),
                        "residual_load_strain": _load_strain(before, u_res),
                        "residual_fraction": float(np.sum(before.mass * u_res[:, 1]) / m_uy),
                        "residual_median_fraction": float(np.median(np.hypot(*u_res.T))
                                                          / np.median(np.hypot(*u_el.T))),
                        "residual_displacement": float(np.linalg.norm(u_res)
                                                       / np.linalg.norm(u_el)),
                        "opened_after_reload": ch2["opened"],
                        "closed_after_reload": ch2["closed"],
                        "dissipated_energy": dissipated,
                        "dissipated_energy_over_elastic": dissipated / abs(dg * m_uy)}
        steps.append(row)
    _tangents(steps)
    # the reversible part of a cycle's dissipation: a step cycle's dashpots take the
    # elastic energy of both increments (ratio 1); a quasi-static ramp's nothing (0)
    baseline = 0.0 if ramp else 1.0
    excess = [{"unloading": st["unloading"], "residual_fraction":
               st.get("dissipated_energy_over_elastic", np.nan) - baseline} for st in steps]
    carrying = before.fn > 0
    mu_c = np.where(before.base, law.mu_base, law.mu)[carrying]
    fn, ft = before.fn[carrying], np.abs(before.ft[carrying])
    predictors = {"mobilised_fraction": float(np.mean(ft >= 0.8 * mu_c * fn)),
                  "weak_fraction": float(np.mean(fn < 0.1 * fn.mean())),
                  "incremental_breakdown": math.nan if inc["breakdown"] is None
                  else inc["breakdown"]}
    out = {"steps": steps, "predictors": predictors, "incremental": inc, "mode": mode,
           "dissipation_baseline": baseline}
    for key, rows, thr in (("onset", steps, threshold),
                           ("onset_dissipation", excess, dissipation_threshold)):
        lo_hi = onset_bracket(rows, thr)
        out |= {key: onset(rows, thr), f"{key}_bracket": lo_hi,
                f"{key}_err": None if lo_hi is None else (lo_hi[1] - lo_hi[0]) / math.sqrt(12)}
    return out | {
        "threshold": threshold, "dissipation_threshold": dissipation_threshold,
        "gravity": g, "units": {"secant_modulus": f"m g / l = {geo.stress_unit:.6g} N/m",
                                "dissipated_energy": "J", "strains": "-"},
        "sources": {"run": file_sha256(run_path)}, "version": __version__}


def onset(steps: list[dict], threshold: float) -> float | None:
    """The unloading fraction 1 - f where |``residual_fraction``| first exceeds
    ``threshold``, linear between the neighbouring factors (the first factor's own
    fraction if it already does); None if it never does, NaN if no step has a reload."""
    pts = [(s["unloading"], s["residual_fraction"]) for s in steps
           if np.isfinite(s.get("residual_fraction", np.nan))]
    if not pts:
        return math.nan
    prev = (0.0, 0.0)
    for x, r in pts:  # the same walk as onset_bracket, interpolating
        if abs(r) > threshold:
            x0, r0 = prev
            return float(x0 + (threshold - abs(r0)) * (x - x0) / (abs(r) - abs(r0)))
        prev = (x, r)
    return None


def onset_bracket(steps: list[dict], threshold: float) -> list[float] | None:
    """[lo, hi]: the unloadings of the last factor below and the first above
    ``threshold`` (:func:`onset`; lo = 0 if the first factor is already above), the
    interval the onset is interpolated in; None where there is no onset. The onset's
    ``_err`` is its width / sqrt(12) (the rms error of a point placed in an interval
    where it is uniform)."""
    pts = [(s["unloading"], s["residual_fraction"]) for s in steps
           if np.isfinite(s.get("residual_fraction", np.nan))]
    lo = 0.0
    for x, r in pts:
        if abs(r) > threshold:
            return [lo, float(x)]
        lo = float(x)
    return None


#: the factors of ``diskpile reproduce --unload`` and of the docs' sweep
DEFAULT_FACTORS = (0.99, 0.98, 0.95, 0.9, 0.8, 0.7, 0.5)
#: the per-factor keys an ensemble summarises
STEP_KEYS = ("secant_modulus", "secant_modulus_frozen_network", "secant_modulus_unilateral",
             "secant_modulus_incremental", "ratio_secant_to_frozen_network",
             "ratio_secant_incremental_to_dem", "load_strain", "load_strain_frozen_network",
             "load_strain_incremental", "ratio_load_strain_incremental_to_dem",
             "tangent_ratio_to_frozen_network", "tangent_ratio_incremental",
             "residual_load_strain", "residual_fraction", "residual_fraction_incremental",
             "residual_median_fraction", "dissipated_energy_over_elastic",
             "dissipated_energy_over_elastic_incremental", "opened", "opened_incremental",
             "opened_agreement_incremental", "closed", "closed_incremental", "sliding",
             "sliding_incremental",
             "opened_height", "opened_force", "opened_mobilised", "sliding_mobilised")
#: the paired ratios :func:`summarise` forms pile by pile: {key: (numerator, denominator)}
RATIOS = {"ratio_secant_to_frozen_network": ("secant_modulus",
                                             "secant_modulus_frozen_network"),
          "ratio_secant_incremental_to_dem": ("secant_modulus_incremental", "secant_modulus"),
          "ratio_load_strain_incremental_to_dem": ("load_strain_incremental", "load_strain")}
#: the rest-state predictors of the onset :func:`predict` tries
PREDICTORS = ("mobilised_fraction", "weak_fraction", "incremental_breakdown")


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
        rows = [p["steps"][k] | {r: p["steps"][k].get(a, math.nan)
                                 / p["steps"][k].get(b, math.nan)
                                 for r, (a, b) in RATIOS.items()}
                for p in piles if len(p["steps"]) > k]
        rows = [{key: r.get(key, math.nan) for key in STEP_KEYS} for r in rows]
        steps.append({"factor": f, "unloading": 1.0 - f} | _with_median(stats(rows), rows))
    out = {"steps": steps, "n_piles": len(piles)}
    for key, vals in (("onset", [p["onset"] for p in piles]),
                      ("onset_dissipation", [p["onset_dissipation"] for p in piles]),
                      ("incremental_breakdown", [p.get("incremental", {}).get("breakdown")
                                                 for p in piles])):
        out[key] = stats([{key: math.nan if v is None else v} for v in vals])[key] | {
            "never": sum(v is None for v in vals)}
    return out


def predict(piles: list[dict], key: str = "onset_dissipation") -> dict:
    """The onsets ``key`` of the piles regressed on each rest-state predictor
    (:data:`PREDICTORS`), onset = a + b x predictor by least squares over the piles that
    reach one and have the predictor (a path that never breaks down has none): {predictor: {slope,
    intercept, r (Pearson), loo_rms (the rms error of each pile's onset predicted from the
    others' fit), spread (the onsets' own std, the error of predicting their mean), n}}.
    A predictor predicts where ``loo_rms`` falls clearly below ``spread``."""
    out: dict[str, dict[str, float]] = {}
    for name in PREDICTORS:
        pts = np.array([(p["predictors"].get(name, math.nan), p[key]) for p in piles
                        if p.get(key) is not None], float).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(axis=1)]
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


def _seed_sweep(run_path: Path, out: Path, factors, options: Options, mode, ramp_time,
                reload: bool) -> dict:
    return sweep(run_path, out, factors, options=options, mode=mode, ramp_time=ramp_time,
                 incremental_reload=reload, quiet=True)


def folder_name(mode: str | None) -> str:
    """The name of an ensemble's sweep, its piles' folders and files: "unload" (the
    runs' own mode or "step") or "unload_ramp"."""
    return "unload_ramp" if mode == "ramp" else "unload"


def run_ensemble(out, seeds, jobs: int = 1, options: Options = Options(),
                 factors=DEFAULT_FACTORS, progress=None, mode: str | None = None,
                 ramp_time: float | None = None, incremental_reload: bool = True) -> dict:
    """The cycles of every pile of an ensemble folder (``out/seed_<s>/run.h5``) into
    ``out/seed_<s>/<name>/`` (:func:`folder_name` of ``mode``), and their
    :func:`summarise` into ``out/<name>.json`` (with ``prediction``: :func:`predict`, and
    ``piles``: {seed: sweep}) and the figures ``out/<name>.png`` and
    ``out/<name>_contacts.png`` (the first pile's map); ``incremental_reload`` as
    :func:`measure`."""
    from .ensemble import map_seeds, seed_folder
    from .results import plain

    fs = check_factors(factors)
    name = folder_name(mode)
    tasks = {s: (seed_folder(out, s) / "run.h5", seed_folder(out, s) / name, fs, options,
                 mode, ramp_time, incremental_reload) for s in seeds}
    piles = plain(map_seeds(_seed_sweep, tasks, jobs,
                            None if progress is None else lambda s, _: progress(s)))
    summary = summarise(list(piles.values())) | {
        "prediction": predict(list(piles.values())), "seeds": list(seeds), "piles": piles,
        "mode": mode or "step", "version": __version__}
    atomic_write_text(Path(out) / f"{name}.json", json.dumps(summary, indent=2) + "\n")
    figure(summary, Path(out), name)
    first = seed_folder(out, seeds[0]) / name / "unload_contacts.png"
    if first.exists():
        for ext in ("png", "pdf"):
            atomic_write_bytes(Path(out) / f"{name}_contacts.{ext}",
                               first.with_suffix(f".{ext}").read_bytes())
    return summary


#: the factor of the contact maps (the one nearest it that ran)
MAP_FACTOR = 0.9


def contact_map(run_path, unload_path, folder: Path, step: float = INCREMENTAL_STEP) -> Path:
    """Maps of the contacts that the unloading of ``unload_path`` (a run from the "before"
    state of ``run_path``) opened, closed and left sliding, the DEM's beside the
    incremental path's at the same gravity (where it gets there), as
    ``folder/unload_contacts.png`` and ``.pdf``; returns the PNG's path."""
    from .report.figures import fig_contact_changes, save
    from .theory import incremental

    cfg, before, _ = analysis.frames(run_path)
    law = cfg.contact_law()
    after = _frame(load_run(unload_path), "after")
    kb, ka = _keys(before), _keys(after)
    at_cap = contacts.sliding(after.fn, after.ft, after.base, law.mu, law.mu_base)
    f = after.gravity / before.gravity
    panels = [(f"DEM, {100 * (1 - f):.3g} % unloading", {
        "opened": (before, np.array([k not in ka for k in kb], bool)),
        "sliding": (before, np.array([k in ka and at_cap[ka[k]] for k in kb], bool)),
        "closed": (after, np.array([k not in kb for k in ka], bool))})]
    path, st = incremental.start(before, law)
    try:
        st = incremental.advance(path, st, after.gravity, law, step=step)
        ch = path.changes(st)
        panels.append(("incremental quasi-static path", {
            key: (path.frame, ch[f"{key}_mask"]) for key in ("opened", "sliding", "closed")}))
    except incremental.Breakdown as e:
        panels[0] = (panels[0][0] + f" (the path breaks down at "
                     f"{100 * (1 - e.gravity / before.gravity):.3g} %)", panels[0][1])
    return save(fig_contact_changes(before, panels), folder, "unload_contacts")[0]


def figure(result: dict, folder: Path, name: str = "unload") -> Path:
    """Three panels against the unloading, one pile's sweep or an ensemble's (median +-
    its error): the secant moduli (DEM, frozen and unilateral networks, the incremental
    path); the cycle's dissipation over the elastic energy of its increment above its
    reversible part (the baseline: 1 for steps, 0 for a ramp) and the residual fraction,
    DEM and incremental path; and the load-strain loops, g'/g against the mean strain
    conjugate to the load (sum m u_y / sum m y) at the end of each leg, unloaded and
    reloaded. Saved as ``folder/<name>.png`` and ``.pdf``; returns the PNG's path."""
    from matplotlib.figure import Figure

    from .report.figures import save

    steps = result["steps"]
    x = 100 * np.array([s["unloading"] for s in steps])
    base = result.get("dissipation_baseline", 0.0 if result.get("mode") == "ramp" else 1.0)

    def series(key):     # one pile's values, or an ensemble's medians +- their errors
        v = [s.get(key, math.nan) for s in steps]
        if v and isinstance(v[0], dict):
            return (np.array([d["median"] for d in v], float),
                    np.array([math.nan if d["median_sem"] is None else d["median_sem"]
                              for d in v]))
        return np.array(v, float), None

    fig = Figure(figsize=(11.5, 3.6), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for key, label, style in (("secant_modulus", "DEM", "ko-"),
                              ("secant_modulus_frozen_network", "frozen network", "s--"),
                              ("secant_modulus_unilateral", "unilateral network", "^:"),
                              ("secant_modulus_incremental", "incremental path", "D-.")):
        y, e = series(key)
        ax1.errorbar(x, y, yerr=e, fmt=style, ms=4, capsize=2, label=label)
    ax1.set_ylabel("secant E' [m g / l]")
    for key, label, style, shift in (
            ("dissipated_energy_over_elastic", "dissipation (DEM)", "ko-", base),
            ("dissipated_energy_over_elastic_incremental", "dissipation (incremental)",
             "kD-.", 0.0),
            ("residual_fraction", "residual fraction (DEM)", "o--", 0.0),
            ("residual_fraction_incremental", "residual fraction (incremental)", "D:", 0.0)):
        y, e = series(key)
        ax2.errorbar(x, y - shift, yerr=e, fmt=style, ms=4, capsize=2, label=label,
                     color="C3" if "residual" in key else None)
    ax2.axhline(0.0, color="0.7", lw=0.6)
    ax2.set_ylabel("irreversible share [-]")
    for ax in (ax1, ax2):
        ax.set_xscale("log")
        ax.set_xlabel("unloading 1 - g'/g [%]")
        ax.legend(fontsize=7, frameon=False)
    f = np.array([s["factor"] for s in steps])
    for suffix, label, color in (("", "DEM", "k"), ("_incremental", "incremental path", "C2")):
        down, _ = series(f"load_strain{suffix}")
        back, _ = series("residual_load_strain" if not suffix else "residual_fraction"
                         "_incremental")
        if suffix:
            back = back * down
        for k in range(len(f)):
            if np.isfinite(down[k]):
                ax3.plot([0.0, 1e5 * down[k], 1e5 * back[k]], [1.0, f[k], 1.0], "-o",
                         color=color, ms=3, lw=0.8, alpha=0.8,
                         label=label if k == 0 else None)
    y, _ = series("load_strain_frozen_network")
    ax3.plot(1e5 * y, f, "--", color="C0", lw=0.8, label="frozen network")
    ax3.set_xlabel("mean strain sum m u_y / sum m y [1e-5]")
    ax3.set_ylabel("g'/g")
    ax3.legend(fontsize=7, frameon=False)
    ax3.set_title("load-strain loops (end of each leg)", fontsize=9)
    return save(fig, folder, name)[0]
