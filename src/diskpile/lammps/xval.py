"""Cross-validation of the LAMMPS backend against the native engine.

One pile at rest (a native "before" state) has its tangential springs dropped, since
LAMMPS cannot load contact history, and is then relaxed, gravity-reduced and relaxed
again on both engines from that same state. :func:`compare` measures how far the two
runs are apart: per-contact static forces, base reaction, positions, stage lengths and
the measured increments (slice profiles, nu, C22, C12, E).

Room: the native engine and LAMMPS on the same start state, compared. Imports
``analysis``, ``config``, ``lammps.runner``, ``protocol``, ``results``, ``runfile``,
``state``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis import Options, analyse
from ..config import RunConfig
from ..runfile import Run, contact_list
from ..protocol import Experiment
from ..results import MEASURED, field
from ..state import State
from .runner import LammpsExperiment

#: the stages run on both engines
STAGES = ("relax", "perturb", "relax_after")
#: measured quantities compared by :func:`compare`: the paper's measured increments and
#: elastic constants (:data:`diskpile.results.MEASURED` but the structure of the pile)
KEYS = tuple(k for k in MEASURED if field(k).group != "pile")


def run_both(cfg: RunConfig, start: State, out, np_: int = 1,
             command: str | None = None) -> tuple[Run, Run]:
    """Relax, perturb and relax ``start`` (springs dropped) natively in ``out/native`` and
    on LAMMPS in ``out/lammps``; returns (native run, LAMMPS run)."""
    start = start.replace(neighbors=None, contacts=None)
    out = Path(out)
    native = Experiment(cfg, out / "native", STAGES, start=start, quiet=True).run()
    lammps = LammpsExperiment(cfg, out / "lammps", STAGES, start=start, np_=np_,
                              command=command, quiet=True).run()
    return native, lammps


def _forces(state: State) -> dict:
    c = contact_list(state)
    return {(int(i), int(j)): (fn, ft)
            for i, j, fn, ft in zip(c["i"], c["j"], c["fn"], c["ft"])}


def compare(native: Run, lammps: Run, options: Options = Options()) -> dict:
    """Agreement figures of two runs of the same disks (all relative, dimensionless).

    Returns:
        dict with, per stored stage ("before", "after"): ``same_contacts`` (the same
        touching pairs and base contacts), ``max_dfn``, ``max_dft`` (largest per-contact
        difference of normal and tangential force / mean normal force), ``base_reaction``
        (|difference of the base reactions| / weight), ``max_dpos`` (largest position
        difference / smallest radius), ``steps`` (native, LAMMPS steps of the stage); and
        ``increments``: {key: (native, LAMMPS, relative difference)} for :data:`KEYS`,
        plus ``profiles``: the largest difference of the slice profiles of dsigma22 and dE22,
        each over the largest |value| of its native profile.
    """
    out: dict[str, dict] = {}
    for name, stage in (("before", "relax"), ("after", "relax_after")):
        a, b = native.stages[name].state, lammps.stages[name].state
        fa, fb = _forces(a), _forces(b)
        same = set(fa) == set(fb)
        keys = sorted(set(fa) & set(fb))
        va, vb = (np.array([f[k] for k in keys]) for f in (fa, fb))
        scale = va[:, 0].mean()
        weight = a.mass.sum() * native.stages[name].attrs["gravity"]
        out[name] = {
            "same_contacts": same, "contacts": len(fa),
            "max_dfn": float(np.abs(va[:, 0] - vb[:, 0]).max() / scale),
            "max_dft": float(np.abs(va[:, 1] - vb[:, 1]).max() / scale),
            "base_reaction": float(abs(a.contacts.fn_base.sum() - b.contacts.fn_base.sum())
                                   / weight),
            "max_dpos": float(np.abs(a.unwrapped - b.unwrapped).max() / a.radius.min()),
            "steps": (native.progress["results"][stage]["steps"],
                      lammps.progress["results"][stage]["steps"]),
        }
    (rn, rows_n), (rl, rows_l) = analyse(native, options), analyse(lammps, options)
    out["increments"] = {k: (rn[k], rl[k], abs(rl[k] - rn[k]) / abs(rn[k])) for k in KEYS}
    profiles = {}
    for k in ("dsigma22", "dE22"):
        pn = np.array([r[k] for r in rows_n], float)
        pl = np.array([r[k] for r in rows_l], float)
        profiles[k] = float(np.nanmax(np.abs(pl - pn)) / np.nanmax(np.abs(pn)))
    out["profiles"] = profiles
    return out
