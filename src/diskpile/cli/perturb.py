"""Change gravity on a stored state at rest and relax again.

  diskpile perturb RUN.h5 --out DIR [--stage NAME] [--quiet] [--threads N]

Takes stage NAME (default "before") of RUN.h5, applies the run's [perturb] gravity change
(factor, step or ramp), relaxes to rest and writes DIR/run.h5 with the input's stages plus
"after".

Room: the ``diskpile perturb`` subcommand (arguments and one library call). Imports
``cli.relax``, ``cli.run``.
"""

from __future__ import annotations

import argparse

from diskpile.cli.relax import add_arguments as _add_arguments

__all__ = ["add_arguments", "run"]

add_arguments = _add_arguments


def run(args: argparse.Namespace) -> int:
    """Execute ``diskpile perturb``."""
    from diskpile.cli.relax import start_stage
    from diskpile.cli.run import execute

    return execute(start_stage(args, ("perturb", "relax_after"), "before"))
