"""Run the protocol on LAMMPS and store it as a diskpile run file.

``LammpsExperiment(cfg, out).run()`` writes the data files and the deck into
``out/lammps/``, runs ``mpirun -np N lmp -in in.diskpile`` there, follows the ``@`` lines
the deck prints (one per check: a tqdm bar per stage and the diagnostics), converts the
stage dumps into States and writes ``out/run.h5`` with the stages, attributes and
diagnostics the native :class:`diskpile.protocol.Experiment` writes, so ``diskpile
analyse``, ``theory``, ``report`` and ``export`` read it unchanged. A finished run in the
folder is reused. An interrupted one resumes: the deck writes a LAMMPS restart file at
the end of the deposition and of a relaxation that came to rest, and the runner keeps
what it has read so far in ``out/lammps/progress.json`` (written atomically at each of
them), so a second call runs only the stages after the last one saved. A resumed LAMMPS
run is not bit for bit the uninterrupted one (its first force evaluation uses full-step
velocities, LAMMPS's read_restart documentation), unlike a native resume.

Room: the protocol run by LAMMPS: the deck, the process, its progress and the run file.
Imports ``config``, ``errors``, ``lammps.deck``, ``lammps.dump``, ``relax``, ``runctl``,
``runfile``, ``stages``, ``state``.
"""

from __future__ import annotations

import collections
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import config as config_mod
from ..config import RunConfig
from ..errors import DiskpileError, Interrupted
from ..runfile import Run, atomic_write_text, load_run, write_run
from ..runctl import RUN_FILE, RunError, RunLock, stop_on_signals
from ..stages import STAGES, STORED, checked_stages
from ..relax import rest_criteria
from ..state import State
from .deck import DECK, LOG, Deck
from .dump import to_state

INSTALL_HINT = 'pip install "diskpile[lammps]"'
#: what the runner has read of an unfinished run (see the module docstring)
PROGRESS = "progress.json"
#: the columns of a check line "@ stage step time layer kinetic max_speed unbalanced
#: contacts base_contacts gravity potential carrying_max_speed" (the last, the speed the
#: rest rule bounds, is shown in the progress bar only)
CHECK_FIELDS = ("step", "time", "layer", "kinetic", "max_speed", "unbalanced", "contacts",
                "base_contacts", "gravity", "potential")
#: the diagnostics the runner keeps per check: the check line's fields and the stage
DIAG_KEYS = CHECK_FIELDS + ("stage",)


class LammpsError(DiskpileError, RuntimeError):
    """LAMMPS is missing or failed (one line naming the run folder and its log)."""


def command_line(np_: int = 1, command: str | None = None) -> list[str]:
    """The LAMMPS launcher as an argument list (the deck's arguments are appended).

    Args:
        np_: MPI ranks, >= 1.
        command: a launcher such as ``"srun lmp"`` or ``"mpirun -np {np} lmp -sf omp"``
            (``{np}`` is replaced); default: ``mpirun -np N lmp`` from this Python's
            environment (``pip install "diskpile[lammps]"``), else from PATH.

    Raises:
        LammpsError: the launcher is not found.
    """
    if np_ < 1:
        raise ValueError(f"the number of MPI ranks must be >= 1, got {np_}")
    if command is None:
        here = Path(sys.executable).parent
        found = [str(here / p) if (here / p).exists() else shutil.which(p)
                 for p in ("mpirun", "lmp")]
        if None in found:
            raise LammpsError(f"LAMMPS not found (no {'mpirun' if found[0] is None else 'lmp'}"
                              f" beside {sys.executable} or on PATH): {INSTALL_HINT}")
        return [found[0], "-np", str(np_), found[1]]  # type: ignore[list-item]  # None raised
    parts = shlex.split(command.replace("{np}", str(np_)))
    if not parts or shutil.which(parts[0]) is None:
        raise LammpsError(f"LAMMPS launcher {command!r} not found: {INSTALL_HINT}")
    return parts


def _log_tail(folder: Path, screen: collections.deque) -> str:
    """The ERROR lines of log.lammps, else its (or the screen's) last lines, as one line."""
    log = folder / LOG
    lines = log.read_text(errors="replace").splitlines() if log.exists() else []
    errors = [ln for ln in lines if "ERROR" in ln]
    tail = errors[-2:] or [ln for ln in (lines or list(screen)) if ln.strip()][-3:]
    return " | ".join(ln.strip() for ln in tail) or "no output"


class LammpsExperiment:
    """The protocol of :class:`diskpile.protocol.Experiment` run by LAMMPS.

    Args:
        cfg: the run configuration.
        out: run folder (created); the run file is ``out/run.h5``, LAMMPS's files go to
            ``out/lammps/``.
        stages: consecutive stages of :data:`diskpile.protocol.STAGES`.
        start: the State to start from when deposition is skipped (its tangential springs
            are not carried over: LAMMPS cannot load contact history).
        np_: MPI ranks; command: the launcher (see :func:`command_line`).
        quiet: no progress bars.
        carry: stored stages (name -> (State, attrs)) copied into the new run file (as
            :class:`diskpile.protocol.Experiment`).
        restart_from: a LAMMPS restart file of ``start`` (a LAMMPS run's
            ``lammps/stage_before.restart``) to continue from, contact history included:
            it is copied into the folder and the deck reads it instead of ``start``'s data
            (the load cases of :mod:`diskpile.anisotropy` and :mod:`diskpile.pointload`).
        point: (disk, F_x, F_y [N]) of the load case "point".
    """

    def __init__(self, cfg: RunConfig, out, stages=STAGES, start: State | None = None,
                 np_: int = 1, command: str | None = None, quiet: bool = False,
                 carry: dict | None = None, restart_from=None, point: tuple | None = None):
        self.cfg = cfg
        self.out = Path(out)
        self.stages = checked_stages(stages, start)
        self.start = start
        self.carry = dict(carry or {})
        self.restart_from = None if restart_from is None else Path(restart_from)
        self.point = point
        self.np = int(np_)
        self.command = command
        self.quiet = quiet
        self.toml = config_mod.dumps(cfg)
        self.folder = self.out / "lammps"

    @property
    def path(self) -> Path:
        """The run file."""
        return self.out / RUN_FILE

    def run(self) -> Run:
        """Run the protocol on LAMMPS (or read back a finished run); returns the run
        file's contents.

        Raises:
            LammpsError: LAMMPS missing, or it failed (naming the folder and its log).
            RunError: the folder holds another run.
        """
        cmd = command_line(self.np, self.command)
        self.out.mkdir(parents=True, exist_ok=True)
        with RunLock(self.out):
            if self.path.exists():
                old = load_run(self.path)
                if not config_mod.same_config(old.config, self.cfg) or \
                        old.progress.get("backend") != "lammps":
                    raise RunError(f"{self.out}: holds a run of a different configuration "
                                   "or engine; use another --out folder")
                if old.status != "running":
                    return old
            done = self._resume_point()
            marks: dict
            diag: dict
            if done is None and self.restart_from is not None:
                marks, diag = {}, {k: [] for k in DIAG_KEYS}
                self.folder.mkdir(parents=True, exist_ok=True)
                name = Deck.restart_file("relax")
                shutil.copyfile(self.restart_from, self.folder / (name + ".part"))
                (self.folder / (name + ".part")).replace(self.folder / name)
                deck = Deck(self.cfg, self.folder, self.stages, self.start, restart=name,
                            point=self.point)
            elif done is None:
                marks, diag = {}, {k: [] for k in DIAG_KEYS}
                deck = Deck(self.cfg, self.folder, self.stages, self.start, point=self.point)
            else:
                stage, marks, diag = done
                deck = Deck(self.cfg, self.folder,
                            self.stages[self.stages.index(stage) + 1:], self.start,
                            restart=Deck.restart_file(stage), point=self.point)
            deck.write()
            self._execute(cmd + ["-in", DECK, "-log", LOG, "-nonbuf"], deck, marks, diag)
            self._store(cmd, marks, diag, deck)
            return load_run(self.path)

    def _load_attrs(self) -> dict:
        """The stage attributes of a shear or point load, as the native protocol sets
        them (``gravity_x``; ``point_disk``, ``point_force_x``, ``point_force_y``)."""
        p = self.cfg.perturb
        if p.case == "shear":
            return {"gravity_x": p.shear * self.cfg.gravity.g}
        if p.case == "point" and self.point is not None:
            disk, fx, fy = self.point
            return {"point_disk": int(disk), "point_force_x": float(fx),
                    "point_force_y": float(fy)}
        return {}

    def _resume_point(self):
        """(the last stage saved, its marks and diagnostics up to it) of an interrupted
        run of this configuration in the folder, or None (then it starts afresh)."""
        path = self.folder / PROGRESS
        if not path.exists():
            return None
        try:
            old = json.loads(path.read_text())
            same = config_mod.same_config(old["config"], self.cfg) and \
                tuple(old["stages"]) == self.stages
            if same:
                saved = [s for s in old["saved"]
                         if (self.folder / Deck.restart_file(s)).exists()]
                if not saved or saved[-1] == self.stages[-1]:
                    return None
                stage = saved[-1]
                last = self.stages.index(stage)
                marks = {k: dict(v) for k, v in old["marks"].items()
                         if self.stages.index(k) <= last}
                keep = sum(1 for st in old["diag"]["stage"] if st <= STAGES.index(stage))
                diag = {k: list(old["diag"][k][:keep]) for k in DIAG_KEYS}
        except (OSError, ValueError, KeyError, TypeError, AttributeError,
                DiskpileError) as exc:
            raise RunError(f"{path}: unreadable ({type(exc).__name__}: {exc}); remove it "
                           "to start the LAMMPS run afresh") from None
        if not same:
            raise RunError(f"{self.out}: holds an unfinished LAMMPS run of a different "
                           "configuration or stages; use another --out folder")
        return stage, marks, diag

    def _save_progress(self, marks: dict, diag: dict, saved: list):
        atomic_write_text(self.folder / PROGRESS, json.dumps(
            {"config": self.toml, "stages": list(self.stages), "saved": saved,
             "marks": marks, "diag": diag}))

    # -- running ------------------------------------------------------------------------
    def _execute(self, cmd: list[str], deck: Deck, marks: dict, diag: dict):
        """Run LAMMPS, following its ``@`` lines, adding to the stage ``marks`` and the
        diagnostics ``diag`` of the stages before (empty for a fresh run)."""
        # a resumed run's marks are those of the stages up to the one it resumes from,
        # each of them saved (perturb, the one stage without a restart, is never the last)
        saved = list(marks)
        screen: collections.deque = collections.deque(maxlen=20)
        # wall times continue those of the stages already done
        done_wall = max((m["wall"] for m in marks.values()), default=0.0)
        wall0 = time.perf_counter() - done_wall
        try:
            proc = subprocess.Popen(cmd, cwd=self.folder, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True, bufsize=1,
                                    start_new_session=True)
        except OSError as exc:
            raise LammpsError(f"{self.folder}: cannot start LAMMPS ({cmd[0]}: "
                              f"{exc.strerror}): {INSTALL_HINT}") from None
        try:
            with stop_on_signals() as stop:
                ended = self._follow(proc, deck, marks, diag, saved, screen, stop, wall0)
            rc = proc.wait()
        except BaseException:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait()
            raise
        if rc != 0 or not ended:
            raise LammpsError(f"LAMMPS failed in {self.folder} (exit status {rc}): "
                              f"{_log_tail(self.folder, screen)}")

    def _follow(self, proc, deck: Deck, marks: dict, diag: dict, saved: list, screen,
                stop: list, wall0: float) -> bool:
        """Read LAMMPS's output line by line into ``marks``, ``diag`` and the progress
        bar until it ends; returns whether the deck printed its end. A stop signal
        (``stop``, :func:`diskpile.runctl.stop_on_signals`) raises
        :class:`~diskpile.errors.Interrupted` at the next line, the run resumable from its
        last saved stage."""
        bar, ended = None, False
        try:
            for line in proc.stdout:
                if stop:
                    step = int(diag["step"][-1]) if diag["step"] else 0
                    raise Interrupted(stop[0], self.folder / PROGRESS, step)
                screen.append(line.rstrip())
                word = line.split()
                if not word or not word[0].startswith("@"):
                    continue
                if word[0] == "@" and len(word) == 3 + len(CHECK_FIELDS):
                    stage = word[1]
                    if bar is None:
                        bar = tqdm(total=deck.n_layers if stage == "deposit" else None,
                                   desc=f"{stage:>11}", disable=self.quiet,
                                   unit="layer" if stage == "deposit" else "check",
                                   dynamic_ncols=True)
                    values = [float(v) for v in word[2:-1]]
                    for k, v in zip(CHECK_FIELDS, values):
                        diag[k].append(v)
                    diag["stage"].append(STAGES.index(stage))
                    d = dict(zip(CHECK_FIELDS, values))
                    bar.update(int(d["layer"]) - bar.n if stage == "deposit" else 1)
                    rest = f", carrying max {float(word[-1]):.2e} m/s" \
                        if stage in ("relax", "relax_after") else ""
                    bar.set_postfix_str(f"t={d['time']:.4f} s, unbalanced "
                                        f"{d['unbalanced']:.2e}, KE {d['kinetic']:.2e} J"
                                        + rest, refresh=False)
                elif word[0] == "@stage":
                    _, stage, status, step, t, g = word
                    marks[stage] = {"status": status, "step": int(step), "time": float(t),
                                    "gravity": float(g), "wall": time.perf_counter() - wall0}
                    if bar is not None:
                        bar.close()
                        bar = None
                elif word[0] == "@saved":
                    saved.append(word[1])
                    self._save_progress(marks, diag, saved)
                elif word[0] == "@end":
                    ended = True
        finally:
            if bar is not None:
                bar.close()
        return ended

    # -- the run file -------------------------------------------------------------------
    def _store(self, cmd: list[str], marks: dict, diag: dict, deck: Deck):
        cfg = self.cfg
        law = cfg.contact_law()
        # LAMMPS counts steps and time from its data file, or on from a restart's
        # (the ignores: a run not fresh, or one from a restart, has a start state)
        fresh = self.start is None or self.restart_from is not None
        t0 = 0.0 if fresh else self.start.time  # type: ignore[union-attr]
        s0 = 0 if fresh else self.start.step  # type: ignore[union-attr]
        prev = {"step": 0, "time": 0.0, "wall": 0.0, "gravity": deck.g0}
        if self.restart_from is not None:
            prev.update(step=self.start.step, time=self.start.time)  # type: ignore[union-attr]
        load = self._load_attrs()
        results, stored = {}, dict(self.carry)
        n_disks = cfg.particles.n if self.start is None else self.start.n
        for stage in self.stages:
            if stage not in marks:
                break
            m = marks[stage]
            attrs = {"status": m["status"], "steps": m["step"] - prev["step"],
                     "sim_time": m["time"] - prev["time"], "wall_time": m["wall"] - prev["wall"],
                     "gravity": m["gravity"], "n_disks": n_disks, "backend": "lammps"}
            if stage in STORED:
                name = STORED[stage]
                state = to_state(self.folder / f"stage_{name}.atoms",
                                 self.folder / f"stage_{name}.contacts", cfg.box_width, law,
                                 cfg.skin, t0 + m["time"], s0 + m["step"])
                if stage == "deposit":
                    attrs["layers"] = deck.n_layers
                else:
                    attrs.update(rest_criteria(state, cfg.relax).as_dict())
                stored[name] = (state, attrs)
            else:
                attrs.update(gravity_before=prev["gravity"], gravity_after=m["gravity"])
            if stage in ("perturb", "relax_after"):
                attrs.update(load)
            results[stage] = attrs
            prev = m
        not_at_rest = any(r["status"] == "not_at_rest" for r in results.values())
        progress = {"stage": None, "backend": "lammps", "np": self.np,
                    "command": shlex.join(cmd), "g": prev["gravity"], "results": results}
        arrays = {k: np.asarray(v, dtype=np.int64 if k in ("step", "stage") else float)
                  for k, v in diag.items()}
        arrays["step"] = arrays["step"] + s0
        arrays["time"] = arrays["time"] + t0
        write_run(self.path, status="not_at_rest" if not_at_rest else "complete",
                  config=self.toml, seed=cfg.seed, progress=progress, stages=stored,
                  diagnostics=arrays)
        # the run file now holds it all: a later call reuses it, or starts afresh
        (self.folder / PROGRESS).unlink(missing_ok=True)
