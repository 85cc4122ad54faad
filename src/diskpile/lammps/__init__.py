"""The LAMMPS backend: the paper's protocol on an MPI engine, stored as a diskpile run.

* :mod:`.deck` writes the LAMMPS data files and the input deck (the protocol in LAMMPS's
  script language, with the contact law of :mod:`diskpile.law` as ``pair_style granular``);
* :mod:`.runner` runs ``mpirun -np N lmp -in deck``, follows its progress and writes
  ``run.h5``;
* :mod:`.dump` turns the stage dumps back into :class:`diskpile.state.State` objects.

``docs/lammps.md`` has the parameter mapping, the remaining differences and the
cross-validation against the native engine. Install LAMMPS with
``pip install "diskpile[lammps]"``.

Room: the LAMMPS backend. Imports ``lammps.deck``, ``lammps.dump``, ``lammps.runner``.
"""

from .deck import Deck, DeckError
from .dump import DumpError, read_dump, to_state
from .runner import LammpsError, LammpsExperiment, command_line

__all__ = ["Deck", "DeckError", "DumpError", "LammpsError", "LammpsExperiment",
           "command_line", "read_dump", "to_state"]
