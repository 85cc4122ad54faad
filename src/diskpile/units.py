"""The paper's dimensionless units.

The paper writes the equations of motion with ``x = l x'`` and ``t = sqrt(l/g) t'`` and a mass
unit ``m_bar``; it calls ``m_bar`` "the mass per unit area", which is dimensionally a slip: the
formulas ``k' = (l / (m_bar g)) k`` and ``eta' = sqrt(l/g) eta / m_bar`` need a mass,
``m_bar = (areal density) * l^2``. Table 1 then gives the round numbers ``k_n' = 2e4``,
``k_t' = 4e3``, ``eta' = 50``, ``dt' = 1e-5`` only for ``l = 1 cm`` (not the largest
diameter, as the text says); see docs/errata.md#units.

Stresses are 2D: a force per unit length [N/m], so the stress unit equals the stiffness unit.

Room: the paper's dimensionless units (l = 1 cm) and their conversions. Imports nothing of
diskpile.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["KINDS", "Units"]

#: The quantity kinds understood by :meth:`Units.scale`.
KINDS = ("length", "mass", "time", "force", "stiffness", "stress", "viscosity", "velocity",
         "energy")


@dataclass(frozen=True)
class Units:
    """Unit system ``(l, m_bar = areal_density l^2, sqrt(l/g))``.

    Args:
        length: unit length ``l`` [m], > 0; the paper's 1 cm by default (float).
        areal_density: disk mass per unit area, density times thickness [kg/m^2], > 0
            (Table 1: 1060 kg/m^3 * 6 mm) (float).
        g: gravitational acceleration [m/s^2], > 0 (float).
    """

    length: float = 0.01
    areal_density: float = 1060.0 * 0.006
    g: float = 10.0

    def __post_init__(self) -> None:
        for name in ("length", "areal_density", "g"):
            value = getattr(self, name)
            if not 0.0 < value < math.inf:
                raise ValueError(f"Units.{name} = {value!r} must be positive and finite")

    @property
    def mass(self) -> float:
        """Mass unit ``m_bar = areal_density l^2`` [kg]."""
        return self.areal_density * self.length**2

    @property
    def time(self) -> float:
        """Time unit ``sqrt(l/g)`` [s]."""
        return math.sqrt(self.length / self.g)

    @property
    def force(self) -> float:
        """Force unit ``m_bar g`` [N]."""
        return self.mass * self.g

    @property
    def stiffness(self) -> float:
        """Stiffness unit ``m_bar g / l`` [N/m]."""
        return self.force / self.length

    @property
    def stress2d(self) -> float:
        """2D stress unit (force per length) ``m_bar g / l`` [N/m], equal to :attr:`stiffness`."""
        return self.stiffness

    @property
    def viscosity(self) -> float:
        """Dashpot unit ``m_bar / sqrt(l/g)`` [kg/s]."""
        return self.mass / self.time

    @property
    def velocity(self) -> float:
        """Velocity unit ``sqrt(l g)`` [m/s]."""
        return self.length / self.time

    @property
    def energy(self) -> float:
        """Energy unit ``m_bar g l`` [J]."""
        return self.force * self.length

    def scale(self, kind: str) -> float:
        """The unit of ``kind`` in SI.

        Args:
            kind: one of :data:`KINDS`; ``'stress'`` is the 2D stress [N/m] (str).

        Raises:
            ValueError: for an unknown ``kind``.
        """
        if kind not in KINDS:
            raise ValueError(f"unknown quantity kind {kind!r}; expected one of {', '.join(KINDS)}")
        return self.stress2d if kind == "stress" else getattr(self, kind)

    def to_dimensionless(self, value: ArrayLike, kind: str) -> float | np.ndarray:
        """Express an SI ``value`` (scalar or array of any shape) of ``kind`` in these units [-]."""
        return _as_float(value) / self.scale(kind)

    def from_dimensionless(self, value: ArrayLike, kind: str) -> float | np.ndarray:
        """Convert a dimensionless ``value`` (scalar or array of any shape) of ``kind`` to SI."""
        return _as_float(value) * self.scale(kind)


def _as_float(value: ArrayLike) -> float | np.ndarray:
    """A Python float for a scalar, a float64 array (same shape) otherwise."""
    # a 0-d value is a real number here (ArrayLike admits complex, float() does not)
    return np.asarray(value, dtype=float) if np.ndim(value) else float(value)  # type: ignore[arg-type]
