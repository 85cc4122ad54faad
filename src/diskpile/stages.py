"""The protocol's stages as objects every backend shares: what each is, in which order,
and which state it stores at its end.

The native protocol (:mod:`diskpile.protocol`) checks each stage with its own code and the
LAMMPS deck (:mod:`diskpile.lammps.deck`) renders each in LAMMPS script; both dispatch on
the stage's type (:class:`Deposit`, :class:`Relax`, :class:`Perturb`), never on a name.

Room: the protocol's stages as declarations every backend dispatches on. Imports nothing
of diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    """One stage of the protocol.

    Attributes:
        name: its name in run files, progress records and on the command line.
        stored: the name of the state stored at its end, or None.
        unit: what its progress bar counts ("layer" or "check").
    """

    name: str
    stored: str | None = None
    unit: str = "check"


class Deposit(Stage):
    """Release layer after layer, each when the pile has nearly settled (max speed below
    ``deposition.settle_speed``) or ``deposition.max_layer_time`` has passed; a lattice is
    placed whole, as one layer."""


class Relax(Stage):
    """Step until the rest criteria (:func:`diskpile.relax.rest_criteria`) hold for
    ``relax.hold_time``; past ``relax.max_time`` the run ends "not_at_rest"."""


class Perturb(Stage):
    """Apply the load case of ``[perturb]``: gravity times a factor, a horizontal body
    force, an affine lateral strain or a point force, at once or as a linear ramp."""


DEPOSIT = Deposit("deposit", "deposited", "layer")
RELAX = Relax("relax", "before")
PERTURB = Perturb("perturb")
RELAX_AFTER = Relax("relax_after", "after")
#: the protocol, in order
PROTOCOL: tuple[Stage, ...] = (DEPOSIT, RELAX, PERTURB, RELAX_AFTER)
#: the stage names, in order
STAGES = tuple(s.name for s in PROTOCOL)
#: stage name -> the state stored at its end
STORED = {s.name: s.stored for s in PROTOCOL if s.stored is not None}
BY_NAME = {s.name: s for s in PROTOCOL}


def checked_stages(stages, start) -> tuple[str, ...]:
    """``stages`` (names) as a tuple, checked: consecutive names of :data:`STAGES`, and a
    start state given when deposition is skipped (raises ValueError)."""
    stages = tuple(stages)
    if not stages or stages[0] not in STAGES \
            or stages != STAGES[STAGES.index(stages[0]):][:len(stages)]:
        raise ValueError(f"stages must be consecutive in {STAGES}, got {stages}")
    if stages[0] != "deposit" and start is None:
        raise ValueError("a start state is needed when deposition is skipped")
    return stages
