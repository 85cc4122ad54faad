"""Layer-by-layer deposition: disk sizes, and random release positions above the pile.

Everything random here takes an explicit ``numpy.random.Generator``; the protocol seeds one
per layer from ``(seed, layer)``, so a resumed run draws exactly what an uninterrupted one
draws without storing generator states.

Room: the random draws of deposition (sizes, release positions). Imports ``config``,
``native._jit``.
"""

from __future__ import annotations

import numpy as np

from .config import ConfigError, RunConfig
from .native._jit import jit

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
    period ``width``, and do not overlap each other. Each disk in turn draws x, then y,
    ``rng.uniform``'s way, until it overlaps none placed before it (:func:`_place`, over
    the placed disks of the 3 x 3 cells around the draw: O(k) a layer). The uniform
    deviates are drawn in blocks, so ``rng`` ends up further along its stream than the
    draws used (each layer has a generator of its own).

    Raises:
        ConfigError: naming ``deposition.band_dmax`` when the band is too crowded.
    """
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    k = len(radii)
    if k and band < 2 * radii.max():
        raise ConfigError(f"deposition.band_dmax: the release band ({band:.4g} m) is "
                          f"lower than a disk diameter ({2 * radii.max():.4g} m)")
    side = 2.0 * float(radii.max()) if k else 1.0
    nx, ny = max(1, int(width // side)), max(1, int(band // side))
    out = np.empty((k, 2))
    state = np.zeros(2, np.int64)         # (disks placed, tries of the next one)
    head = np.full(nx * ny, -1, np.int64)   # the last disk placed in each cell, -1: none
    nxt = np.empty(k, np.int64)             # the disk placed before it in its cell
    while state[0] < k:
        u = rng.random(2 * (k - int(state[0])) + 64)
        if not _place(radii, float(floor), float(width), float(band), u, out, state, head,
                      nxt, nx, ny, MAX_TRIES):
            raise ConfigError(
                f"deposition.band_dmax: no room for {k} disks in a release band of "
                f"{band:.4g} m x {width:.4g} m; raise band_dmax or lower per_layer")
    return out


@jit()
def _place(radii, floor, width, band, u, out, state, head, nxt, nx, ny, max_tries):
    """Place disks state[0], ... from the uniform deviates ``u`` (two a try: x, then y)
    until they run out; False when a disk found no room in ``max_tries`` tries.

    A draw is ``low + (high - low) * u``, ``Generator.uniform``'s arithmetic, so the
    positions are those of one ``rng.uniform`` call per coordinate. A disk overlaps a
    placed one when their centres are closer than the sum of the radii, x taken at the
    minimum image (``Box.min_image_x``); cells of side >= the largest diameter hold every
    disk it could overlap in its own and the 8 around it (``head``/``nxt``: the placed
    disks of each cell as a linked list)."""
    k = radii.shape[0]
    cw, ch = width / nx, band / ny
    p = 0
    while state[0] < k:
        n = state[0]
        r = radii[n]
        if state[1] >= max_tries:
            return False
        if p + 2 > u.shape[0]:
            return True
        x = 0.0 + (width - 0.0) * u[p]
        y = (floor + r) + ((floor + band - r) - (floor + r)) * u[p + 1]
        p += 2
        state[1] += 1
        gx, gy = min(int(x / cw), nx - 1), min(int((y - floor) / ch), ny - 1)
        free = True
        x0, x1 = (gx - 1, gx + 2) if nx >= 3 else (0, nx)    # fewer columns: all of them
        for col in range(x0, x1):
            cx = col % nx
            for cy in range(max(gy - 1, 0), min(gy + 2, ny)):
                q = head[cx * ny + cy]
                while q >= 0 and free:
                    dx = out[q, 0] - x
                    dx -= width * np.round(dx / width)
                    dy = out[q, 1] - y
                    s = radii[q] + r
                    free = not dx * dx + dy * dy < s * s
                    q = nxt[q]
        if free:
            out[n, 0], out[n, 1] = x, y
            c = gx * ny + gy
            nxt[n] = head[c]
            head[c] = n
            state[0] += 1
            state[1] = 0
    return True
