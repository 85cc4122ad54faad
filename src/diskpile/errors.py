"""The base class of every error diskpile reports to a user as one line, and the stop of a
run by a signal.

Room: the base error class and the stop by a signal. Imports nothing of diskpile.
"""

from __future__ import annotations

import signal
from pathlib import Path


class DiskpileError(Exception):
    """An error whose message is one line that names the offending input."""


class Interrupted(KeyboardInterrupt):
    """A run stopped by a signal after writing a checkpoint (resume by running it again).

    Attributes: signum (the signal), path (the run file), step (the step it holds)."""

    def __init__(self, signum: int, path: Path, step: int):
        super().__init__(f"stopped by {signal.Signals(signum).name} at step {step}; "
                         f"{path} holds that state: run the same command again to resume")
        self.signum, self.path, self.step = signum, path, step

    def __reduce__(self):          # picklable across the ensemble's worker processes
        return Interrupted, (self.signum, self.path, self.step)
