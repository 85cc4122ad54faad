"""Run control shared by every backend: the run folder's lock, the stop signals and the
name of the run file.

Room: process-level control of one run (the folder lock, the stop signals), for every
backend. Imports ``errors``.
"""

from __future__ import annotations

import contextlib
import fcntl
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from .errors import DiskpileError

#: the run file inside a run folder
RUN_FILE = "run.h5"


class RunError(DiskpileError):
    """The protocol cannot start or continue (one-line message)."""


class RunLock:
    """An exclusive lock on a run folder (released by the OS if the process dies); a
    second holder gets a :class:`RunError` naming the folder."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / ".lock"

    def __enter__(self):
        self.fh = open(self.path, "w")
        try:
            fcntl.flock(self.fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            raise RunError(f"{self.path.parent}: another diskpile run is using this folder")
        return self

    def __exit__(self, *exc):
        fcntl.flock(self.fh, fcntl.LOCK_UN)
        self.fh.close()


@contextlib.contextmanager
def stop_on_signals() -> Iterator[list[int]]:
    """Within: SIGINT and SIGTERM append their number to the yielded list instead of
    stopping the process (a second SIGINT interrupts at once); in threads other than the
    main one (where handlers cannot be set) the list stays empty."""
    stop: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(signum, frame):
        if stop and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.append(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)
