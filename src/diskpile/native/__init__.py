"""The native engine: diskpile's own numba DEM of disks.

Room: the native engine: everything that steps a State on this machine, nothing else.
Imports ``native.engine``.
"""

from .engine import BlowUpError, Engine

__all__ = ["BlowUpError", "Engine"]
