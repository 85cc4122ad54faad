"""Run only the deposition stage of a configuration.

  diskpile deposit CONFIG --out DIR [--quiet] [--threads N]

Writes DIR/run.h5 with the stage "deposited" (resumable like ``diskpile run``).

Room: the ``diskpile deposit`` subcommand (arguments and one library call). Imports
``cli.run``, ``config``, ``protocol``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.run import add_arguments as _add_arguments
from diskpile.cli.run import execute, with_threads

__all__ = ["add_arguments", "run"]

add_arguments = _add_arguments


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile deposit``."""
    from diskpile.config import load
    from diskpile.protocol import Experiment

    cfg = with_threads(load(args.config), args.threads)
    return execute(Experiment(cfg, args.out, stages=("deposit",), quiet=args.quiet))
