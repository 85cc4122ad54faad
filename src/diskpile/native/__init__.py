"""The native engine: diskpile's own numba DEM of disks.

Room: everything that steps a :class:`~diskpile.state.State` on this machine and nothing
else (the protocol, measurement and the other backends sit outside). Modules, lowest
first: :mod:`._jit` (numba options, the exact FMA), :mod:`.contact` (the contact law of
one contact), :mod:`.layout` (the packed records and pair arrays), :mod:`.neighbors`
(the cell-list Verlet list and its life cycle), :mod:`.loop` (the step loop) and
:mod:`.engine` (:class:`Engine`, the one class that moves between Python objects and the
kernels). Imports from the rest of diskpile: only ``state``, ``box``, ``law``,
``errors`` and ``diagnostics``.
"""

from .engine import BlowUpError, Engine

__all__ = ["BlowUpError", "Engine"]
