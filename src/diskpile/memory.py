"""Will a pile fit in this machine's memory? The estimate a run is refused by, before it
allocates anything.

A native run holds the engine's arrays and its Verlet neighbour list, the protocol's stored
states ("deposited", "before", "after" and the current one) and, while it writes a
checkpoint, the run file's buffers. Measured on the whole protocol of 10^5 disks on 2
threads (``benchmarks/native_scale.py``, BENCHMARKS.md): a peak resident memory of 638 MB,
i.e. 4.4 kB a disk above the interpreter; :data:`BYTES_PER_DISK` rounds it up to 5 kB (an
engine stepping alone grows by 0.79 kB a disk), and :data:`BYTES_BASE` is the interpreter
with numpy, numba and h5py loaded (~200 MB). The analysis of a run needs more, ~20 kB a
disk (2.0 GB for 10^5 disks: the tessellation and the frozen network's sparse solve).

Room: the memory estimate of a run and the refusal of a pile that cannot fit. Imports
``config``.
"""

from __future__ import annotations

import os

from .config import ConfigError, RunConfig

__all__ = ["BYTES_BASE", "BYTES_PER_DISK", "available", "check", "needed"]

#: memory a disk needs in a native run [bytes] (module docstring)
BYTES_PER_DISK = 5000
#: memory a run needs whatever its size [bytes]
BYTES_BASE = 200 * 2**20


def needed(n: int) -> int:
    """Memory a native run of ``n`` disks needs [bytes]."""
    return BYTES_BASE + BYTES_PER_DISK * int(n)


def available() -> int | None:
    """Memory available to a new process [bytes]: MemAvailable of /proc/meminfo (Linux),
    else the physical memory; None where neither can be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (OSError, ValueError, AttributeError):
        return None


def _size(b: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if b < 1000 or unit == "PB":
            return f"{b:.3g} {unit}"
        b /= 1000
    raise AssertionError("unreachable")


def check(cfg: RunConfig, have: int | None = None) -> None:
    """Raise :class:`ConfigError` naming ``particles.n`` when a run of ``cfg`` needs more
    memory than is available (``have`` [bytes], default :func:`available`)."""
    have = available() if have is None else have
    need = needed(cfg.particles.n)
    if have is not None and need > have:
        raise ConfigError(f"particles.n = {cfg.particles.n}: a run needs about {_size(need)} "
                          f"of memory ({BYTES_PER_DISK} B a disk + {_size(BYTES_BASE)}), "
                          f"{_size(have)} is available here")
