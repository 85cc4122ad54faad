"""Run the paper's whole protocol: deposit, relax, change gravity, relax again.

  diskpile run CONFIG --out DIR [--quiet] [--threads N] [--backend lammps [--np N]]

Writes DIR/run.h5 (checkpointed every output.checkpoint_every steps). Started again with
the same CONFIG and DIR, it resumes an interrupted run from its last checkpoint; a
finished run is only summarised. Exit status 0 at rest, 1 when a relaxation ends
"not at rest", 2 on bad input or a failed write (the last checkpoint is kept). SIGINT
(Ctrl-C) or SIGTERM stops it at the next check after a checkpoint of that moment: exit
130 or 143; resume by running it again.
With --backend lammps the protocol runs on LAMMPS (``mpirun -np N lmp``, or
--lammps-command) in DIR/lammps/ and is stored in the same DIR/run.h5 (docs/lammps.md);
an interrupted LAMMPS run resumes after the last stage it saved (the deposition, or a
relaxation that came to rest).

Room: the ``diskpile run`` subcommand (arguments and one library call). Imports
``cli.main``, ``config``, ``lammps``, ``protocol``, ``runfile``.
"""

from __future__ import annotations

import argparse
import dataclasses

from typing import TYPE_CHECKING

if TYPE_CHECKING:   # the library (numpy, h5py) loads when a command runs, not for --help
    from diskpile.config import RunConfig
    from diskpile.runfile import Run

__all__ = ["add_arguments", "add_backend", "backend_options", "execute", "run",
           "with_threads"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """CONFIG, --out, the shared options and the backend."""
    parser.add_argument("config", help="TOML run configuration")
    add_common(parser)
    add_backend(parser)


def add_backend(parser: argparse.ArgumentParser) -> None:
    """--backend, --np, --lammps-command."""
    parser.add_argument("--backend", choices=("native", "lammps"), default="native",
                        help="engine: the numba engine (default) or LAMMPS")
    parser.add_argument("--np", type=int, default=1,
                        help="MPI ranks of the LAMMPS backend (default 1)")
    parser.add_argument("--lammps-command", default=None,
                        help="LAMMPS launcher, e.g. 'srun lmp' or 'mpirun -np {np} lmp' "
                             "(default: mpirun -np N lmp of this environment)")


def backend_options(args: argparse.Namespace) -> dict | None:
    """Keyword arguments of :class:`diskpile.lammps.LammpsExperiment` (None: native)."""
    from diskpile.cli.main import CLIError

    if args.np < 1:
        raise CLIError(f"--np must be >= 1, got {args.np}")
    if args.backend == "native":
        return None
    return {"np_": args.np, "command": args.lammps_command}


def add_common(parser: argparse.ArgumentParser) -> None:
    """--out, --quiet, --threads (shared by the stage commands)."""
    parser.add_argument("--out", required=True, help="run folder (created; holds run.h5)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--threads", type=int, default=None,
                        help="engine threads (overrides integration.threads)")


def with_threads(cfg: RunConfig, threads: int | None) -> RunConfig:
    """``cfg`` with ``integration.threads`` replaced when ``threads`` is given."""
    if threads is None:
        return cfg
    return dataclasses.replace(
        cfg, integration=dataclasses.replace(cfg.integration, threads=threads))


def execute(experiment) -> int:
    """Run an :class:`~diskpile.protocol.Experiment`, print its summary, return the exit
    status (1 when a stage ended not at rest)."""
    from diskpile.protocol import summary

    outcome = experiment.run()
    print(summary(outcome))
    return 1 if outcome.status == "not_at_rest" else 0


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile run``."""
    from diskpile.config import load
    from diskpile.protocol import Experiment

    cfg = with_threads(load(args.config), args.threads)
    lammps = backend_options(args)
    if lammps is not None:
        from diskpile.lammps import LammpsExperiment

        return execute(LammpsExperiment(cfg, args.out, quiet=args.quiet, **lammps))
    return execute(Experiment(cfg, args.out, quiet=args.quiet))


def source_stage(run_file: Run, name: str | None, default: str):
    """The stored stage ``name`` (or ``default``, else the last one) of a run file."""
    from diskpile.cli.main import CLIError

    if not run_file.stages:
        raise CLIError(f"{run_file.path}: holds no stored stage")
    pick = name or (default if default in run_file.stages else list(run_file.stages)[-1])
    if pick not in run_file.stages:
        raise CLIError(f"{run_file.path}: no stage {pick!r}; it has "
                       f"{', '.join(run_file.stages)}")
    return pick, run_file.stages[pick]
