"""Layer-by-layer deposition: disk sizes, and random release positions above the pile.

Everything random here takes an explicit ``numpy.random.Generator``; the protocol seeds one
per layer from ``(seed, layer)``, so a resumed run draws exactly what an uninterrupted one
draws without storing generator states.

Room: the random draws of deposition (sizes, release positions). Imports ``box``,
``config``.
"""

from __future__ import annotations

import numpy as np

from .box import Box
from .config import ConfigError, RunConfig

#: random tries per disk before the release band is declared too crowded
MAX_TRIES = 10_000


def draw_radii(cfg: RunConfig, rng: np.random.Generator) -> np.ndarray:
    """Radii [m] of all ``particles.n`` disks in release order, shape (n,).

    The counts of each size follow ``particles.fractions`` exactly (largest-remainder
    rounding: 495 disks at 0.5/0.5 give 248 and 247), then the order is shuffled.
    """
    p = cfg.particles
    ideal = np.array(p.fractions) * p.n
    counts = np.floor(ideal).astype(int)
    rest = p.n - counts.sum()
    counts[np.argsort(-(ideal - counts), kind="stable")[:rest]] += 1
    radii = np.repeat(np.array(p.diameters) / 2, counts)
    return rng.permutation(radii)


def layer_order(pos: np.ndarray, numbering: str) -> np.ndarray:
    """The numbers of a released layer's disks: indices (k,) into its release order, for
    ``deposition.numbering`` "release" (the identity) or "x" (by x at release; ties, which
    non-overlapping disks of a band can have, in release order)."""
    if numbering == "x":
        return np.argsort(pos[:, 0], kind="stable")
    return np.arange(len(pos))


def release_positions(radii: np.ndarray, floor: float, width: float, band: float,
                      rng: np.random.Generator) -> np.ndarray:
    """Random non-overlapping centres (k, 2) [m] for disks of ``radii`` (k,) [m].

    The disks lie entirely in the band ``floor <= y - r``, ``y + r <= floor + band``
    (``floor`` above the pile top, so they cannot touch the pile), periodic in x with
    period ``width``, and do not overlap each other.

    Raises:
        ConfigError: naming ``deposition.band_dmax`` when the band is too crowded.
    """
    box = Box(width)
    out = np.empty((len(radii), 2))
    for k, r in enumerate(radii):
        if band < 2 * r:
            raise ConfigError(f"deposition.band_dmax: the release band ({band:.4g} m) is "
                              f"lower than a disk diameter ({2 * r:.4g} m)")
        pts, rr = out[:k], radii[:k]          # the disks placed so far
        for _ in range(MAX_TRIES):
            x = rng.uniform(0.0, width)
            y = rng.uniform(floor + r, floor + band - r)
            if k:
                dx = box.min_image_x(pts[:, 0] - x)
                if np.any(dx**2 + (pts[:, 1] - y)**2 < (rr + r)**2):
                    continue
            break
        else:
            raise ConfigError(
                f"deposition.band_dmax: no room for {len(radii)} disks in a release band of "
                f"{band:.4g} m x {width:.4g} m; raise band_dmax or lower per_layer")
        out[k] = x, y
    return out
