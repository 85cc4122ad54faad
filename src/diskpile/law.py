"""Contact law parameters shared by every engine (native numba kernel, LAMMPS deck).

The law is the paper's linear spring-dashpot with Coulomb friction (Cundall & Strack 1979),
written for 2D disks:

* normal:      ``fn = max(0, kn*delta + eta_n*vn)`` with overlap ``delta`` [m] and normal
  approach speed ``vn`` [m/s]; never attractive (clamped at zero);
* tangential:  a spring with history ``xi`` [m], ``ft = -kt*xi - eta_t*vt``; when
  ``|ft| > mu*fn`` the force is capped at ``mu*fn`` and the spring is rescaled so that
  ``-kt*xi - eta_t*vt`` equals the capped force (as LAMMPS ``linear_history`` does);
* the base (y = 0) is a wall of infinite mass with the same law and its own ``mu_base``.

Normal damping is either a constant ``eta_n`` for every pair (the paper's Table 1) or, when
``damping_ratio_n > 0``, ``eta_n = 2*damping_ratio_n*sqrt(kn*m_eff)`` per pair with the reduced
mass ``m_eff = mi*mj/(mi+mj)`` (``m_eff = m`` against the base), which gives every pair the
same restitution coefficient (see :mod:`diskpile.restitution`).

Room: the contact law's parameters, shared by every backend and theory. Imports nothing of
diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ContactLaw:
    """Parameters of the linear spring-dashpot-Coulomb contact law.

    Attributes:
        kn: normal stiffness [N/m].
        kt: tangential stiffness [N/m].
        eta_n: normal dashpot [kg/s]; used when ``damping_ratio_n == 0``.
        eta_t: tangential dashpot [kg/s].
        mu: disk-disk Coulomb friction coefficient [-].
        mu_base: disk-base Coulomb friction coefficient [-].
        damping_ratio_n: normal damping ratio zeta [-]; when > 0 it replaces ``eta_n`` by
            ``2*zeta*sqrt(kn*m_eff)`` for each pair.
    """

    kn: float = 1.27e4
    kt: float = 2.54e3
    eta_n: float = 1.0
    eta_t: float = 1.0
    mu: float = 0.4
    mu_base: float = 0.4
    damping_ratio_n: float = 0.0

    def as_array(self) -> np.ndarray:
        """The parameters packed for the numba kernels, shape (8,), float64.

        Order: kn, kt, eta_n, eta_t, mu, mu_base, damping_ratio_n, 2*zeta*sqrt(kn).
        """
        coef = 2.0 * self.damping_ratio_n * np.sqrt(self.kn)
        return np.array(
            [self.kn, self.kt, self.eta_n, self.eta_t, self.mu, self.mu_base,
             self.damping_ratio_n, coef], dtype=np.float64)

    def eta_n_pair(self, m_eff: float) -> float:
        """Normal dashpot [kg/s] acting on a pair of reduced mass ``m_eff`` [kg]."""
        if self.damping_ratio_n > 0.0:
            return 2.0 * self.damping_ratio_n * float(np.sqrt(self.kn * m_eff))
        return self.eta_n
