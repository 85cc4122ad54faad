"""LAMMPS input for the paper's protocol: data files and one input deck.

The deck runs the protocol of :mod:`diskpile.protocol` in LAMMPS's own script language
(``run`` loops, ``if``/``jump``, equal- and atom-style variables), so one ``lmp -in deck``
does the whole experiment; diskpile only reads what it prints (lines starting with ``@``)
and the dumps it writes at the end of each stored stage.

Physics (SI units, ``units si``, ``dimension 2``, ``atom_style sphere``)::

    pair_style granular
    pair_coeff * * hooke KN ETA_N tangential linear_history KT ETA_T/ETA_N MU
                   damping velocity limit_damping
    fix base all wall/gran granular <the same, with MU_BASE> yplane 0.0 NULL contacts
    fix grav all gravity v_g vector 0 -1 0     # g is a variable: the perturbation sets it
    fix nve all nve/sphere disc                # I = m r^2 / 2
    fix 2d all enforce2d

``hooke`` + ``damping velocity`` gives fn = kn delta + eta_n v_n exactly (not mass scaled);
``limit_damping`` clamps it at zero as diskpile does; ``linear_history`` takes its dashpot
as a multiple of the normal one, so xt = eta_t / eta_n. Masses are set per atom type (one
type per distinct (radius, mass), ``set type T mass M``), never from a density.

Rest and settling are tested every ``relax.check_every`` steps with the same bounds as
:func:`diskpile.relax.rest_criteria`, written as LAMMPS reductions (docs/lammps.md lists
where they differ: the force scale is the mean normal contact force, not the mean
|contact force|; contacts are touching pairs, not pairs with fn > 0).

Room: the protocol rendered as a LAMMPS input deck and data files. Imports ``config``,
``deposit``, ``errors``, ``runfile``, ``stages``, ``state``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import RunConfig
from ..deposit import draw_radii, layer_order, release_positions
from ..errors import DiskpileError
from ..runfile import atomic_write_text
from ..stages import BY_NAME, STORED, Deposit, Perturb, Relax, Stage
from ..state import State

DECK = "in.diskpile"
LOG = "log.lammps"
#: per-atom columns of a stage's atom dump, in order
ATOM_COLUMNS = ("id", "type", "x", "y", "ix", "iy", "vx", "vy", "omegaz", "fx", "fy", "tqz",
                "radius", "mass", "f_base[1]", "f_base[2]", "f_base[3]")
#: per-contact columns of a stage's contact dump: atom ids, normal force [N], tangential
#: force on the first atom (x, y) [N], x_first - x_second (x, y) [m]
CONTACT_COLUMNS = ("c_pi[1]", "c_pi[2]", "c_pl[1]", "c_pl[2]", "c_pl[3]", "c_pl[4]",
                   "c_pl[5]")


class DeckError(DiskpileError, ValueError):
    """A configuration the LAMMPS backend cannot express (one line naming the key)."""


@dataclass(frozen=True)
class Types:
    """Atom types: one per distinct (radius, mass).

    Attributes:
        radius, mass: (T,) radius [m] and mass [kg] of each type (type k + 1 in LAMMPS).
    """

    radius: np.ndarray
    mass: np.ndarray

    @classmethod
    def of(cls, radius: np.ndarray, mass: np.ndarray) -> tuple[Types, np.ndarray]:
        """The types of disks with (N,) ``radius`` and ``mass``, and each disk's type
        index (N,) (0-based)."""
        keys, index = np.unique(np.stack([radius, mass], axis=1), axis=0, return_inverse=True)
        return cls(keys[:, 0].copy(), keys[:, 1].copy()), index.reshape(-1)

    def set_masses(self) -> list[str]:
        """``set type`` commands giving every atom its type's mass."""
        return [f"set type {k + 1} mass {_num(m)}" for k, m in enumerate(self.mass)]


def _num(x) -> str:
    """A number as LAMMPS reads it back exactly (shortest round-trip repr)."""
    return repr(float(x))


def _contact_args(cfg: RunConfig, mu: float) -> str:
    c = cfg.contact
    if cfg.integration.folds != "rounded":
        raise DeckError("integration.folds = 'exact': the LAMMPS backend folds positions in "
                        "the box's coordinates at its own reneighbourings (only 'rounded')")
    if c.damping != "eta":
        raise DeckError("contact.damping = 'restitution': the LAMMPS backend supports only "
                        "'eta' (a constant dashpot; LAMMPS would scale eta_t per pair)")
    if c.eta_n == 0.0 and c.eta_t > 0.0:
        raise DeckError(f"contact.eta_t = {c.eta_t!r} with contact.eta_n = 0: LAMMPS sets the "
                        "tangential dashpot as a multiple of the normal one")
    xt = c.eta_t / c.eta_n if c.eta_n > 0 else 0.0
    return (f"hooke {c.kn!r} {c.eta_n!r} tangential linear_history {c.kt!r} {xt!r} {mu!r} "
            "damping velocity limit_damping")


def _data_file(path: Path, width: float, height: float, types: Types, ids, type_index,
               pos, image=None, vel=None, omega=None):
    """Write a LAMMPS data file (atom_style sphere) atomically; lengths in m.

    Args:
        ids: (N,) atom ids (diskpile index + 1); type_index: (N,) 0-based types.
        pos: (N, 2) [m]; image: (N,) x image counts; vel (N, 2) [m/s]; omega (N,) [rad/s].
    """
    dz = float(types.radius.max())
    lines = ["diskpile disks (LAMMPS data file, units si)", "", f"{len(ids)} atoms",
             f"{len(types.radius)} atom types", "", f"0.0 {_num(width)} xlo xhi",
             f"{_num(-2 * dz)} {_num(height)} ylo yhi", f"{_num(-dz)} {_num(dz)} zlo zhi", "",
             "Atoms # sphere", ""]
    img = np.zeros(len(ids), np.int64) if image is None else image
    for a, t, (x, y), ix in zip(ids, type_index, pos, img):
        # diameter, a placeholder density (masses are set per type), x y z, images
        lines.append(f"{a} {t + 1} {_num(2 * types.radius[t])} 1.0 {_num(x)} {_num(y)} 0.0 "
                     f"{int(ix)} 0 0")
    if vel is not None:
        lines += ["", "Velocities", ""]
        lines += [f"{a} {_num(vx)} {_num(vy)} 0.0 0.0 0.0 {_num(w)}"
                  for a, (vx, vy), w in zip(ids, vel, omega)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _checks(duration: float, every_time: float) -> int:
    """Number of checks (one per ``every_time`` [s]) until ``duration`` [s] has passed."""
    return max(0, math.ceil(duration / every_time - 1e-9))


class Deck:
    """The data files and input deck of one protocol run in a folder.

    Args:
        cfg: the run configuration.
        folder: where the files go (created).
        stages: consecutive protocol stages (see :data:`diskpile.protocol.STAGES`).
        start: the State to start from when the first stage is not "deposit" (its
            springs are dropped: LAMMPS cannot load contact history), under g =
            ``cfg.gravity.g`` as in :class:`diskpile.protocol.Experiment`.
        restart: instead, a LAMMPS restart file in ``folder`` to resume from, one that
            this deck wrote at the end of a stored stage (:meth:`restart_file`; contact
            history, masses, step and time included).
        point: (disk index, F_x, F_y [N]) of the load case "point" (the force at the end
            of a ramp).

    At the end of "deposit" and of a "relax" that came to rest the deck writes a restart
    file (through a temporary name, then ``shell mv``) and prints ``@saved STAGE``.
    """

    def __init__(self, cfg: RunConfig, folder, stages, start: State | None = None,
                 restart: str | None = None, point: tuple | None = None):
        self.cfg = cfg
        self.point = point
        self.folder = Path(folder)
        self.stages = tuple(stages)
        self.start = start
        self.restart = restart
        self.g0 = cfg.gravity.g
        self.every = cfg.relax.check_every
        self.every_time = self.every * cfg.integration.dt
        self.pair = _contact_args(cfg, cfg.contact.mu)
        self.wall = _contact_args(cfg, cfg.contact.mu_base)

    @property
    def n_layers(self) -> int:
        """Deposition layers."""
        return math.ceil(self.cfg.particles.n / self.cfg.deposition.per_layer)

    def write(self) -> Path:
        """Write the data files and the deck; returns the deck's path."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.restart is not None:
            first = f"read_restart {self.restart}"
        elif self.stages[0] == "deposit":
            first = self._write_layers()
        else:
            first = self._write_start()
        body = [*self._header(first)]
        render = {Deposit: self._deposit, Relax: self._rest, Perturb: self._perturb}
        for stage in (BY_NAME[name] for name in self.stages):
            body += render[type(stage)](stage)
            if stage.stored is not None:
                body += self._store(stage.name)
        body += ["label finish", 'print "@end"']
        return atomic_write_text(self.folder / DECK, "\n".join(body) + "\n")

    @staticmethod
    def restart_file(stage: str) -> str:
        """The restart file written at the end of ``stage`` (a key of STORED)."""
        return f"stage_{STORED[stage]}.restart"

    # -- data files ---------------------------------------------------------------------
    def _write_layers(self) -> str:
        """One data file per deposition layer. The first layer is released on the empty
        base (floor at the gap); the others are drawn with the floor at 0 and shifted by
        the deck to the gap above the pile top when it releases them."""
        cfg, dep = self.cfg, self.cfg.deposition
        radii = draw_radii(cfg, np.random.default_rng([cfg.seed, 0]))
        mass = cfg.particles.areal_density * np.pi * radii**2
        self.types, type_index = Types.of(radii, mass)
        band, gap = dep.band_dmax * cfg.d_max, dep.gap_dmax * cfg.d_max
        # the release bands stacked on each other bound the pile; the box also grows (fm)
        height = self.n_layers * (band + gap) + 2 * cfg.d_max
        for k in range(self.n_layers):
            sl = slice(k * dep.per_layer, (k + 1) * dep.per_layer)
            floor = gap if k == 0 else 0.0
            pos = release_positions(radii[sl], floor, cfg.box_width, band,
                                    np.random.default_rng([cfg.seed, 1, k]))
            order = layer_order(pos, dep.numbering)
            ids = np.arange(len(radii))[sl] + 1
            _data_file(self.folder / f"layer_{k}.data", cfg.box_width, height,
                       self.types, ids, type_index[sl][order], pos[order])
        return "read_data layer_0.data"

    def _write_start(self) -> str:
        s = self.start
        assert s is not None            # called for a deck with a start state only
        if s.box.width != self.cfg.box_width or not s.box.has_base:
            raise DeckError(f"the start state's box (width {s.box.width:.6g} m) is not the "
                            f"configuration's ({self.cfg.box_width:.6g} m with a base)")
        self.types, type_index = Types.of(s.radius, s.mass)
        top = float(np.max(s.pos[:, 1] + s.radius))
        _data_file(self.folder / "start.data", s.box.width, 2 * top + 2 * self.cfg.d_max,
                   self.types, np.arange(s.n) + 1, type_index, s.pos, s.image[:, 0], s.vel,
                   s.omega)
        return "read_data start.data"

    # -- the deck -----------------------------------------------------------------------
    def _header(self, read: str) -> list[str]:
        cfg, rule = self.cfg, self.cfg.relax
        # the speed bound as diskpile.relax.RestCriteria.satisfied applies it
        speeds = f"c_maxs[2]<{rule.max_speed!r}" if rule.fast_fraction == 0 else \
            f"c_sums[9]<={rule.fast_fraction!r}*c_sums[1]"
        # a restart file brings units, dimension, atom style, boundaries and masses
        box = [] if self.restart else ["units si", "dimension 2", "atom_style sphere",
                                       "boundary p fm p"]
        masses = [] if self.restart else self.types.set_masses()
        return [
            "# diskpile protocol on LAMMPS (written by diskpile; docs/lammps.md)",
            *box, "processors * 1 1", "comm_modify vel yes", read, *masses,
            "pair_style granular", f"pair_coeff * * {self.pair}",
            f"neighbor {cfg.skin!r} bin", "neigh_modify delay 0 every 1 check yes",
            f"timestep {cfg.integration.dt!r}",
            f"fix base all wall/gran granular {self.wall} yplane 0.0 NULL contacts",
            f"variable g equal {self.g0!r}",
            "fix grav all gravity v_g vector 0 -1 0",
            "fix nve all nve/sphere disc", "fix 2d all enforce2d",
            # the rest criteria (diskpile.relax.rest_criteria) as reductions
            "variable spd atom sqrt(vx*vx+vy*vy)",
            "compute cn all contact/atom",
            "variable nc atom c_cn+f_base[1]",
            f"variable carry atom v_nc>={rule.rattler_contacts}",
            "compute om all property/atom omegaz",
            "variable ke atom 0.5*mass*(vx*vx+vy*vy)+0.25*mass*radius*radius*c_om*c_om",
            "variable fnet atom v_carry*sqrt(fx*fx+fy*fy)",
            "variable cke atom v_carry*v_ke",
            "variable cspd atom v_carry*v_spd",
            f"variable fast atom v_carry*(v_spd>={rule.max_speed!r})",
            "variable ytop atom y+radius",
            "variable pe atom mass*v_g*y",
            "compute sums all reduce sum v_carry v_fnet v_cke v_nc f_base[1] f_base[3] v_ke "
            "v_pe v_fast",
            "compute maxs all reduce max v_spd v_cspd v_ytop",
            "compute pl all pair/local force p1 p2 p10 p11 cutoff radius",
            "compute pi all property/local patom1 patom2 cutoff radius",
            "compute fsum all reduce sum c_pl[1] inputs local",
            "compute isum all reduce sum c_pi[1] inputs local",
            "variable contacts equal (c_sums[4]+c_sums[5])/2",
            "variable ncarry equal ternary(c_sums[1]>0,c_sums[1],1)",
            "variable fmean equal (c_fsum+c_sums[6])/ternary(v_contacts>0,v_contacts,1)",
            "variable unb equal (c_sums[2]/v_ncarry)/ternary(v_fmean>0,v_fmean,1e-300)",
            f"variable ok equal (c_sums[1]>0)&&(v_contacts>0)&&(v_unb<{rule.unbalanced!r})"
            f"&&({speeds})&&(c_sums[3]/v_ncarry<{rule.kinetic_per_disk!r})",
            "variable vmax equal c_maxs[1]",
            "variable layer equal 0",
            # thermo on the last step of every run keeps the computes current between runs
            f"thermo {self.every}",
            "thermo_style custom step time c_sums[1] c_maxs[1] c_fsum c_isum v_unb v_ok",
            "thermo_modify norm no",
            'print "@start"',
        ]

    def _report(self, stage: str) -> str:
        """The progress line of one check."""
        return (f'print "@ {stage} $(step) $(time:%.10g) ${{layer}} $(c_sums[7]:%.6g) '
                "$(c_maxs[1]:%.6g) $(v_unb:%.6g) $(v_contacts) $(c_sums[5]) $(v_g:%.10g) "
                '$(c_sums[8]:%.6g) $(c_maxs[2]:%.6g)"')

    def _run(self, pre: bool = False) -> str:
        return f"run {self.every} pre {'yes' if pre else 'no'} post no"

    def _deposit(self, stage: Stage) -> list[str]:
        dep = self.cfg.deposition
        n_min = _checks(dep.min_layer_time, self.every_time)
        n_max = max(1, _checks(dep.max_layer_time, self.every_time))
        gap = dep.gap_dmax * self.cfg.d_max
        return [
            "variable layer equal 1",
            "label deposit_layer",
            "variable n equal 0",
            self._run(pre=True),
            "label deposit_check",
            "variable n equal $(v_n+1)",
            self._report("deposit"),
            f'if "(${{n}} < {n_min}) || ((${{vmax}} >= {dep.settle_speed!r}) && '
            f'(${{n}} < {n_max}))" then "{self._run()}" "jump SELF deposit_check"',
            f'if "${{layer}} >= {self.n_layers}" then "jump SELF deposit_done"',
            f"read_data layer_$(v_layer:%.0f).data add merge shift 0.0 "
            f"$(c_maxs[3]+{gap!r}:%.17g) 0.0",
            *self.types.set_masses(),
            "variable layer equal $(v_layer+1)",
            "jump SELF deposit_layer",
            "label deposit_done",
            'print "@stage deposit done $(step) $(time:%.17g) $(v_g:%.17g)"',
        ]

    def _rest(self, stage: Stage) -> list[str]:
        rule, name = self.cfg.relax, stage.name
        n_hold = 1 + _checks(rule.hold_time, self.every_time)
        n_max = math.floor(rule.max_time / self.every_time + 1e-9)
        return [
            "variable n equal 0", "variable nh equal 0",
            "variable status string not_at_rest",
            self._run(),
            f"label {name}_check",
            "variable n equal $(v_n+1)",
            "variable nh equal $(v_ok*(v_nh+1))",
            self._report(name),
            f'if "${{nh}} >= {n_hold}" then "variable status string at_rest" '
            f'"jump SELF {name}_done"',
            f'if "${{n}} > {n_max}" then "jump SELF {name}_done"',
            self._run(),
            f"jump SELF {name}_check",
            f"label {name}_done",
            f'print "@stage {name} ${{status}} $(step) $(time:%.17g) $(v_g:%.17g)"',
        ]

    def _perturb(self, stage: Stage) -> list[str]:
        """The load case: gravity times ``factor`` (``fix grav``'s variable), an added
        horizontal gravity (``fix addforce`` of m g_x on every disk) or a point force
        (``fix addforce`` on the one disk of :attr:`point`); a lateral strain has no
        LAMMPS form here (:class:`DeckError`)."""
        p = self.cfg.perturb
        g0 = self.g0
        if p.mode == "step" or p.ramp_time == 0.0:
            frac = "1.0"
        else:
            ramp = f"v_n*{self.every_time!r}/{p.ramp_time!r}"
            frac = f"$(ternary({ramp}<1.0,{ramp},1.0):%.17g)"
        if p.case == "lateral":
            raise DeckError("the lateral case has no LAMMPS form: change_box remaps the "
                            "positions but not the contacts' tangential-spring history "
                            "(docs/anisotropy.md); run it natively")
        if p.case == "gravity":
            setup, load = [], [f"variable g equal $({g0!r}*(1.0+({p.factor!r}-1.0)*v_frac)"
                                ":%.17g)"]
        elif p.case == "shear":
            setup = ["variable gx equal 0.0", "variable fshear atom mass*v_gx",
                     "fix shear all addforce v_fshear 0.0 0.0"]
            load = [f"variable gx equal $({p.shear * g0!r}*v_frac:%.17g)"]
        else:
            if self.point is None:
                raise DeckError("the point case needs the loaded disk (Deck point=)")
            disk, fx, fy = self.point
            setup = [f"group loaded id {int(disk) + 1}", "variable fpx equal 0.0",
                     "variable fpy equal 0.0", "fix point loaded addforce v_fpx v_fpy 0.0"]
            load = [f"variable fpx equal $({fx!r}*v_frac:%.17g)",
                    f"variable fpy equal $({fy!r}*v_frac:%.17g)"]
        return [
            *setup,
            "variable n equal 0",
            self._run(),
            "label perturb_check",
            "variable n equal $(v_n+1)",
            f"variable frac equal {frac}",
            *load,
            self._report("perturb"),
            f'if "${{frac}} < 1.0" then "{self._run()}" "jump SELF perturb_check"',
            'print "@stage perturb done $(step) $(time:%.17g) $(v_g:%.17g)"',
        ]

    def _store(self, stage: str) -> list[str]:
        """Dump the state at the end of a stored stage; stop after a failed relaxation."""
        name = STORED[stage]
        lines = [
            f"write_dump all custom stage_{name}.atoms {' '.join(ATOM_COLUMNS)} "
            "modify sort id format float %.17g",
            f"write_dump all local stage_{name}.contacts {' '.join(CONTACT_COLUMNS)} "
            "modify format float %.17g",
        ]
        if stage != "deposit":
            lines.append('if "${status} == not_at_rest" then "jump SELF finish"')
        if stage != "relax_after":
            part = self.restart_file(stage) + ".part"
            lines += [f"write_restart {part}", f"shell mv {part} {self.restart_file(stage)}",
                      f'print "@saved {stage}"']
        return lines
