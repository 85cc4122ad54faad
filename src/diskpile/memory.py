"""Will a pile fit in this machine's memory? The estimate a run is refused by, before it
allocates anything.

A native run holds the engine's arrays and its Verlet neighbour list (measured: 0.79 kB a
disk, the growth of the peak resident memory of an engine stepping a dense packing from
10^4 to 9 x 10^4 disks) and the protocol's stored states ("deposited", "before",
"after" and the current one, each the state's 15 per-disk columns and its contacts:
~0.35 kB a disk); :data:`BYTES_PER_DISK` rounds the sum up to 2.5 kB, and
:data:`BYTES_BASE` is the interpreter with numpy, numba and h5py loaded (~200 MB).

Room: the memory estimate of a run and the refusal of a pile that cannot fit. Imports
``config``.
"""

from __future__ import annotations

import os

from .config import ConfigError, RunConfig

__all__ = ["BYTES_BASE", "BYTES_PER_DISK", "available", "check", "needed"]

#: memory a disk needs in a native run [bytes] (module docstring)
BYTES_PER_DISK = 2500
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
