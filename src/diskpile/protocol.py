"""The paper's experiment as one resumable protocol on the native engine.

Stages, in order (:data:`diskpile.stages.PROTOCOL`; each a condition checked every
``relax.check_every`` steps)::

    deposit      release layer after layer; each when the pile has nearly settled
                 (max speed < deposition.settle_speed) or max_layer_time has passed
    relax        until the rest criteria hold for relax.hold_time     -> stage "before"
    perturb      gravity *= perturb.factor, at once or as a linear ramp
    relax_after  until the rest criteria hold again                   -> stage "after"

The final state of deposition is also kept (stage "deposited"). The run file
``OUT/run.h5`` doubles as the checkpoint: every ``output.checkpoint_every`` steps it is
rewritten atomically with status "running" and the current state; a run started again in
the same folder resumes from it and reaches bit-identical final states (the random release
positions of layer k come from a generator seeded by (seed, k), and chunk boundaries fall
on fixed multiples of the check interval). A relaxation that does not reach rest within
``relax.max_time`` ends the run with status "not_at_rest". SIGINT or SIGTERM (in the main
thread) stops a run at the next check, after a checkpoint of that moment, by raising
:class:`Interrupted`: no work since the last regular checkpoint is lost.

The loop is observed: after every check each :class:`Observer` attached to the experiment
(:meth:`Experiment.attach`, as ASE attaches observers to a dynamics) sees the typed
:class:`Progress` record and the :class:`~diskpile.diagnostics.Diagnostics` of the check.
The checkpoints (:class:`Checkpoints`) and the progress bar (:class:`ProgressBar`) are two
such observers.

Room: the native protocol's control flow: stages checked, progress recorded, observers
called. Imports ``box``, ``config``, ``deposit``, ``diagnostics``, ``errors``, ``lammps``,
``lattice``, ``memory``, ``native``, ``relax``, ``runctl``, ``runfile``, ``stages``,
``state``. Long because the stages' native checks, the progress record and the observers
are one control flow.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from . import config as config_mod
from . import memory
from .box import Box
from .config import RunConfig
from .deposit import draw_radii, layer_order, release_positions
from .diagnostics import Diagnostics
from .errors import Interrupted
from .native import Engine
from .relax import RestCriteria
from .runctl import RUN_FILE, RunError, RunLock, stop_on_signals
from .runfile import Run, load_run, remove_stale_temporaries, write_run
from .stages import BY_NAME, STAGES, STORED, Deposit, Perturb, Relax, checked_stages
from .state import State, add_disks, disks

__all__ = ["Checkpoints", "DIAG_FIELDS", "Experiment", "Observer", "Progress", "ProgressBar",
           "RUN_FILE", "RunError", "STAGES", "STORED", "case_start", "point_load", "run_case",
           "summary"]

DIAG_FIELDS = ("step", "time", "kinetic", "elastic", "potential", "max_speed", "unbalanced",
               "contacts", "base_contacts", "sliding")


@dataclass
class Progress:
    """Where the protocol stands: the record stored in the run file (``progress``) and
    read back to resume.

    Attributes:
        stage: the stage running, None when the protocol has ended.
        layer: layers released so far.
        stage_t0 [s], stage_step0, stage_wall0 [s]: simulated time, step and wall time at
            the start of the stage.
        last_release: simulated time of the last layer's release [s].
        held_since: simulated time since which the rest criteria hold [s], or None.
        g, g0: gravity now and at the start of the stage [m/s^2].
        wall: wall time spent so far [s].
        results: stage name -> its attributes (status, steps, times, rest criteria...).
        last_checkpoint: the step of the last regular checkpoint.
        gx: the horizontal body acceleration of a shear load [m/s^2], or None.
        point: [disk, F_x, F_y] of a point load [N], or None.
    """

    stage: str | None
    g: float
    g0: float
    layer: int = 0
    stage_t0: float = 0.0
    stage_step0: int = 0
    last_release: float = 0.0
    held_since: float | None = None
    wall: float = 0.0
    stage_wall0: float = 0.0
    results: dict = field(default_factory=dict)
    last_checkpoint: int = 0
    gx: float | None = None
    point: list | None = None

    def as_dict(self) -> dict:
        """The JSON-able record of the run file (the loads' keys only when set)."""
        d = asdict(self)
        return {k: v for k, v in d.items() if v is not None or k not in ("gx", "point")}

    @classmethod
    def from_dict(cls, d: dict) -> "Progress":
        """The record of a run file's ``progress``."""
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


class Observer:
    """Sees the protocol's loop: :meth:`begin` when a stage starts (or resumes),
    :meth:`check` after each check (the stage's condition already tested, so
    ``progress.stage`` may have moved on), :meth:`end` when the stage ends and
    :meth:`close` when the loop stops, however it stops. Subclass and override."""

    def begin(self, exp: "Experiment", stage: str) -> None:
        """A stage starts or resumes."""

    def check(self, exp: "Experiment", stage: str, d: Diagnostics) -> None:
        """After a check of ``stage``."""

    def end(self, exp: "Experiment", stage: str) -> None:
        """``stage`` has ended."""

    def close(self) -> None:
        """The loop has stopped."""


class Checkpoints(Observer):
    """Rewrite the run file with status "running" every ``every`` steps
    (``output.checkpoint_every``) and at once when a stop signal has arrived; a stop's
    checkpoint leaves the schedule as it was."""

    def __init__(self, every: int):
        self.every = int(every)

    def check(self, exp, stage, d):
        p = exp.progress
        due = d.step - p.last_checkpoint >= self.every
        if p.stage is not None and (due or exp.stop_requested):
            if due:
                p.last_checkpoint = d.step
            exp.write("running")


class ProgressBar(Observer):
    """A tqdm bar per stage: layers for deposition, checks otherwise, with the time, the
    speed and what holds a relaxation in its postfix."""

    def __init__(self):
        self.bar = None

    def begin(self, exp, stage):
        total = exp.n_layers if BY_NAME[stage].unit == "layer" else None
        self.bar = tqdm(total=total, desc=f"{stage:>11}", unit=BY_NAME[stage].unit,
                        dynamic_ncols=True)

    def check(self, exp, stage, d):
        bar, p = self.bar, exp.progress
        if BY_NAME[stage].unit == "layer":
            bar.update(p.layer - bar.n)
        else:
            bar.update(1)
        # a relaxation shows what the rest rule holds: the fastest force-carrying disk
        rest = f", carrying max {exp.rest.max_speed:.2e} m/s" \
            if isinstance(BY_NAME[stage], Relax) and exp.rest is not None else ""
        bar.set_postfix_str(f"t={d.time:.4f} s, {d.step / max(p.wall, 1e-9):.3g} "
                            f"steps/s, unbalanced {d.unbalanced:.2e}, KE {d.kinetic:.2e} J"
                            + rest, refresh=False)

    def end(self, exp, stage):
        self.close()

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None


class Experiment:
    """Deposit, relax, change gravity and relax again, with checkpoints.

    Args:
        cfg: the run configuration.
        out: run folder (created); the run file is ``out/run.h5``.
        stages: the stages to run, a contiguous part of :data:`STAGES`.
        start: the state to start from when the first stage is not "deposit".
        carry: stored stages (name -> (State, attrs)) copied into the new run file.
        quiet: no progress bar (:class:`ProgressBar`).

    Attributes:
        progress: the :class:`Progress` record (set when the run starts).
        rest: the rest criteria of the last check of a relaxation, or None.
        observers: the attached observers, called in order (checkpoints first).
    """

    def __init__(self, cfg: RunConfig, out, stages=STAGES, start: State | None = None,
                 carry: dict | None = None, quiet: bool = False):
        self.cfg = cfg
        self.out = Path(out)
        self.stages = checked_stages(stages, start)
        self.start = start
        self.carry = dict(carry or {})
        self.rest: RestCriteria | None = None     # the rest criteria of the last check
        self.toml = config_mod.dumps(cfg)
        self.law = cfg.contact_law()
        self.observers: list[Observer] = [Checkpoints(cfg.output.checkpoint_every)]
        if not quiet:
            self.attach(ProgressBar())
        self._stop: list = []
        self._stopping = False
        self._checks = {Deposit: self._check_deposit, Relax: self._check_rest,
                        Perturb: self._check_perturb}

    # -- public -------------------------------------------------------------------------
    @property
    def path(self) -> Path:
        """The run file."""
        return self.out / RUN_FILE

    @property
    def stop_requested(self) -> bool:
        """True when a stop signal had arrived as this check's observers began: the run
        stops after this check, once its checkpoint is written (a signal that arrives
        while the observers run counts at the next check, so the checkpoint and the stop
        always agree)."""
        return self._stopping

    def attach(self, observer: Observer) -> "Experiment":
        """Add an observer of the loop (after those attached before); returns self."""
        self.observers.append(observer)
        return self

    def run(self) -> Run:
        """Run (or resume, or just read back a finished) protocol; returns the run file's
        contents. A pile that cannot fit in memory is refused before anything is
        allocated or written (:func:`diskpile.memory.check`)."""
        memory.check(self.cfg)
        self.out.mkdir(parents=True, exist_ok=True)
        with RunLock(self.out):
            remove_stale_temporaries(self.path)
            if self.path.exists():
                old = load_run(self.path)
                if not config_mod.same_config(old.config, self.cfg):
                    raise RunError(f"{self.out}: holds a run of a different configuration; "
                                   "use another --out folder")
                if old.status != "running":
                    return old
                self._resume(old)
            else:
                self._fresh()
            with stop_on_signals() as stop:
                self._stop = stop
                self._loop()
            return load_run(self.path)

    def write(self, status: str):
        """Write the run file: the stored stages, the diagnostics and, for status
        "running", the current state (a checkpoint)."""
        cur = self.engine.state() if status == "running" else None
        diag = {k: np.asarray(v) for k, v in self.diag.items()}
        write_run(self.path, status=status, config=self.toml, seed=self.cfg.seed,
                  progress=self.progress.as_dict(), stages=self.stored, diagnostics=diag,
                  current=cur, created=self.created)

    # -- set-up -------------------------------------------------------------------------
    def _fresh(self):
        cfg = self.cfg
        self.created = None
        self.progress = Progress(stage=self.stages[0], g=cfg.gravity.g, g0=cfg.gravity.g)
        self.stored = dict(self.carry)
        self.diag = {k: [] for k in DIAG_FIELDS + ("stage", "gravity")}
        if self.stages[0] == "deposit":
            self.radii = draw_radii(cfg, np.random.default_rng([cfg.seed, 0]))
            self.engine = None
            if cfg.deposition.method == "random":
                self._release_layer()
            else:
                self._place_lattice()
        else:
            self.engine = self._engine(self.start)
            self.progress.stage_t0 = self.start.time
            self.progress.stage_step0 = self.start.step

    def _resume(self, old: Run):
        self.created = old.provenance.get("created")
        self.progress = Progress.from_dict(old.progress)
        self.stored = {k: (s.state, s.attrs) for k, s in old.stages.items()}
        self.diag = {k: list(v) for k, v in old.diagnostics.items()}
        if self.progress.stage == "deposit":
            self.radii = draw_radii(self.cfg, np.random.default_rng([self.cfg.seed, 0]))
        assert old.current is not None      # a running run file is a checkpoint: it has one
        self.engine = self._engine(old.current)

    def _gravity(self):
        """Gravity for the engine: g along -y, or (g_x, -g) once a shear load is on."""
        gx = self.progress.gx or 0.0
        return self.progress.g if gx == 0.0 else (gx, -self.progress.g)

    def _engine(self, state: State) -> Engine:
        c = self.cfg
        engine = Engine(state, self.law, dt=c.integration.dt, gravity=self._gravity(),
                        skin=c.skin, skin_min=c.skin_min, threads=c.integration.threads,
                        folds=c.integration.folds)
        if self.progress.point is not None:
            engine.set_external(self._point_forces(state.n))
        return engine

    def _point_forces(self, n: int) -> np.ndarray:
        """(N, 2) the point load of ``progress.point`` = [disk, F_x, F_y] [N]."""
        disk, fx, fy = self.progress.point
        out = np.zeros((n, 2))
        out[int(disk)] = fx, fy
        return out

    @property
    def n_layers(self) -> int:
        """Number of deposition layers."""
        return math.ceil(self.cfg.particles.n / self.cfg.deposition.per_layer)

    def _release_layer(self):
        cfg, dep = self.cfg, self.cfg.deposition
        k = self.progress.layer
        radii = self.radii[k * dep.per_layer:(k + 1) * dep.per_layer]
        rng = np.random.default_rng([cfg.seed, 1, k])
        box = Box(cfg.box_width)
        if self.engine is None:
            top, t = 0.0, 0.0
        else:
            s = self.engine.state()
            top, t = float(np.max(s.pos[:, 1] + s.radius)), s.time
        pos = release_positions(radii, top + dep.gap_dmax * cfg.d_max, box.width,
                                dep.band_dmax * cfg.d_max, rng)
        order = layer_order(pos, dep.numbering)
        pos, radii = pos[order], radii[order]
        areal = cfg.particles.areal_density
        if self.engine is None:
            state = disks(box, pos, radii, areal)
        else:
            state = add_disks(s, pos, radii, areal)
        self.engine = self._engine(state)
        self.progress.layer = k + 1
        self.progress.last_release = t

    def _place_lattice(self):
        """The deposition of an ordered pile (``deposition.method`` "hex" or "square"):
        all disks at once, as one layer, on a lattice resting on the base in static
        equilibrium (:func:`diskpile.lattice.build`); the first check ends the stage."""
        from . import lattice

        box, pos, radius, _ = lattice.build(self.cfg)
        self.engine = self._engine(disks(box, pos, radius, self.cfg.particles.areal_density))
        self.progress.layer = 1
        self.progress.last_release = 0.0

    def _lattice_info(self) -> dict:
        """The lattice's numbers for the deposit stage's results."""
        from . import lattice

        geo = lattice.build(self.cfg)[3]
        return {"lattice": geo.kind, "lattice_rows": geo.rows, "lattice_per_row": geo.per_row,
                "lattice_period": geo.period}

    # -- the loop -----------------------------------------------------------------------
    def _loop(self):
        """Step check by check until the protocol ends; a stop signal ends it after the
        check it arrives in, or the next one when it arrives while that check's observers
        run (:attr:`stop_requested`), and always after the checkpoint of that check."""
        rule = self.cfg.relax
        every = rule.check_every
        p = self.progress
        wall0 = time.perf_counter() - p.wall
        started = None
        try:
            while p.stage is not None:
                stage = p.stage
                if started != stage:
                    for obs in self.observers:
                        obs.begin(self, stage)
                    started = stage
                self.engine.advance(every - self.engine.step % every)
                state = self.engine.state(copy=False)     # read at once, not kept
                d, self.rest = self.engine.check(rule.rattler_contacts, rule.max_speed)
                self._record(d)
                p.wall = time.perf_counter() - wall0
                self._checks[type(BY_NAME[stage])](d, state, stage)
                self._stopping = bool(self._stop)     # read once: see stop_requested
                for obs in self.observers:
                    obs.check(self, stage, d)
                if p.stage != stage:
                    for obs in self.observers:
                        obs.end(self, stage)
                if self._stopping and p.stage is not None:
                    raise Interrupted(self._stop[0], self.path, d.step)
        finally:
            for obs in self.observers:
                obs.close()

    def _record(self, d: Diagnostics):
        for k in DIAG_FIELDS:
            self.diag[k].append(getattr(d, k))
        self.diag["stage"].append(STAGES.index(self.progress.stage))
        self.diag["gravity"].append(self.progress.g)

    def _check_deposit(self, d: Diagnostics, state: State, stage: str):
        dep = self.cfg.deposition
        if dep.method != "random":     # a lattice is one layer, placed whole: done
            self._finish(stage, "done", {"layers": 1, **self._lattice_info()})
            return
        since = d.time - self.progress.last_release
        settled = since >= dep.min_layer_time and (d.max_speed < dep.settle_speed
                                                    or since >= dep.max_layer_time)
        if not settled:
            return
        if self.progress.layer < self.n_layers:
            self._release_layer()
        else:
            self._finish(stage, "done", {"layers": self.n_layers})

    def _check_rest(self, d: Diagnostics, state: State, stage: str):
        rule, p = self.cfg.relax, self.progress
        crit = self.rest                 # this check's (_loop)
        assert crit is not None
        if crit.satisfied(rule):
            if p.held_since is None:
                p.held_since = d.time
            if d.time - p.held_since >= rule.hold_time:
                self._finish(stage, "at_rest", crit.as_dict())
                return
        else:
            p.held_since = None
        if d.time - p.stage_t0 > rule.max_time:
            self._finish(stage, "not_at_rest", crit.as_dict())

    def _check_perturb(self, d: Diagnostics, state: State, stage: str):
        pert, p = self.cfg.perturb, self.progress
        g0 = p.g0
        if pert.case == "lateral":      # at once: the engine stretches the pile
            w0 = self.engine.box.width
            self.engine.strain_width(pert.strain)
            self._finish(stage, "done", {"strain": pert.strain, "width_before": w0,
                                         "width_after": self.engine.box.width})
            return
        if pert.mode == "step" or pert.ramp_time == 0.0:
            frac = 1.0
        else:
            frac = min(1.0, (d.time - p.stage_t0) / pert.ramp_time)
        if pert.case == "gravity":
            p.g = g0 * (1.0 + (pert.factor - 1.0) * frac)
        elif pert.case == "shear":
            p.gx = pert.shear * g0 * frac
        else:                           # a point force, in mean disk weights
            disk, fx, fy = point_load(state, pert, g0)
            disk = p.point[0] if p.point is not None else disk
            p.point = [disk, fx * frac, fy * frac]
            self.engine.set_external(self._point_forces(state.n))
        self.engine.set_gravity(self._gravity())
        if frac >= 1.0:
            self._finish(stage, "done", {"gravity_before": g0, "gravity_after": p.g})

    def _finish(self, stage: str, status: str, info: dict):
        s, p = self.engine.state(), self.progress
        attrs = {"status": status, "steps": s.step - p.stage_step0,
                 "sim_time": s.time - p.stage_t0, "wall_time": p.wall - p.stage_wall0,
                 "gravity": p.g, "n_disks": s.n, **info}
        if (p.gx or 0.0) != 0.0:
            attrs["gravity_x"] = p.gx
        if p.point is not None:
            attrs.update(point_disk=int(p.point[0]), point_force_x=p.point[1],
                         point_force_y=p.point[2])
        p.results[stage] = attrs
        if stage in STORED:
            self.stored[STORED[stage]] = (s, attrs)
        last = stage == self.stages[-1] or status == "not_at_rest"
        p.stage = None if last else STAGES[STAGES.index(stage) + 1]
        p.stage_t0, p.stage_step0, p.held_since = s.time, s.step, None
        p.stage_wall0, p.g0 = p.wall, p.g
        if last:
            self.write("not_at_rest" if status == "not_at_rest" else "complete")


def case_start(run_path) -> tuple[Run, dict]:
    """(the run file ``run_path``, its stored "deposited" and "before" stages as the
    ``carry`` of a load case started from "before"); RunError without a "before" stage."""
    src = load_run(run_path)
    if "before" not in src.stages:
        raise RunError(f"{run_path}: no stage 'before'; run the protocol to rest first")
    return src, {k: (s.state, s.attrs) for k, s in src.stages.items()
                 if k in ("deposited", "before")}


def run_case(cfg: RunConfig, out, start: State, carry: dict, quiet: bool = False,
             lammps: dict | None = None, restart=None, point=None) -> Run:
    """Run (or reuse) the stages "perturb" and "relax_after" of ``cfg`` (its load case)
    from ``start`` into ``out``, the stages ``carry`` copied into the run file: natively,
    or with ``lammps`` (keyword arguments of :class:`diskpile.lammps.LammpsExperiment`) on
    LAMMPS from its ``restart`` file of ``start`` (``point``: the point load's disk and
    force, :func:`point_load`)."""
    kw: dict[str, Any] = dict(stages=("perturb", "relax_after"), start=start, carry=carry,
                              quiet=quiet)
    if lammps is None:
        return Experiment(cfg, out, **kw).run()
    from .lammps import LammpsExperiment

    return LammpsExperiment(cfg, out, restart_from=restart, point=point, **kw,
                            **lammps).run()


def point_load(state: State, perturb, g: float) -> tuple[int, float, float]:
    """The load case "point" on ``state`` under gravity ``g`` [m/s^2]: (the loaded disk,
    the highest top among the disks the vertical x = ``perturb.point_x`` W crosses;
    F_x, F_y [N], ``perturb.point_force_x`` and -``perturb.point_force`` mean disk
    weights)."""
    x0 = perturb.point_x * state.box.width
    dx = state.box.min_image(np.column_stack([state.pos[:, 0] - x0, np.zeros(state.n)]))[:, 0]
    top = np.where(np.abs(dx) < state.radius, state.pos[:, 1] + state.radius, -np.inf)
    weight = float(np.mean(state.mass)) * g
    return int(np.argmax(top)), perturb.point_force_x * weight, -perturb.point_force * weight


def summary(run: Run) -> str:
    """A one-screen summary of a run file."""
    lines = [f"run {run.path}: status {run.status}",
             f"  diskpile {run.provenance.get('diskpile_version')} "
             f"(commit {str(run.provenance.get('git_commit'))[:10]}), seed "
             f"{run.provenance.get('seed')}"]
    for stage, r in run.progress.get("results", {}).items():
        extra = ""
        if "unbalanced" in r:
            extra = (f", contacts {r['contacts']}, rattlers {r['rattlers']}, unbalanced "
                     f"{r['unbalanced']:.2e}, max speed {r['max_speed']:.2e} m/s")
        lines.append(f"  {stage:<11} {r['status']:<11} sim {r['sim_time']:.4f} s, "
                     f"{r['steps']:,} steps, wall {r['wall_time']:.1f} s, "
                     f"{r['n_disks']} disks{extra}")
    total = sum(r["wall_time"] for r in run.progress.get("results", {}).values())
    lines.append(f"  total wall time {total:.1f} s")
    return "\n".join(lines)
