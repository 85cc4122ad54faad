"""Run configuration: a TOML file mapped onto frozen, typed dataclasses.

Every key has a default, the paper's Table 1 in SI units, so an empty file is the paper's
setup. A document looks like::

    seed = 1

    [particles]
    n = 495
    diameters = [0.0076, 0.008]
    ...

Each ``[section]`` is a frozen dataclass deriving from :class:`Section`, with a class variable
``key`` naming its TOML table and one field per key. Loading is generic: :func:`from_dict` walks
the fields, rejects unknown keys, and each dataclass's ``__post_init__`` checks the value types
from the annotations (``float`` accepts an int, ``int`` rejects a float, neither accepts a bool;
``tuple[float, ...]`` takes a list; ``Literal[...]`` is a choice of strings; ``str`` and
``bool`` are exact) and the ranges given as field metadata. To add a section, write its
dataclass and add it as a field of :class:`RunConfig` with ``field(default_factory=...)``;
cross-field rules go into ``__post_init__`` after ``super().__post_init__()``.

Every problem raises :class:`ConfigError` with a one-line message naming the key
(``section.key``), its value and the allowed range.

Room: the validated run configuration (one frozen dataclass per TOML table) and its TOML
reading, writing and overrides. Imports ``errors``, ``law``, ``restitution``, ``units``.
Long because the schema itself: one dataclass and its validation per TOML table.
"""

from __future__ import annotations

import functools
import math
import re
import sys
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import Field, dataclass, field, fields
from os import PathLike
from pathlib import Path
from typing import (TYPE_CHECKING, Any, ClassVar, Literal, TypeVar, get_args, get_origin,
                    get_type_hints)

from diskpile.errors import DiskpileError
from diskpile.law import ContactLaw
from diskpile.restitution import (
    clamped_collision,
    damping_ratio,
    damping_ratio_for_restitution,
    pair_kinds,
    shortest_contact_duration,
    unclamped_restitution,
)
from diskpile.units import Units

__all__ = [
    "MIN_STEPS_PER_CONTACT",
    "BoxConfig",
    "ConfigError",
    "ContactConfig",
    "DepositionConfig",
    "GravityConfig",
    "IntegrationConfig",
    "OutputConfig",
    "PairCollision",
    "ParticlesConfig",
    "PerturbConfig",
    "Range",
    "RelaxConfig",
    "RunConfig",
    "Section",
    "UnitsConfig",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "same_config",
]

#: The time step must resolve the shortest normal contact with at least this many steps.
MIN_STEPS_PER_CONTACT = 20

#: Tolerance on ``sum(particles.fractions) == 1``.
FRACTION_SUM_TOL = 1e-9


class ConfigError(DiskpileError, ValueError):
    """An invalid configuration; the message is one line naming the offending key (a
    :class:`~diskpile.errors.DiskpileError`, and a ValueError as it always was)."""


@dataclass(frozen=True)
class Range:
    """An interval of allowed values, closed or open at each end; infinite values never pass.

    Args:
        lo, hi: bounds, in the unit of the field they constrain (float).
        lo_open, hi_open: whether each bound is excluded (bool).
    """

    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below and -math.inf < value < math.inf

    def __str__(self) -> str:
        if self.hi == math.inf:
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        return (f"in {'(' if self.lo_open else '['}{self.lo:g}, "
                f"{self.hi:g}{')' if self.hi_open else ']'}")


POSITIVE = Range(0.0, lo_open=True)
NON_NEGATIVE = Range(0.0)
AT_LEAST_ONE = Range(1.0)
_NORMAL_FLOAT = Range(sys.float_info.min, sys.float_info.max)


def _field(default: Any, bound: Range) -> Any:
    """A dataclass field with a default and an allowed range (applied to each entry of a tuple)."""
    return field(default=default, metadata={"range": bound})


_TYPE_NAMES = {float: "float", int: "int", bool: "bool", str: "str"}


def _show(value: Any) -> str:
    """A value as it would appear in the file, for error messages."""
    return repr(list(value)) if isinstance(value, tuple) else repr(value)


def _qualify(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix else name


def _type_error(name: str, value: Any, expected: str) -> ConfigError:
    return ConfigError(f"{name} = {_show(value)}: expected {expected}, got {type(value).__name__}")


def _coerce(value: Any, hint: Any, name: str) -> Any:
    """Check ``value`` against the annotation ``hint``; return it in canonical form."""
    if get_origin(hint) is Literal:
        choices = get_args(hint)
        if isinstance(value, str) and value in choices:
            return value
        raise ConfigError(f"{name} = {_show(value)}: must be one of "
                          f"{', '.join(map(repr, choices))}")
    if get_origin(hint) is tuple:
        item, _ = get_args(hint)
        if not isinstance(value, list | tuple):
            raise _type_error(name, value, f"list of {_TYPE_NAMES[item]}")
        return tuple(_coerce(v, item, f"{name}[{i}]") for i, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _type_error(name, value, _TYPE_NAMES[float])
        try:
            return float(value)
        except OverflowError:
            raise ConfigError(f"{name} = {value!r}: too large for a float") from None
    if hint in _TYPE_NAMES:
        if type(value) is not hint:
            raise _type_error(name, value, _TYPE_NAMES[hint])
        return value
    if isinstance(value, hint):
        return value
    raise _type_error(name, value, f"[{hint.key}] table")


def _check_range(value: Any, bound: Range, name: str) -> None:
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            _check_range(v, bound, f"{name}[{i}]")
    elif value not in bound:
        raise ConfigError(f"{name} = {value!r}: must be {bound}")


_hints: Callable[[Any], dict[str, Any]] = functools.cache(get_type_hints)


class Section:
    """Base of the configuration dataclasses: type and range checks, conversion to a dict.

    Subclasses are frozen dataclasses; ``key`` is the TOML table name ('' for the top level).
    """

    key: ClassVar[str]
    if TYPE_CHECKING:       # what the subclasses' @dataclass adds, for fields(self)
        __dataclass_fields__: ClassVar[dict[str, Field[Any]]]

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in fields(self):
            name = _qualify(self.key, f.name)
            value = _coerce(getattr(self, f.name), hints[f.name], name)
            object.__setattr__(self, f.name, value)
            if "range" in f.metadata:
                _check_range(value, f.metadata["range"], name)

    def _check_order(self, low: str, high: str) -> None:
        """Raise ConfigError unless field ``low`` <= field ``high``."""
        a, b = getattr(self, low), getattr(self, high)
        if not a <= b:
            raise ConfigError(f"{_qualify(self.key, low)} = {a!r}: must be <= "
                              f"{_qualify(self.key, high)} = {b!r}")

    def to_dict(self) -> dict[str, Any]:
        """The configuration as nested plain dicts (tuples become lists), keyed as in TOML."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Section):
                out[value.key] = value.to_dict()
            else:
                out[f.name] = list(value) if isinstance(value, tuple) else value
        return out


@dataclass(frozen=True)
class ParticlesConfig(Section):
    """``[particles]``: the disks (Table 1: bidisperse 7.6 / 8.0 mm, 50/50, in 6 mm plexiglass).

    Attributes:
        n: number of disks, >= 1 (int).
        diameters: diameter of each species [m], > 0 (tuple of float, shape (n_species,)).
        fractions: number fraction of each species [-], in [0, 1], summing to 1 (tuple of
            float, shape (n_species,)).
        thickness: disk thickness [m], > 0 (float).
        density: disk material density [kg/m^3], > 0 (float).
    """

    key: ClassVar[str] = "particles"
    n: int = _field(495, AT_LEAST_ONE)
    diameters: tuple[float, ...] = _field((0.0076, 0.0080), POSITIVE)
    fractions: tuple[float, ...] = _field((0.5, 0.5), Range(0.0, 1.0))
    thickness: float = _field(0.006, POSITIVE)
    density: float = _field(1060.0, POSITIVE)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.diameters:
            raise ConfigError("particles.diameters = []: must list at least one diameter")
        if len(self.fractions) != len(self.diameters):
            raise ConfigError(
                f"particles.fractions = {_show(self.fractions)}: must have one entry per "
                f"diameter ({len(self.diameters)}), has {len(self.fractions)}")
        total = math.fsum(self.fractions)
        if abs(total - 1.0) > FRACTION_SUM_TOL:
            raise ConfigError(f"particles.fractions = {_show(self.fractions)}: must sum to 1 "
                              f"within {FRACTION_SUM_TOL:g}, sums to {total!r}")
        for i, (d, m) in enumerate(zip(self.diameters, self.masses)):
            if m not in _NORMAL_FLOAT:
                raise ConfigError(f"particles.diameters[{i}] = {d!r}: disk mass {m!r} kg "
                                  f"(density*thickness*pi*d^2/4) must be {_NORMAL_FLOAT}")

    @property
    def areal_density(self) -> float:
        """Mass per unit disk area, density times thickness [kg/m^2]."""
        return self.density * self.thickness

    @property
    def masses(self) -> tuple[float, ...]:
        """Disk mass of each species [kg], shape (n_species,)."""
        return tuple(self.areal_density * math.pi * d * d / 4.0 for d in self.diameters)


@dataclass(frozen=True)
class ContactConfig(Section):
    """``[contact]``: the linear spring-dashpot-Coulomb law (:class:`diskpile.law.ContactLaw`).

    Attributes:
        kn, kt: normal and tangential stiffness [N/m], > 0 (float).
        damping: 'eta': the constant normal dashpot ``eta_n`` for every pair (Table 1);
            'restitution': a per-pair dashpot giving every pair the clamped restitution
            ``restitution`` (``eta_n`` is then ignored) ({'eta', 'restitution'}).
        eta_n, eta_t: normal and tangential dashpots [kg/s], >= 0 (float).
        restitution: normal restitution [-] in (0, 1] for ``damping = 'restitution'``
            (Table 1 quotes 0.6) (float).
        mu, mu_base: disk-disk and disk-base Coulomb friction coefficients [-], >= 0 (float).
    """

    key: ClassVar[str] = "contact"
    kn: float = _field(1.27e4, POSITIVE)
    kt: float = _field(2.54e3, POSITIVE)
    damping: Literal["eta", "restitution"] = "eta"
    eta_n: float = _field(1.0, NON_NEGATIVE)
    eta_t: float = _field(1.0, NON_NEGATIVE)
    restitution: float = _field(0.6, Range(0.0, 1.0, lo_open=True))
    mu: float = _field(0.4, NON_NEGATIVE)
    mu_base: float = _field(0.4, NON_NEGATIVE)


@dataclass(frozen=True)
class BoxConfig(Section):
    """``[box]``: the container, periodic in x with a flat base at y = 0 (neither settable).

    Attributes:
        width_dmax: periodic box width in units of the largest diameter [-], > 0 (float).
    """

    key: ClassVar[str] = "box"
    width_dmax: float = _field(25.0, POSITIVE)


@dataclass(frozen=True)
class GravityConfig(Section):
    """``[gravity]``.

    Attributes:
        g: gravitational acceleration [m/s^2], > 0, pointing to -y (float).
    """

    key: ClassVar[str] = "gravity"
    g: float = _field(10.0, POSITIVE)


@dataclass(frozen=True)
class IntegrationConfig(Section):
    """``[integration]``: time stepping and neighbour list.

    Attributes:
        dt: time step [s], > 0 and at most 1/20 of the shortest normal contact duration (float).
        skin_dmax: largest Verlet skin in units of the largest diameter [-], > 0 (float).
        skin_min_dmax: smallest Verlet skin [-], > 0 and <= ``skin_dmax`` (float). Between the two
            the engine sizes the skin at each neighbour-list build to the fastest disk (about
            ``diskpile.native.neighbors.REBUILD_STEPS`` steps between builds), so a pile at rest
            lists few more pairs than it has contacts; equal values give a fixed skin. The
            skins change the work per step and, with ``folds = "rounded"``, by rounding,
            the realization of the pile (:class:`diskpile.native.Engine`).
        folds: how positions are folded across the periodic boundary at each
            neighbour-list build: "rounded" (the default, the realizations of diskpile
            0.8 and before), x - k * width in the box's own coordinates, a rounding that
            makes the trajectory depend on when the list was rebuilt, i.e. on the skins;
            or "exact", the positions held in a frame where every fold is exact
            (:func:`diskpile.native.neighbors.binade_frame`; the width rounded to it, by
            at most ~2e-16 of itself), so that the skins only change the speed: the
            trajectory depends on the physics, dt and the disks' numbering alone; each
            disk's skin is then sized to its own speed (resting disks list few pairs
            beside falling ones: a deposition ~9 % faster). "exact" is another
            realization of every pile ({"rounded", "exact"}).
        threads: number of threads of the numba engine, >= 1 (int); the same trajectory
            for any number. Small piles run faster on one: on the 2-vCPU AMD VM of
            docs/performance.md two threads pay from ~1,200 disks on.
        diag_every: steps between diagnostics records, >= 1 (int).
    """

    key: ClassVar[str] = "integration"
    dt: float = _field(3.16e-7, POSITIVE)
    skin_dmax: float = _field(0.1, POSITIVE)
    skin_min_dmax: float = _field(0.01, POSITIVE)
    folds: Literal["rounded", "exact"] = "rounded"
    threads: int = _field(1, AT_LEAST_ONE)
    diag_every: int = _field(1000, AT_LEAST_ONE)

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_order("skin_min_dmax", "skin_dmax")


@dataclass(frozen=True)
class UnitsConfig(Section):
    """``[units]``: the paper's dimensionless units (see :mod:`diskpile.units`).

    Attributes:
        length: normalisation length ``l`` [m], > 0; the paper's numbers
            need 1 cm, not D_max (float).
    """

    key: ClassVar[str] = "units"
    length: float = _field(0.01, POSITIVE)


@dataclass(frozen=True)
class DepositionConfig(Section):
    """``[deposition]``: disks released layer by layer under gravity, or an ordered lattice.

    With ``method = "random"`` (the paper's disordered pile) each layer is placed at random
    non-overlapping positions in a band of height ``band_dmax`` whose bottom lies
    ``gap_dmax`` above the current pile top, at rest. The sizes of all ``particles.n``
    disks are drawn once, in the configured fractions, and shuffled; layer k takes the next
    ``per_layer`` of them (the last layer takes what is left). The next layer is released
    once the maximum disk speed has fallen below ``settle_speed`` or ``max_layer_time`` has
    passed since the last release.

    With ``method = "hex"`` or ``"square"`` (the ordered control) all disks are placed at
    once as a lattice of whole rows resting on the base (:mod:`diskpile.lattice`: equal
    disks only, ``box.width_dmax * D_max`` a whole number of diameters, ``particles.n`` a
    multiple of the disks per row); the layer keys above are then unused. The lattice is
    compressed laterally: its spacing in a row is ``a = d / (1 + lattice_compression)``,
    so the periodic width becomes ``box.width_dmax * D_max / (1 + lattice_compression)``.

    Attributes:
        per_layer: disks per layer, >= 1 (default 25: 20 layers of 25, the
            last trimmed to 20) (int).
        band_dmax: height of the release band in units of the largest diameter [-], > 0 (float).
        gap_dmax: gap between the pile top and the band, in largest diameters [-], >= 0 (float).
        settle_speed: speed below which the pile counts as nearly settled [m/s], > 0 (float).
        min_layer_time, max_layer_time: shortest and longest time between two releases [s] (float).
        method: layer-by-layer random deposition (default), or a hexagonal or square lattice
            ({"random", "hex", "square"}).
        lattice_compression: relative overlap ``d / a - 1`` of neighbours in a lattice row [-], in
            [0, 0.01] (default 2e-4): the lateral prestress that makes the in-row contacts carry
            force (under gravity alone they carry none); lattice methods only (float).
        numbering: the disks' numbers within a released layer: in the order they were drawn
            and placed ("release", default) or by their x at release ("x"). The pile is the
            same either way (the same draws, the same positions), only the labels differ;
            with "x" a disk's neighbours lie close to it in memory, which steps a pile of
            10^5 disks 1.8x faster (``docs/performance.md``), but the summation order of the
            forces, hence the trajectory's rounding, differs from "release"'s
            ({"release", "x"}).
    """

    key: ClassVar[str] = "deposition"
    per_layer: int = _field(25, AT_LEAST_ONE)
    band_dmax: float = _field(3.0, POSITIVE)
    gap_dmax: float = _field(0.5, NON_NEGATIVE)
    settle_speed: float = _field(0.03, POSITIVE)
    min_layer_time: float = _field(0.05, NON_NEGATIVE)
    max_layer_time: float = _field(0.3, POSITIVE)
    method: Literal["random", "hex", "square"] = "random"
    lattice_compression: float = _field(2e-4, Range(0.0, 0.01))
    numbering: Literal["release", "x"] = "release"

    def __post_init__(self) -> None:
        super().__post_init__()
        self._check_order("min_layer_time", "max_layer_time")


@dataclass(frozen=True)
class RelaxConfig(Section):
    """``[relax]``: the rule for "at rest", applied after deposition and after the gravity
    change. All criteria concern the force-carrying disks (those with at least
    ``rattler_contacts`` contacts, base included); the others are rattlers, counted and
    reported, excluded from the criteria (a lone disk can roll on the flat base forever).

    Attributes:
        unbalanced: bound on mean |net force| / mean |contact force| [-], > 0 (float).
        max_speed: bound on the largest speed of a force-carrying disk [m/s], > 0 (float).
        fast_fraction: fraction of the force-carrying disks allowed at or above ``max_speed`` [-],
            in [0, 1) (default 0: the largest speed is bounded) (float). A maximum over N disks
            grows with N: a pile of 10^5 disks can keep one creeping disk long after its forces
            balance, so wide piles may bound a quantile instead (1e-4: 10 disks of 10^5).
        kinetic_per_disk: bound on their mean kinetic energy (translation +
            rotation) [J], > 0 (float).
        hold_time: the criteria must hold at every check for this long [s], >= 0 (float).
        max_time: give up after this long [s] with status "not at rest", > 0 (float).
        check_every: steps between two checks (and progress updates), >= 1 (int).
        rattler_contacts: disks with fewer contacts than this are rattlers (default 2), >= 1 (int).
    """

    key: ClassVar[str] = "relax"
    unbalanced: float = _field(1e-4, POSITIVE)
    max_speed: float = _field(1e-4, POSITIVE)
    fast_fraction: float = _field(0.0, Range(0.0, 1.0, hi_open=True))
    kinetic_per_disk: float = _field(1e-12, POSITIVE)
    hold_time: float = _field(0.01, NON_NEGATIVE)
    max_time: float = _field(5.0, POSITIVE)
    check_every: int = _field(2000, AT_LEAST_ONE)
    rattler_contacts: int = _field(2, AT_LEAST_ONE)


@dataclass(frozen=True)
class PerturbConfig(Section):
    """``[perturb]``: the load increment applied to the pile at rest (the load case).

    Attributes:
        case: the load case: "gravity" (the paper's: gravity times ``factor``), "shear" (a
            horizontal gravity ``shear`` g added: a shear stress growing with depth),
            "lateral" (the periodic width and every x scaled by 1 + ``strain`` at once,
            gravity unchanged) or "point" (a force on the surface disk at ``point_x``:
            stress propagation to the base) ({"gravity", "shear", "lateral", "point"}).
        factor: new gravity / old gravity [-], > 0 (the paper: 0.9, a 10 % reduction); case
            "gravity" only (float).
        shear: added horizontal gravity g_x / g [-], in [-0.2, 0.2], non-zero;
            case "shear" only (float).
        strain: relative change of the periodic width [-], in [-0.01, 0.01], non-zero (negative
            compresses); case "lateral" only (float).
        point_force, point_force_x: downward and horizontal (+x) force on the loaded disk in units
            of the pile's mean disk weight [-], each in [-100, 100], not both zero (default 5 and
            0); case "point" only (float).
        point_x: where the force acts, a fraction of the period [-], in [0, 1): the loaded disk is
            the one whose top is highest among those the vertical x = point_x W crosses (float).
        mode: change at once, or linearly over ``ramp_time`` (cases "gravity", "shear" and
            "point"; a lateral strain is applied at once) ({"step", "ramp"}).
        ramp_time: duration of the ramp [s], >= 0 (used with mode = "ramp") (float).
    """

    key: ClassVar[str] = "perturb"
    case: Literal["gravity", "shear", "lateral", "point"] = "gravity"
    factor: float = _field(0.9, POSITIVE)
    shear: float = _field(0.02, Range(-0.2, 0.2))
    strain: float = _field(-1e-4, Range(-0.01, 0.01))
    point_force: float = _field(5.0, Range(-100.0, 100.0))
    point_force_x: float = _field(0.0, Range(-100.0, 100.0))
    point_x: float = _field(0.5, Range(0.0, 1.0, hi_open=True))
    mode: Literal["step", "ramp"] = "step"
    ramp_time: float = _field(0.05, NON_NEGATIVE)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("shear", "strain"):
            if getattr(self, name) == 0.0:
                raise ConfigError(f"perturb.{name} = 0.0: must be non-zero")
        if self.point_force == 0.0 and self.point_force_x == 0.0:
            raise ConfigError("perturb.point_force = 0.0: must be non-zero where "
                              "perturb.point_force_x is 0")


@dataclass(frozen=True)
class OutputConfig(Section):
    """``[output]``.

    Attributes:
        checkpoint_every: steps between two checkpoints of a running protocol, >= 1 (int).
    """

    key: ClassVar[str] = "output"
    checkpoint_every: int = _field(200_000, AT_LEAST_ONE)


@dataclass(frozen=True)
class PairCollision:
    """Normal collision of one pair kind, for reports.

    Attributes:
        d1: diameter of the first disk [m] (float).
        d2: diameter of the second disk [m]; None for the base (float or None).
        m_eff: reduced mass [kg] (float).
        eta_n: normal dashpot acting on the pair [kg/s] (float).
        damping_ratio: ``eta_n / (2 sqrt(kn m_eff))`` [-] (float).
        e_clamped, e_unclamped: restitution with and without the no-attraction clamp [-] (float).
        t_contact: clamped contact duration [s] (float).
        steps_per_contact: ``t_contact / dt`` [-] (float).
    """

    d1: float
    d2: float | None
    m_eff: float
    eta_n: float
    damping_ratio: float
    e_clamped: float
    e_unclamped: float
    t_contact: float
    steps_per_contact: float


@dataclass(frozen=True)
class RunConfig(Section):
    """A whole run: top-level keys and one field per section.

    Attributes:
        seed: seed of the random generator, >= 0 (int).
        particles, contact, box, gravity, integration: the ``[particles]``, ``[contact]``,
            ``[box]``, ``[gravity]``, ``[integration]`` tables (Section).
        units_config: the ``[units]`` table; :attr:`units` is the resulting
            unit system (UnitsConfig).
        deposition, relax, perturb, output: the protocol: ``[deposition]``, ``[relax]``,
            ``[perturb]``, ``[output]`` (Section).
    """

    key: ClassVar[str] = ""
    seed: int = _field(1, NON_NEGATIVE)
    particles: ParticlesConfig = field(default_factory=ParticlesConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    box: BoxConfig = field(default_factory=BoxConfig)
    gravity: GravityConfig = field(default_factory=GravityConfig)
    integration: IntegrationConfig = field(default_factory=IntegrationConfig)
    units_config: UnitsConfig = field(default_factory=UnitsConfig)
    deposition: DepositionConfig = field(default_factory=DepositionConfig)
    relax: RelaxConfig = field(default_factory=RelaxConfig)
    perturb: PerturbConfig = field(default_factory=PerturbConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        t_contact = shortest_contact_duration(self.contact_law(), self.particles.masses)
        limit = t_contact / MIN_STEPS_PER_CONTACT
        if not self.integration.dt <= limit:
            raise ConfigError(
                f"integration.dt = {self.integration.dt!r}: must be <= {limit:.4g} s, "
                f"1/{MIN_STEPS_PER_CONTACT} of the shortest contact duration {t_contact:.4g} s")

    @property
    def d_max(self) -> float:
        """Largest disk diameter [m]."""
        return max(self.particles.diameters)

    @property
    def box_width(self) -> float:
        """Periodic box width [m]."""
        return self.box.width_dmax * self.d_max

    @property
    def skin(self) -> float:
        """Largest Verlet skin [m]."""
        return self.integration.skin_dmax * self.d_max

    @property
    def skin_min(self) -> float:
        """Smallest Verlet skin [m]."""
        return self.integration.skin_min_dmax * self.d_max

    @property
    def units(self) -> Units:
        """The paper's unit system: ``l`` from ``[units]``, areal density and g of this run."""
        return Units(length=self.units_config.length,
                     areal_density=self.particles.areal_density, g=self.gravity.g)

    def contact_law(self) -> ContactLaw:
        """The engine's contact law; in restitution mode ``eta_n`` is replaced per pair."""
        c = self.contact
        if c.damping == "restitution":
            eta_n, zeta = 0.0, damping_ratio_for_restitution(c.restitution)
        else:
            eta_n, zeta = c.eta_n, 0.0
        return ContactLaw(kn=c.kn, kt=c.kt, eta_n=eta_n, eta_t=c.eta_t, mu=c.mu,
                          mu_base=c.mu_base, damping_ratio_n=zeta)

    def collisions(self) -> list[PairCollision]:
        """Normal collision of every disk-disk size pair, then of every size on the base."""
        law = self.contact_law()
        d = self.particles.diameters
        out = []
        for p in pair_kinds(self.particles.masses):
            eta = law.eta_n_pair(p.m_eff)
            e, t_contact = clamped_collision(law.kn, eta, p.m_eff)
            out.append(PairCollision(
                d1=d[p.i], d2=None if p.j is None else d[p.j], m_eff=p.m_eff, eta_n=eta,
                damping_ratio=damping_ratio(law.kn, eta, p.m_eff), e_clamped=e,
                e_unclamped=unclamped_restitution(law.kn, eta, p.m_eff), t_contact=t_contact,
                steps_per_contact=t_contact / self.integration.dt))
        return out


S = TypeVar("S", bound=Section)


# mypy rejects a default for a parameter typed by a TypeVar (python/mypy#3737)
def from_dict(data: Mapping[str, Any], cls: type[S] = RunConfig) -> S:  # type: ignore[assignment]
    """Build the section ``cls`` (by default a whole :class:`RunConfig`) from nested mappings.

    Missing keys take their defaults; unknown keys, wrong types and out-of-range values raise
    :class:`ConfigError`.
    """
    hints = _hints(cls)
    by_key = {}
    for f in fields(cls):
        hint = hints[f.name]
        is_section = isinstance(hint, type) and issubclass(hint, Section)
        by_key[hint.key if is_section else f.name] = (f.name, hint if is_section else None)
    kwargs = {}
    for key, value in data.items():
        if key not in by_key:
            raise ConfigError(f"unknown key {_qualify(cls.key, key)!r} "
                              f"(allowed: {', '.join(by_key)})")
        name, section = by_key[key]
        if section is None:
            kwargs[name] = value
        elif isinstance(value, Mapping):
            kwargs[name] = from_dict(value, section)
        else:
            raise _type_error(key, value, "table")
    return cls(**kwargs)


def override(cfg: RunConfig, changes: Mapping[str, Any]) -> RunConfig:
    """``cfg`` with ``changes`` = {"section.key": value} applied (None values skipped),
    validated like a config file (:class:`ConfigError` naming the key)."""
    d = cfg.to_dict()
    for dotted, value in changes.items():
        if value is not None:
            section, key = dotted.split(".")
            d[section][key] = value
    return from_dict(d)


def loads(text: str) -> RunConfig:
    """Parse a TOML document into a validated :class:`RunConfig`."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"invalid TOML: {err}") from None
    return from_dict(data)


def load(path: str | PathLike[str]) -> RunConfig:
    """Read and validate a TOML file; every error names the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or err
        raise ConfigError(f"{path}: cannot read: {reason}") from None
    try:
        return loads(text)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _toml_string(s: str) -> str:
    escaped = s.replace("\\", "\\\\").replace('"', '\\"')
    return '"' + re.sub(r"[\x00-\x1f\x7f]", lambda m: f"\\u{ord(m.group()):04x}", escaped) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, list):
        return "[" + ", ".join(map(_toml_value, value)) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as a TOML value")


def _toml_lines(table: Mapping[str, Any], header: str) -> list[str]:
    """Lines of one table (scalars first), then of its sub-tables under dotted headers."""
    lines = [f"[{header}]"] if header else []
    subtables = []
    for key, value in table.items():
        key = key if _BARE_KEY.fullmatch(key) else _toml_string(key)
        if isinstance(value, Mapping):
            subtables.append((_qualify(header, key), value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for sub_header, sub in subtables:
        lines += ["", *_toml_lines(sub, sub_header)]
    return lines


def same_config(text: str, cfg: "RunConfig") -> bool:
    """Whether a stored configuration (a run file's TOML ``text``) resolves to ``cfg``.
    Compared as resolved configurations, not as text, so keys diskpile added since the file
    was written take their defaults and an older run folder is still recognised."""
    try:
        return loads(text) == cfg
    except (ConfigError, ValueError):
        return False


def dumps(cfg: Section) -> str:
    """The configuration as TOML text that :func:`loads` reads back to an equal object."""
    return "\n".join(_toml_lines(cfg.to_dict(), "")) + "\n"
