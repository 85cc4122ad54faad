"""Ordered piles: equal disks on a hexagonal or square lattice resting on the base.

The ordered control of the disordered pile (the paper's "pile of disks with a square
lattice structure"). All ``n`` disks are placed at once, in whole rows, periodic in x;
row j (j = 0 at the bottom) holds disks ``j * per_row ... (j + 1) * per_row - 1``, left to
right.

Geometry (d the diameter, r = d / 2, c the lateral compression)::

    per_row = width / d              a whole number (the nominal box width holds whole disks)
    a       = d / (1 + c)            spacing in a row: row neighbours overlap by d - a
    period  = per_row * a            = width / (1 + c): the periodic width of the pile
    hex:    x = (i + 1/4 + (j mod 2) / 2) a, rows sqrt(L_j^2 - a^2 / 4) apart
    square: x = (i + 1/2) a,                 rows L_j apart
    y_0     = r - delta_base         the bottom row rests on the base (y = 0)

where L_j = d - delta_j is the centre distance of the (oblique, for hex; vertical, for
square) contacts between rows j - 1 and j. Without a load (``sag = 0``) those contacts
just touch (so a hex lattice with c = 0 has rows a sqrt(3) / 2 apart and a square one rows
a apart); with ``sag = m g / kn``, the overlap one disk's weight makes on a normal spring,
each overlap is the one that carries the weight above it, so the lattice starts in static
equilibrium (up to rounding) and the relaxation has little to do:

    base:   delta_base = R s               (each bottom disk carries a column of R disks)
    hex:    delta_j = (R - j) s L_j / (2 h_j)   (two oblique contacts, h_j = row spacing)
    square: delta_j = (R - j) s

with R rows. Tangential forces are zero in that equilibrium (every disk is a centre of
symmetry of the loads), so no contact is near sliding.

Why a lateral compression: under gravity alone, the contacts within a row of a hexagonal
lattice carry no force (the weight goes down the oblique contacts only, whose horizontal
components cancel on every disk), and in a square lattice the lateral contacts carry none
(the columns carry it all). A contact network frozen from the force-carrying contacts of
the rest state (:mod:`diskpile.theory.frozen`) would lose them, and with them the lattice's
lateral stiffness; a gravity change would leave them at zero force, on the edge of opening.
The small compression ``c = d / a - 1`` gives them a force ``kn (d - a)`` that gravity does
not change. Since the disks are the configured ones and a row must close on itself, the
compression narrows the periodic width: ``width / (1 + c)``, a lateral strain of
``-c / (1 + c)`` of the nominal box.

Why equal disks only: with two sizes the lattice is not a packing any more. A square lattice
with rows (or columns) of alternating sizes leaves the small disks without contacts on one
side (the large ones touch across them): a mechanism, not a solid. A hexagonal lattice
cannot keep all six contacts of every disk with two sizes (the triangles of contacts
cannot all close), so it opens gaps and loses its order as it settles. A bidisperse
"lattice" is therefore not built: :func:`diameter` refuses it.

Why whole rows: a partial top row is pushed apart by the in-row prestress (its end disks
have a compressed neighbour on one side only), and on a square lattice an end disk rests
on a single disk below, an unstable equilibrium; so ``n`` must fill whole rows.

Room: ordered piles (hexagonal and square lattices) in static equilibrium on the base,
with their exact moduli. Imports ``box``, ``config``, ``theory.moduli``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .box import Box
from .config import ConfigError, RunConfig
from .theory.moduli import Isotropic

#: the lattice kinds (``deposition.method`` values other than "random")
KINDS = ("hex", "square")
#: relative tolerance on ``width / d`` being a whole number
WHOLE_TOL = 1e-6
#: fixed-point iterations of the hexagonal rows' loaded spacing (converges in 2)
_ITERATIONS = 4


@dataclass(frozen=True)
class Geometry:
    """The lattice's numbers (lengths in m).

    Attributes:
        kind: "hex" or "square".
        n: number of disks.
        per_row: disks per row.
        rows: number of rows, n / per_row.
        diameter: disk diameter d [m].
        compression: relative overlap of row neighbours d / a - 1 [-].
        spacing: a = d / (1 + compression), the spacing in a row [m].
        period: per_row * a, the periodic width [m].
    """

    kind: str
    n: int
    per_row: int
    rows: int
    diameter: float
    compression: float
    spacing: float
    period: float

    @property
    def row(self) -> np.ndarray:
        """(n,) row index of each disk (0 at the bottom)."""
        return np.arange(self.n) // self.per_row

    @property
    def column(self) -> np.ndarray:
        """(n,) index of each disk within its row (left to right)."""
        return np.arange(self.n) % self.per_row


def geometry(kind: str, n: int, diameter: float, width: float,
             compression: float) -> Geometry:
    """The lattice of ``n`` disks of ``diameter`` [m] in a nominal box ``width`` [m] wide.

    Args:
        kind: "hex" or "square".
        n: number of disks, a multiple of the disks per row.
        diameter: disk diameter d [m], > 0.
        width: nominal box width [m], a whole number of diameters (within
            :data:`WHOLE_TOL`).
        compression: relative overlap d / a - 1 of row neighbours [-], >= 0.

    Raises:
        ValueError: for an unknown kind, a width that does not hold whole disks, or an
            ``n`` that does not fill whole rows (one line each).
    """
    if kind not in KINDS:
        raise ValueError(f"lattice kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if not (diameter > 0 and math.isfinite(diameter)):
        raise ValueError(f"diameter must be a positive number, got {diameter!r}")
    if not (compression >= 0 and math.isfinite(compression)):
        raise ValueError(f"compression must be a number >= 0, got {compression!r}")
    per_row = round(width / diameter)
    if per_row < 1 or abs(width / diameter - per_row) > WHOLE_TOL * per_row:
        raise ValueError(f"the width {width:.6g} m holds {width / diameter:.6g} disks of "
                         f"{diameter:.6g} m, not a whole number (within {WHOLE_TOL:g})")
    if n < per_row or n % per_row:
        low = max(per_row, n // per_row * per_row)
        raise ValueError(f"{n} disks do not fill whole rows of {per_row} (use {low} or "
                         f"{(n // per_row + 1) * per_row})")
    a = diameter / (1.0 + compression)
    return Geometry(kind=kind, n=int(n), per_row=per_row, rows=n // per_row,
                    diameter=float(diameter), compression=float(compression), spacing=a,
                    period=per_row * a)


def row_heights(geo: Geometry, sag: float = 0.0) -> np.ndarray:
    """(rows,) heights of the row centres above the base [m].

    Args:
        geo: the lattice.
        sag: m g / kn, the overlap one disk's weight makes on a normal spring [m], >= 0
            (0: every contact between rows and with the base just touches).
    """
    d, a, R = geo.diameter, geo.spacing, geo.rows
    y = np.empty(R)
    y[0] = d / 2 - R * sag
    for j in range(1, R):
        load = (R - j) * sag          # the weight row j carries, as an overlap [m]
        if geo.kind == "square":
            y[j] = y[j - 1] + d - load
            continue
        L = d
        for _ in range(_ITERATIONS):
            h = math.sqrt(L * L - a * a / 4)
            L = d - load * L / (2 * h)
        y[j] = y[j - 1] + math.sqrt(L * L - a * a / 4)
    return y


def positions(kind: str, n: int, diameter: float, width: float, compression: float,
              sag: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Centres and radii of a lattice pile (see the module docstring).

    Args:
        kind: "hex" or "square".
        n: number of disks, whole rows.
        diameter: disk diameter [m].
        width: nominal box width [m], a whole number of diameters; the pile's periodic
            width is ``width / (1 + compression)`` (:attr:`Geometry.period`).
        compression: relative overlap d / a - 1 of row neighbours [-], >= 0.
        sag: m g / kn [m], the overlap of one disk's weight (0: rows just touching).

    Returns:
        (pos (n, 2) [m], x in [0, period), row by row from the bottom; radius (n,) [m]).

    Raises:
        ValueError: as :func:`geometry`, or a negative ``sag``.
    """
    if not (sag >= 0 and math.isfinite(sag)):
        raise ValueError(f"sag must be a number >= 0, got {sag!r}")
    geo = geometry(kind, n, diameter, width, compression)
    row, col = geo.row, geo.column
    shift = 0.25 + 0.5 * (row % 2) if kind == "hex" else 0.5
    x = (col + shift) * geo.spacing
    y = row_heights(geo, sag)[row]
    return np.stack([x, y], axis=1), np.full(n, diameter / 2)


def diameter(cfg: RunConfig) -> float:
    """The one disk diameter [m] of a lattice run: ``particles.diameters`` must list one
    species, or the fractions must give one species weight 1.

    Raises:
        ConfigError: naming ``deposition.method`` for a mixture of sizes.
    """
    p = cfg.particles
    used = [d for d, f in zip(p.diameters, p.fractions) if f > 0]
    if len(used) != 1:
        raise ConfigError(
            f"deposition.method = {cfg.deposition.method!r}: a lattice needs equal disks "
            f"(one diameter, or fractions giving one weight 1), got particles.diameters = "
            f"{list(p.diameters)} with fractions {list(p.fractions)}")
    return float(used[0])


def build(cfg: RunConfig) -> tuple[Box, np.ndarray, np.ndarray, Geometry]:
    """The lattice pile of a run configuration (``deposition.method`` "hex" or "square"),
    started in static equilibrium under ``gravity.g`` with the normal stiffness
    ``contact.kn``.

    Returns:
        (the Box, period ``geo.period`` with a base; pos (n, 2) [m]; radius (n,) [m];
        the :class:`Geometry`).

    Raises:
        ConfigError: one line naming ``deposition.method`` (sizes), ``box.width_dmax``
            (not a whole number of disks) or ``particles.n`` (not whole rows).
    """
    dep = cfg.deposition
    if dep.method not in KINDS:
        raise ConfigError(f"deposition.method = {dep.method!r}: not a lattice "
                          f"({', '.join(KINDS)})")
    d = diameter(cfg)
    width = cfg.box_width
    per_row = round(width / d)
    if per_row < 1 or abs(width / d - per_row) > WHOLE_TOL * per_row:
        raise ConfigError(
            f"box.width_dmax = {cfg.box.width_dmax!r}: a {dep.method} lattice needs a box "
            f"a whole number of disks wide, and {width:.6g} m holds {width / d:.6g} disks "
            f"of {d:.6g} m")
    try:
        geo = geometry(dep.method, cfg.particles.n, d, width, dep.lattice_compression)
    except ValueError as err:
        raise ConfigError(f"particles.n = {cfg.particles.n}: a {dep.method} lattice "
                          f"fills whole rows: {err}") from None
    mass = cfg.particles.areal_density * math.pi * d * d / 4
    sag = mass * cfg.gravity.g / cfg.contact.kn
    pos, radius = positions(dep.method, geo.n, d, width, geo.compression, sag=sag)
    return Box(geo.period), pos, radius, geo


def hex_voigt(kn: float, kt: float) -> Isotropic:
    """Mean-strain (Voigt) moduli of a hexagonal lattice of touching equal disks [N/m].

    Each disk has 3 contacts (of 6 shared) of length a on an area a^2 sqrt(3) / 2, along
    directions 60 degrees apart, so sum n_i n_j = (3/2) delta_ij and sum n_i n_j n_k n_l =
    (3/8) (delta_ij delta_kl + delta_ik delta_jl + delta_il delta_jk); in
    :func:`diskpile.theory.moduli.voigt_tensor` this gives the isotropic
    C_ijkl = lambda delta_ij delta_kl + mu (delta_ik delta_jl + delta_il delta_jk) with

        lambda = sqrt(3) (kn - kt) / 4,   mu = sqrt(3) (kn + kt) / 4,

    independent of a; C1111 = lambda + 2 mu = sqrt(3) (3 kn + kt) / 4, nu = lambda /
    (lambda + 2 mu) = (kn - kt) / (3 kn + kt). (Equivalently ``moduli.voigt(X, kn, kt)``
    with X = 2 sqrt(3).)

    Args:
        kn, kt: normal and tangential contact stiffnesses [N/m].

    Returns:
        :class:`~diskpile.theory.moduli.Isotropic` with K = lambda + mu, G = mu.
    """
    s = math.sqrt(3.0) / 4
    lam, mu = s * (kn - kt), s * (kn + kt)
    return Isotropic(K=lam + mu, G=mu)


def unit_cell_contacts(kind: str, spacing: float) -> tuple[np.ndarray, float]:
    """The contacts of one disk of a perfect (unloaded, uncompressed) lattice.

    Args:
        kind: "hex" or "square".
        spacing: the lattice spacing a [m].

    Returns:
        (branch vectors (k, 2) [m] of the k = 3 (hex) or 2 (square) contacts each disk
        owns, the area per disk [m^2]).
    """
    a = float(spacing)
    if kind == "hex":
        h = a * math.sqrt(3.0) / 2
        return np.array([[a, 0.0], [a / 2, h], [-a / 2, h]]), a * h
    if kind == "square":
        return np.array([[a, 0.0], [0.0, a]]), a * a
    raise ValueError(f"lattice kind must be one of {', '.join(KINDS)}, got {kind!r}")
