"""The simulation box: periodic in x, and either bounded below by a flat base at y = 0
(the pile) or periodic in y as well (test lattices, gases).

Room: the simulation box and its periodic geometry (wrap, minimum image). Imports nothing
of diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """Rectangular 2D box.

    Attributes:
        width: period in x [m].
        height: period in y [m], or ``None`` (the default) for a non-periodic y with a
            frictional base (a wall of infinite mass) at y = 0 and a free top.
    """

    width: float
    height: float | None = None

    def __post_init__(self):
        if not (np.isfinite(self.width) and self.width > 0):
            raise ValueError(f"box width must be a positive number, got {self.width!r}")
        if self.height is not None and not (np.isfinite(self.height) and self.height > 0):
            raise ValueError(f"box height must be positive or None, got {self.height!r}")

    @property
    def periodic_y(self) -> bool:
        """True when y is periodic (no base)."""
        return self.height is not None

    @property
    def has_base(self) -> bool:
        """True when a base wall sits at y = 0."""
        return self.height is None

    @property
    def periods(self) -> np.ndarray:
        """(2,) periods [m]; 0 for a non-periodic y."""
        return np.array([self.width, self.height or 0.0])

    def wrap(self, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fold positions (N, 2) [m] into the box.

        Returns:
            (folded positions (N, 2) [m], image counts (N, 2) int64) with
            ``pos == folded + image * periods`` up to rounding.
        """
        pos = np.asarray(pos, dtype=np.float64)
        image = np.zeros(pos.shape, dtype=np.int64)
        image[:, 0] = np.floor(pos[:, 0] / self.width).astype(np.int64)
        if self.periodic_y:
            image[:, 1] = np.floor(pos[:, 1] / self.height).astype(np.int64)
        return pos - image * self.periods, image

    def min_image(self, dr: np.ndarray) -> np.ndarray:
        """Minimum-image separation vectors (..., 2) [m]."""
        dr = np.array(dr, dtype=np.float64)
        dr[..., 0] = self.min_image_x(dr[..., 0])
        if self.periodic_y:
            dr[..., 1] -= self.height * np.round(dr[..., 1] / self.height)
        return dr

    def min_image_x(self, dx: np.ndarray) -> np.ndarray:
        """Minimum-image x separations (...) [m] (the x part of :meth:`min_image`)."""
        dx = np.array(dx, dtype=np.float64)
        dx -= self.width * np.round(dx / self.width)
        return dx

    def unwrap(self, pos: np.ndarray, image: np.ndarray) -> np.ndarray:
        """Unwrapped positions (N, 2) [m] from folded ``pos`` and integer ``image``."""
        return np.asarray(pos) + np.asarray(image) * self.periods
