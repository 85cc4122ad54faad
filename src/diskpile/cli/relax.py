"""Relax a stored state of a run file to rest.

  diskpile relax RUN.h5 --out DIR [--stage NAME] [--quiet] [--threads N]

Takes stage NAME (default "deposited", else the last one) of RUN.h5 with the run's own
configuration, relaxes it under the [relax] rule, and writes DIR/run.h5 with the input's
stages plus "before".

Room: the ``diskpile relax`` subcommand (arguments and one library call). Imports
``cli.run``, ``config``, ``protocol``, ``runfile``.
"""

from __future__ import annotations

import argparse

__all__ = ["add_arguments", "run", "start_stage"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """RUN, --stage and the shared options."""
    from diskpile.cli.run import add_common

    parser.add_argument("run_file", metavar="RUN.h5", help="a diskpile run file")
    parser.add_argument("--stage", default=None, help="stored stage to start from")
    add_common(parser)


def start_stage(args, stages, default):
    """Build the :class:`~diskpile.protocol.Experiment` running ``stages`` from the chosen
    stored stage of ``args.run_file``."""
    from diskpile.cli.run import source_stage, with_threads
    from diskpile.config import loads
    from diskpile.runfile import load_run
    from diskpile.protocol import Experiment

    src = load_run(args.run_file)
    _, stage = source_stage(src, args.stage, default)
    cfg = with_threads(loads(src.config), args.threads)
    carry = {k: (s.state, s.attrs) for k, s in src.stages.items()}
    return Experiment(cfg, args.out, stages=stages, start=stage.state, carry=carry,
                      quiet=args.quiet)


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile relax``."""
    from diskpile.cli.run import execute

    return execute(start_stage(args, ("relax",), "deposited"))
