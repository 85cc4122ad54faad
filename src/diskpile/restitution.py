"""Restitution of the linear spring-dashpot collision, with and without the no-attraction clamp.

A head-on collision of a pair of reduced mass ``m_eff`` [kg] obeys, during contact,

    m_eff x'' + eta x' + k x = 0,    x(0) = 0,  x'(0) = v0 > 0,

with ``x`` the overlap [m]. The contact force is ``F = k x + eta x'`` [N]; it starts at
``eta v0 > 0``. Two models of the end of contact:

* **unclamped** (the textbook dashpot, attraction allowed): the contact ends when the overlap
  returns to zero, which gives ``e = exp(-pi zeta / sqrt(1 - zeta^2))`` for ``zeta < 1`` and
  ``e = 0`` (no return) for ``zeta >= 1``;
* **clamped** (no attraction, ``F = max(0, k x + eta x')``, as :class:`diskpile.law.ContactLaw`
  and the engine do): the grains separate at the first ``t_s > 0`` where ``F`` reaches zero,
  before the overlap vanishes (Schwager & Poeschel, Granular Matter 9, 465 (2007)).

Both depend on the damping ratio ``zeta = eta / (2 sqrt(k m_eff))`` only; durations scale with
``1/omega0 = sqrt(m_eff / k)``. In the dimensionless time ``tau = omega0 t`` the clamped contact
ends at ``cos(w tau_s) = 2 zeta^2 - 1`` with ``w = sqrt(1 - zeta^2)``, i.e.

    tau_s = 2 atan2(w, zeta) / w          (zeta < 1),
    tau_s = 2                             (zeta = 1),
    tau_s = 2 acosh(zeta) / s             (zeta > 1, s = sqrt(zeta^2 - 1)),

and at that instant ``x' = -(k/eta) x`` together with ``sin(w tau_s) = 2 zeta w``
(``sinh(s tau_s) = 2 zeta s``) reduce the restitution to ``e = exp(-zeta tau_s)`` in all three
regimes. The inverse ``zeta(e)`` is found with a bracketed root (:func:`scipy.optimize.brentq`)
of the monotonic ``zeta tau_s(zeta) = -ln e``.

Room: the damping of a coefficient of restitution and back. Imports ``law``.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import NamedTuple

from diskpile.law import ContactLaw

__all__ = [
    "PairKind",
    "clamped_collision",
    "damping_ratio",
    "damping_ratio_for_restitution",
    "eta_for_restitution",
    "pair_kinds",
    "shortest_contact_duration",
    "unclamped_restitution",
]

class PairKind(NamedTuple):
    """One kind of contact in a polydisperse packing.

    Attributes:
        i: species index of the first disk (int).
        j: species index of the second disk, or None for the base (a wall of
            infinite mass) (int or None).
        m_eff: reduced mass [kg], ``mi*mj/(mi+mj)`` for two disks, ``mi`` against the base (float).
    """

    i: int
    j: int | None
    m_eff: float


def damping_ratio(k: float, eta: float, m_eff: float) -> float:
    """Damping ratio ``zeta = eta / (2 sqrt(k m_eff))`` [-].

    Args:
        k: spring stiffness [N/m], > 0 (float).
        eta: dashpot coefficient [kg/s], >= 0 (float).
        m_eff: reduced mass of the pair [kg], > 0 (float).
    """
    return eta / (2.0 * math.sqrt(k) * math.sqrt(m_eff))


def _clamped_tau(zeta: float) -> float:
    """Dimensionless duration ``omega0 t_s`` of the clamped contact for damping ratio ``zeta``."""
    if zeta < 1.0:
        w = math.sqrt((1.0 - zeta) * (1.0 + zeta))
        return 2.0 * math.atan2(w, zeta) / w
    if zeta == 1.0:
        return 2.0
    s = math.sqrt(zeta - 1.0) * math.sqrt(zeta + 1.0)
    return 2.0 * math.log1p(zeta - 1.0 + s) / s


def _clamped_log_decrement(zeta: float) -> float:
    """``-ln e`` of the clamped collision, ``zeta * tau_s(zeta)``; increasing from 0 to inf."""
    return zeta * _clamped_tau(zeta)


def clamped_collision(k: float, eta: float, m_eff: float) -> tuple[float, float]:
    """Restitution and duration of a collision with the no-attraction (clamped) dashpot.

    Args:
        k: normal stiffness [N/m], > 0 (float).
        eta: normal dashpot coefficient [kg/s], >= 0; ``eta = 0`` gives ``e = 1`` and
            ``t_contact = pi sqrt(m_eff/k)`` (float).
        m_eff: reduced mass of the pair [kg], > 0 (the disk mass against the base) (float).

    Returns:
        e: normal coefficient of restitution [-], ``-x'(t_s)/v0`` in (0, 1] (float).
        t_contact: duration of the force-carrying phase [s], the first ``t_s > 0`` with
            ``k x + eta x' = 0`` (float).
    """
    zeta = damping_ratio(k, eta, m_eff)
    tau = _clamped_tau(zeta)
    return math.exp(-zeta * tau), tau * math.sqrt(m_eff) / math.sqrt(k)


def unclamped_restitution(k: float, eta: float, m_eff: float) -> float:
    """Textbook restitution of the linear dashpot that may pull (contact ends at zero overlap).

    Args:
        k: normal stiffness [N/m], > 0 (float).
        eta: normal dashpot coefficient [kg/s], >= 0 (float).
        m_eff: reduced mass of the pair [kg], > 0 (float).

    Returns:
        float: ``exp(-pi zeta / sqrt(1 - zeta^2))`` [-] for ``zeta < 1``; 0 for ``zeta >= 1``, where
            the overlap never returns to zero.
    """
    zeta = damping_ratio(k, eta, m_eff)
    if zeta >= 1.0:
        return 0.0
    return math.exp(-math.pi * zeta / math.sqrt((1.0 - zeta) * (1.0 + zeta)))


def damping_ratio_for_restitution(e: float) -> float:
    """Damping ratio ``zeta`` [-] whose clamped collision has restitution ``e``.

    Args:
        e: target clamped restitution [-], 0 < e <= 1 (float).

    Returns:
        float: ``zeta >= 0`` with
            ``clamped_collision(k, 2 zeta sqrt(k m), m)[0] == e`` for any k, m.

    Raises:
        ValueError: if ``e`` is not in (0, 1].
    """
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution e = {e!r} must be in (0, 1]")
    target = -math.log(e)
    if target == 0.0:
        return 0.0
    from scipy.optimize import brentq   # here: scipy costs ~1 s to import (diskpile --help)

    hi = 1.0
    while _clamped_log_decrement(hi) < target:
        hi *= 2.0
    return brentq(lambda z: _clamped_log_decrement(z) - target, 0.0, hi,
                  xtol=1e-300, rtol=4.0 * sys.float_info.epsilon, maxiter=500)


def eta_for_restitution(e: float, k: float, m_eff: float) -> float:
    """Normal dashpot [kg/s] giving clamped restitution ``e`` for one pair.

    Args:
        e: target clamped restitution [-], 0 < e <= 1 (float).
        k: normal stiffness [N/m], > 0 (float).
        m_eff: reduced mass of the pair [kg], > 0 (float).
    """
    return 2.0 * damping_ratio_for_restitution(e) * math.sqrt(k) * math.sqrt(m_eff)


def pair_kinds(masses: Sequence[float]) -> list[PairKind]:
    """Every kind of contact between species of the given masses, and of each with the base.

    Args:
        masses: disk mass of each species [kg], > 0 (sequence of float, shape (n_species,)).

    Returns:
        list of PairKind: the disk-disk pairs ``i <= j`` (``n(n+1)/2`` of them) followed by the
            ``n`` disk-base contacts.
    """
    disk_disk = [PairKind(i, j, _reduced_mass(mi, mj))
                 for i, mi in enumerate(masses) for j, mj in enumerate(masses) if i <= j]
    return disk_disk + [PairKind(i, None, mi) for i, mi in enumerate(masses)]


def _reduced_mass(mi: float, mj: float) -> float:
    """``mi*mj/(mi+mj)`` [kg], written so that it neither underflows nor overflows."""
    light, heavy = sorted((mi, mj))
    return light / (1.0 + light / heavy)


def shortest_contact_duration(law: ContactLaw, masses: Sequence[float]) -> float:
    """Shortest clamped normal contact duration [s] over all pair kinds.

    Args:
        law: contact law; ``law.kn`` [N/m] and the per-pair dashpot ``law.eta_n_pair(m_eff)``
            [kg/s] are used (ContactLaw).
        masses: disk mass of each species [kg], > 0 (sequence of float, shape (n_species,)).
    """
    return min(clamped_collision(law.kn, law.eta_n_pair(p.m_eff), p.m_eff)[1]
               for p in pair_kinds(masses))
