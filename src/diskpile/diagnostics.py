"""Whole-pile diagnostics of a State at one instant: energies, speeds, contacts, the
unbalanced force. The protocol records them at every check, whatever engine ran.

Room: whole-pile diagnostics of a State at one instant, whatever engine ran. Imports
``contacts``, ``law``, ``state``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import contacts
from .law import ContactLaw
from .state import State


@dataclass(frozen=True)
class Diagnostics:
    """Whole-pile diagnostics at one instant.

    Attributes:
        step: steps taken; time: simulated time [s].
        kinetic: translational + rotational kinetic energy [J].
        elastic: energy stored in the normal and tangential springs [J].
        potential: gravitational energy sum m g y [J] (0 in a y-periodic box).
        max_speed: largest disk speed [m/s].
        unbalanced: :func:`diskpile.contacts.unbalanced` over all disks [-] (the rest rule
            takes it over the force-carrying ones, :func:`diskpile.relax.rest_criteria`).
        contacts: touching pairs, base contacts included; base_contacts: of which base.
        sliding: contacts at the Coulomb limit (:func:`diskpile.contacts.at_coulomb_limit`).
    """

    step: int
    time: float
    kinetic: float
    elastic: float
    potential: float
    max_speed: float
    unbalanced: float
    contacts: int
    base_contacts: int
    sliding: int

    @property
    def energy(self) -> float:
        """Total mechanical energy kinetic + elastic + potential [J]."""
        return self.kinetic + self.elastic + self.potential


def diagnostics(state: State, law: ContactLaw, gravity) -> Diagnostics:
    """Compute :class:`Diagnostics` of a State (NumPy; cheap next to the stepping).

    ``gravity`` is g [m/s^2] along -y or a vector (gx, gy), as for the engine."""
    c = state.contacts
    assert c is not None and state.neighbors is not None    # a stepped State has both
    delta, dbase = contacts.overlaps(state)
    touch = delta > 0
    btouch = dbase > 0
    kin = 0.5 * float(np.sum(state.mass * np.sum(state.vel**2, axis=1))
                      + np.sum(state.inertia * state.omega**2))
    xi, xib = state.neighbors.xi, state.neighbors.xi_base
    ela = 0.5 * float(law.kn * (np.sum(delta**2) + np.sum(dbase**2))
                      + law.kt * (np.sum(xi[touch]**2) + np.sum(xib[btouch]**2)))
    gvec = np.array([0.0, -gravity]) if np.ndim(gravity) == 0 else np.asarray(gravity)
    pot = -float(np.sum(state.mass * (state.unwrapped @ gvec))) if state.box.has_base else 0.0
    slide = int(np.sum(touch & contacts.at_coulomb_limit(c.fn, c.ft, law.mu))
                + np.sum(btouch & contacts.at_coulomb_limit(c.fn_base, c.ft_base,
                                                             law.mu_base)))
    speed = np.hypot(state.vel[:, 0], state.vel[:, 1])
    return Diagnostics(step=state.step, time=state.time, kinetic=kin, elastic=ela,
                       potential=pot, max_speed=float(speed.max()) if state.n else 0.0,
                       unbalanced=contacts.unbalanced(state), contacts=int(touch.sum()
                                                                           + btouch.sum()),
                       base_contacts=int(btouch.sum()), sliding=slide)
