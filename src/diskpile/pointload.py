"""Stress propagation: the base's response to a point force on the pile's surface.

From a run's "before" state, the load case "point" (``[perturb] case = "point"``: a force
of ``point_force`` mean disk weights, downward, and ``point_force_x`` along x, on the
surface disk at ``point_x`` of the period) is run at ``positions`` places across the
period, each a resumable run ``OUT/x_<point_x>/run.h5`` (stages "perturb", "relax_after"). For
each, the increments of the base's vertical reactions dF_i (per base contact, the force
the base exerts up on disk i; contacts that open or close count with their force) are
binned against the horizontal distance x_i - x_load (minimum image) into a traction
profile t(x) = sum dF / (F dx) [1/m], normalised by the force F, so that its integral over
the period is 1 (the whole force reaches the base); for a vertical force t(x) and
t(-x) are averaged (the pile is statistically symmetric). Shown against the pile height h:
h t(x) against x / h, with its width (FWHM / h, the full width at half the peak's height
above the period's mean h / W) and peak (h t at its maximum). The piles must be wide
against their height for the width to mean anything (W / h >~ 4: a 25 D_max pile of the
paper's height spreads the force over the whole period).

Beside the DEM (averaged over the positions; over piles for an ensemble):

* ``frozen_network``: the same force on the frozen network of the same "before" state
  (:func:`diskpile.theory.frozen.solve` with ``force=``), the base contacts' dfn binned
  the same way;
* ``isotropic_elastic``: the plane-elastic layer of height h and period W on a rigid base
  (:mod:`diskpile.theory.layer`) with the pile's measured nu (the shape does not depend on
  E), sampled at the bin centres as a traction averaged over each bin;
* ``anisotropic_elastic``: the same layer with the pile's measured tensor (C11, C22, the
  mean of C12 and C21, C66; :mod:`diskpile.anisotropy`), where one is given and positive
  definite.

The granular-response literature this follows: Reydellet & Clement, PRL 86, 3308 (2001);
Goldenberg & Goldhirsch, Nature 435, 188 (2005); Atman et al., J. Phys. Condens. Matter
17, S2391 (2005).

Room: point-force load cases and the base reaction profiles against the elastic layer.
Imports ``analysis``, ``anisotropy``, ``config``, ``ensemble``, ``frame``,
``measure.elastic``, ``protocol``, ``report.figures``, ``results``, ``runfile``,
``theory.frozen``, ``theory.layer``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import __version__, analysis, config
from .analysis import Options, contact_changes
from .frame import Frame
from .runfile import atomic_write_text, file_sha256, load_run
from .measure import elastic
from .theory import frozen, layer

__all__ = ["FILE", "MODELS", "measure", "pile", "profile", "run_positions", "summarise"]

#: the file :func:`pile` writes
FILE = "point_load.json"
#: the profiles compared
MODELS = ("dem", "frozen_network", "isotropic_elastic", "anisotropic_elastic")
#: bin width of the profiles [D_max]
BIN_DMAX = 2.0


def run_positions(run_path, out, positions: int = 4, *, force: float | None = None,
                  force_x: float | None = None, threads: int | None = None,
                  quiet: bool = False, lammps: dict | None = None) -> list[Path]:
    """Run the point-force case at ``positions`` places (point_x = k / positions, so that
    doubling the positions reuses the runs already made) from the "before" state of
    ``run_path`` into ``out/x_<point_x>/``; returns the run files. ``lammps``: keyword
    arguments of :class:`diskpile.lammps.LammpsExperiment` to run them on LAMMPS from
    the run's restart (:func:`diskpile.anisotropy.lammps_restart`)."""
    from .anisotropy import lammps_restart
    from .protocol import RunError, case_start, point_load, run_case

    if positions < 1:
        raise RunError(f"positions must be >= 1, got {positions}")
    src, carry = case_start(run_path)
    restart = None if lammps is None else lammps_restart(src, run_path)
    before = src.stages["before"].state
    paths = []
    for k in range(positions):
        cfg = config.override(config.loads(src.config), {
            "perturb.case": "point", "perturb.point_force": force,
            "perturb.point_force_x": force_x, "perturb.point_x": k / positions,
            "integration.threads": threads})
        point = None if lammps is None else point_load(before, cfg.perturb, cfg.gravity.g)
        paths.append(run_case(cfg, Path(out) / f"x_{k / positions:.6f}", before, carry,
                              quiet, lammps, restart, point).path)
    return paths


def _base_forces(frame: Frame) -> np.ndarray:
    """(N,) the base's vertical force on each disk [N] (0 off the base)."""
    out = np.zeros(frame.n)
    np.add.at(out, frame.i[frame.base], frame.fn[frame.base])
    return out


def profile(dx: np.ndarray, df: np.ndarray, force: float, width: float, bin_width: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Binned traction profile of base force increments.

    Args:
        dx: (B,) horizontal distances of the base disks from the load [m], in
            [-W/2, W/2); df: (B,) their vertical force increments [N]; force: the
            downward force [N]; width: the period W [m]; bin_width: [m] (the bins are
            centred on 0 and fill the period, the last one possibly narrower).

    Returns:
        ((M,) bin centres [m], (M,) sum(df) / (force * bin width) [1/m], (M,) the bin
        widths [m]).
    """
    half = int(np.floor(0.5 * width / bin_width - 0.5))
    edges = (np.arange(-half, half + 2) - 0.5) * bin_width
    edges[0], edges[-1] = -0.5 * width, 0.5 * width
    sums, _ = np.histogram(dx, bins=edges, weights=df)
    return 0.5 * (edges[:-1] + edges[1:]), sums / (force * np.diff(edges)), np.diff(edges)


def _elastic_profile(x, edges_w, width, h, material):
    """The layer's base traction per unit force averaged over bins centred at ``x`` of
    widths ``edges_w`` [1/m] (Gauss-Legendre, 8 points a bin)."""
    g, w = np.polynomial.legendre.leggauss(8)
    xs = x[:, None] + 0.5 * edges_w[:, None] * g[None, :]
    p, _ = layer.base_reaction(xs.ravel(), width=width, height=h, material=material)
    return (p.reshape(xs.shape) * w[None, :]).sum(1) / 2.0


def _shape(x, t, h, width) -> dict:
    """FWHM / h and peak h t of a profile, and the profile in those units: the width at
    half the peak's height above the period's mean h / W (the uniform share that a
    periodic pile carries whatever the load's spread)."""
    fwhm, peak = layer.profile_width(x / h, t * h, baseline=h / width)
    return {"fwhm_over_height": float(fwhm), "peak": float(peak),
            "profile": [float(v) for v in t * h]}


def measure(run_path, paths: list, options: Options = Options(), tensor: dict | None = None
            ) -> dict:
    """The point-force profiles of one pile (the run and its point-case runs
    ``paths``); ``tensor``: the pile's ``elastic.json`` contents (:mod:`diskpile.
    anisotropy`) for the anisotropic layer, or None.

    Returns:
        the contents of ``point_load.json``: for each of :data:`MODELS` a dict with
        ``fwhm_over_height``, ``peak`` and ``profile`` (h t at ``x_over_height``), the
        bins, the height h [D_max], the force [mean disk weights], the positions, the
        contact changes per position, ``elastic_response``, ``warnings``, ``sources``.
    """
    cfg, before, _ = analysis.frames(run_path)
    law = cfg.contact_law()
    geo = analysis.geometry(before, cfg, options)
    h, width = geo.h, before.width
    bw = BIN_DMAX * cfg.d_max
    base0 = _base_forces(before)
    dem, frz, changes, xs = [], [], [], []
    frz_error = None
    for path in paths:
        run = load_run(path)
        c_cfg, b, after = analysis.frames(run)
        if c_cfg.perturb.case != "point" or not np.array_equal(b.pos, before.pos):
            raise ValueError(f"{path}: not a point-force case of {run_path}'s 'before' state")
        attrs = run.stages["after"].attrs
        k = int(attrs["point_disk"])
        fx, fy = float(attrs["point_force_x"]), float(attrs["point_force_y"])
        dx = before.box.min_image_x(before.pos[:, 0] - before.pos[k, 0])
        dx = np.where(dx >= 0.5 * width, dx - width, dx)
        on = (base0 > 0) | (_base_forces(after) > 0)
        x, t, edges_w = profile(dx[on], (_base_forces(after) - base0)[on], -fy, width, bw)
        dem.append(t)
        xs.append(float(before.pos[k, 0]))
        changes.append(contact_changes(before, after, law.mu, law.mu_base))
        ext = np.zeros((before.n, 2))
        ext[k] = fx, fy
        try:
            res = frozen.solve(before, 0.0, law, force=ext)
        except frozen.FrozenError as e:
            frz_error = str(e)
            continue
        dfb = np.zeros(before.n)
        np.add.at(dfb, before.i[before.base], res.dfn[before.base])
        frz.append(profile(dx[base0 > 0], dfb[base0 > 0], -fy, width, bw)[1])
    # the pile's own nu (the isotropic layer's shape depends on nu alone)
    f, _ = analysis.elastic_fields(run_path, options)
    nu = elastic.estimate(f)["poisson_ratio"]
    # a vertical force on a statistically symmetric pile: t(x) and t(-x) sample the same
    # response (the bins are symmetric about the load), so they are averaged
    sym = (lambda t: 0.5 * (t + t[::-1])) if fx == 0.0 else (lambda t: t)
    out = {"dem": _shape(x, sym(np.mean(dem, 0)), h, width)}
    warnings = []
    out["frozen_network"] = _shape(x, sym(np.mean(frz, 0)), h, width) if frz \
        else {"error": frz_error}
    if frz_error:
        warnings.append(f"frozen network: {frz_error}")
    try:
        iso = layer.Orthotropic.isotropic(1.0, nu)
        t_iso = _elastic_profile(x, edges_w, width, h, iso)
        out["isotropic_elastic"] = _shape(x, t_iso, h, width) | {"poisson_ratio": nu}
    except layer.LayerError as e:
        out["isotropic_elastic"] = {"error": str(e)}
        warnings.append(f"isotropic layer: {e}")
    out["anisotropic_elastic"] = _anisotropic(x, edges_w, width, h, tensor, warnings)
    changed = [(c["opened"] + c["closed"] + c["sliding_after"]) / c["contacts_before"]
               for c in changes]
    elastic_ok = bool(max(changed) <= options.max_changed_fraction)
    if not elastic_ok:
        warnings.append(f"response not elastic: up to {100 * max(changed):.2g} % of the "
                        "contacts opened, closed or slid; use a smaller perturb.point_force")
    return out | {
        "x_over_height": [float(v) for v in x / h],
        "bin_over_height": [float(v) for v in edges_w / h], "height_dmax": h / cfg.d_max,
        "width_dmax": width / cfg.d_max, "width_over_height": width / h,
        "force_disk_weights": float(-fy / (np.mean(before.mass) * before.gravity)),
        "load_x": xs, "contacts": changes, "changed_fraction": changed,
        "elastic_response": elastic_ok, "warnings": warnings,
        "sources": {"run": file_sha256(run_path),
                    "cases": [file_sha256(p) for p in paths]},
        "version": __version__}


def _anisotropic(x, edges_w, width, h, tensor, warnings) -> dict:
    """The anisotropic layer's profile from a tensor (``elastic.json``), or why not."""
    if not tensor or not isinstance(tensor.get("dem"), dict):
        return {"error": "no tensor given (run diskpile elastic first)"}
    t = tensor["dem"] | tensor.get("pooled", {})   # an ensemble's C22, C66 from compliances

    def get(k):
        v = t[k]
        return v["mean"] if isinstance(v, dict) else v

    try:
        mat = layer.Orthotropic(get("C11"), get("C22"), 0.5 * (get("C12") + get("C21")),
                                get("C66"))
        return _shape(x, _elastic_profile(x, edges_w, width, h, mat), h, width)
    except layer.LayerError as e:
        warnings.append(f"anisotropic layer: {e}")
        return {"error": str(e)}


def pile(run_path, out, options: Options = Options(), positions: int = 4, *,
         force: float | None = None, force_x: float | None = None, tensor: dict | None = None,
         threads: int | None = None, quiet: bool = False, lammps: dict | None = None) -> dict:
    """Run (or reuse) one pile's point-force cases and measure them into
    ``out/point_load.json`` (and the figure ``out/point_load.png``, ``.pdf``); returns its
    contents."""
    paths = run_positions(run_path, out, positions, force=force, force_x=force_x,
                          threads=threads, quiet=quiet, lammps=lammps)
    result = measure(run_path, paths, options, tensor)
    atomic_write_text(Path(out) / FILE, json.dumps(result, indent=2) + "\n")
    figure(result, Path(out))
    return result


def summarise(piles: list[dict]) -> dict:
    """The ensemble's profiles: for each model the mean profile over the piles (its sem
    per bin), the width and peak of the mean profile with delete-one-pile jackknife
    errors (``fwhm_over_height_err``, ``peak_err``), and the mean +- sem of the piles'
    own widths and peaks (one pile's profile is its force chains: its half-maximum width
    is that of its largest spike, not of the ensemble's response)."""
    from .ensemble import summarise as stats

    x = np.asarray(piles[0]["x_over_height"])
    base = 1.0 / piles[0]["width_over_height"]
    out = {"x_over_height": x.tolist(), "n_piles": len(piles)}
    for m in MODELS:
        rows = [p[m] for p in piles if "profile" in p.get(m, {})
                and len(p[m]["profile"]) == len(x)]
        if not rows:
            continue
        prof = np.array([r["profile"] for r in rows])
        fwhm, peak = layer.profile_width(x, prof.mean(0), baseline=base)
        loo = [dict(zip(("fwhm_over_height", "peak"),
                        layer.profile_width(x, np.delete(prof, k, 0).mean(0), baseline=base)))
               for k in range(len(rows))]
        err = elastic.jackknife(loo, {"fwhm_over_height": fwhm, "peak": peak})
        out[m] = {"fwhm_over_height": float(fwhm), "peak": float(peak),
                  "fwhm_over_height_err": err["fwhm_over_height"], "peak_err": err["peak"],
                  "profile": prof.mean(0).tolist(),
                  "profile_sem": (prof.std(0, ddof=1) / np.sqrt(len(rows))).tolist()
                  if len(rows) > 1 else None,
                  "piles": stats([{k: r[k] for k in ("fwhm_over_height", "peak")}
                                  for r in rows])}
    return out


def figure(result: dict, folder: Path) -> Path:
    """The profiles h t(x) against x / h (bands: +-1 sem over piles where given), as
    ``folder/point_load.png`` and ``.pdf`` (:func:`diskpile.report.figures.save`);
    returns the PNG's path."""
    from matplotlib.figure import Figure

    from .report.figures import save

    x = np.asarray(result["x_over_height"])
    fig = Figure(figsize=(5.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    styles = {"dem": ("DEM", "o-", "k"), "frozen_network": ("frozen network", "s--", "C0"),
              "isotropic_elastic": ("isotropic layer", "-", "C1"),
              "anisotropic_elastic": ("anisotropic layer", "-.", "C2")}
    for m, (label, style, colour) in styles.items():
        d = result.get(m, {})
        if "profile" not in d:
            continue
        y = np.asarray(d["profile"])
        ax.plot(x, y, style, color=colour, ms=3, lw=1.2,
                label=f"{label} (FWHM {d['fwhm_over_height']:.2f} h)")
        if d.get("profile_sem") is not None:
            s = np.asarray(d["profile_sem"])
            ax.fill_between(x, y - s, y + s, color=colour, alpha=0.2, lw=0)
    ax.set_xlabel("x / h (from the loaded disk)")
    ax.set_ylabel("h dF_base / (F dx)")
    ax.axhline(0, color="0.7", lw=0.6)
    ax.legend(fontsize=7, frameon=False)
    return save(fig, folder, "point_load")[0]


def _seed_pile(run_path: Path, out: Path, options: Options, positions: int, force, tensor_path
               ) -> dict:
    tensor = json.loads(tensor_path.read_text()) if tensor_path.exists() else None
    return pile(run_path, out, options, positions, force=force, tensor=tensor, quiet=True)


def run_ensemble(out, seeds, jobs: int = 1, options: Options = Options(), positions: int = 4,
                 *, force: float | None = None, progress=None) -> dict:
    """The point-force profiles of every pile of an ensemble folder (``out/seed_<s>/
    run.h5``) into ``out/seed_<s>/point_load/`` (the anisotropic layer from
    ``out/seed_<s>/elastic/elastic.json`` where ``diskpile elastic`` wrote one), and the
    ensemble's (:func:`summarise` over the piles whose response is elastic; the two
    layers recomputed with the ensemble's mean nu, mean tensor (``out/elastic.json``,
    where present), mean height and width) into ``out/point_load.json`` and
    ``out/point_load.png``."""
    from .ensemble import elastic_piles, map_seeds, seed_folder
    from .results import plain

    tasks = {s: (seed_folder(out, s) / "run.h5", seed_folder(out, s) / "point_load", options,
                 positions, force, seed_folder(out, s) / "elastic" / "elastic.json")
             for s in seeds}
    piles = plain(map_seeds(_seed_pile, tasks, jobs,
                            None if progress is None else lambda s, _: progress(s)))
    kept, excluded = elastic_piles(piles)
    summary = summarise(kept)
    h = float(np.mean([p["height_dmax"] for p in kept]))
    w = float(np.mean([p["width_dmax"] for p in kept]))
    x = np.asarray(summary["x_over_height"]) * h
    edges_w = np.asarray(kept[0]["bin_over_height"]) * kept[0]["height_dmax"]
    warnings: list[str] = []
    nu = float(np.mean([p["isotropic_elastic"]["poisson_ratio"] for p in kept
                        if "poisson_ratio" in p["isotropic_elastic"]]))
    t_iso = _elastic_profile(x, edges_w, w, h, layer.Orthotropic.isotropic(1.0, nu))
    summary["isotropic_elastic"] = _shape(x, t_iso, h, w) | {"poisson_ratio": nu}
    tensor_file = Path(out) / "elastic.json"
    tensor = json.loads(tensor_file.read_text()) if tensor_file.exists() else None
    summary["anisotropic_elastic"] = _anisotropic(x, edges_w, w, h, tensor, warnings)
    summary |= {"height_dmax": h, "width_dmax": w, "width_over_height": w / h,
                "force_disk_weights": float(np.mean([p["force_disk_weights"] for p in kept])),
                "positions": len(kept[0]["load_x"]),
                "seeds": list(seeds), "excluded": excluded, "warnings": warnings,
                "piles": piles, "version": __version__}
    atomic_write_text(Path(out) / FILE, json.dumps(summary, indent=2) + "\n")
    figure(summary, Path(out))
    return summary
