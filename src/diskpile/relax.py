"""The rule for "at rest": criteria on the force-carrying disks, rattlers counted apart.

A disk is a *rattler* when it carries fewer than ``rattler_contacts`` force-carrying
contacts (the base counts as one). Rattlers cannot be in a stable equilibrium (on a flat
frictionless-in-rolling base a lone disk may roll forever), so they are excluded from the
criteria, counted, and their largest speed is reported.

Room: the rule for at rest. Imports ``config``, ``contacts``, ``state``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from . import contacts
from .config import RelaxConfig
from .state import State


@dataclass(frozen=True)
class RestCriteria:
    """The quantities the rule tests, at one instant.

    Attributes:
        unbalanced: mean |net force| over force-carrying disks / mean |contact force| [-].
        max_speed: largest speed of a force-carrying disk [m/s].
        fast: force-carrying disks at or above ``relax.max_speed`` of the rule
            :func:`rest_criteria` was given; carrying: their number.
        kinetic_per_disk: their mean kinetic energy, translation + rotation [J].
        rattlers: number of rattlers.
        rattler_max_speed: largest rattler speed [m/s] (0 without rattlers).
        contacts: force-carrying contacts, base included.
    """

    unbalanced: float
    max_speed: float
    kinetic_per_disk: float
    rattlers: int
    rattler_max_speed: float
    contacts: int
    fast: int
    carrying: int

    def satisfied(self, rule: RelaxConfig) -> bool:
        """True when every bound of ``rule`` holds (NaN never satisfies); the speeds are
        bounded through ``fast``, so the criteria must come from :func:`rest_criteria`
        with the same rule."""
        speeds = self.max_speed < rule.max_speed if rule.fast_fraction == 0 else \
            self.fast <= rule.fast_fraction * self.carrying
        return bool(self.unbalanced < rule.unbalanced and speeds
                    and self.kinetic_per_disk < rule.kinetic_per_disk)

    def as_dict(self) -> dict:
        """Plain dict (for files and summaries)."""
        return asdict(self)


def rest_criteria(state: State, rule: RelaxConfig = RelaxConfig()) -> RestCriteria:
    """Evaluate the rest criteria of a State (whose contacts are those of its last step)
    for ``rule`` (its ``rattler_contacts`` and ``max_speed``)."""
    k = contacts.contacts_per_disk(state)
    rattler = k < rule.rattler_contacts
    carrying = ~rattler
    speed = np.hypot(state.vel[:, 0], state.vel[:, 1])
    fmag = contacts.contact_force_magnitudes(state)
    if carrying.any() and fmag.size:
        unbalanced = contacts.unbalanced(state, carrying, fmag)
        kin = 0.5 * (state.mass * speed**2 + state.inertia * state.omega**2)
        max_speed = float(speed[carrying].max())
        kinetic = float(kin[carrying].mean())
    else:
        unbalanced = max_speed = kinetic = float("nan")
    return RestCriteria(unbalanced=unbalanced, max_speed=max_speed, kinetic_per_disk=kinetic,
                        rattlers=int(rattler.sum()),
                        rattler_max_speed=float(speed[rattler].max()) if rattler.any() else 0.0,
                        contacts=int(fmag.size),
                        fast=int(np.sum(speed[carrying] >= rule.max_speed)),
                        carrying=int(carrying.sum()))
