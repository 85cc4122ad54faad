"""The pile on LAMMPS, 2D, in three configurations: one preparation each, then timed runs.

* :data:`GRANULAR`: ``pair_style granular`` hooke / linear_history / damping velocity, the
  Table-1 law exactly (a constant dashpot eta for every pair), as the backend writes it;
* :data:`HOOKE`: ``pair_style gran/hooke/history`` with ``fix wall/gran hooke/history``, the
  style a LAMMPS user picks for speed: the same linear spring, history spring and Coulomb
  cap, but a mass-scaled dashpot m_eff gamma. gamma_n = gamma_t = eta / m_eff of the mixed
  7.6-8.0 mm pair (6 590 1/s), so eta is exact for that pair type, 5 % high for 8.0-8.0 and
  5 % low for 7.6-7.6 pairs, and about twice Table 1's on the base (m_eff = m there);
  the dashpot does no work on a pile at rest, so the speed is what it measures;
* :data:`HOOKE_OMP`: the same with the OPENMP package's ``/omp`` styles (``-sf omp``, one
  thread per rank).

LAMMPS cannot load contact history from a data file, so :func:`prepare` writes the pile's
positions (velocities and springs zero) with :class:`diskpile.lammps.Deck` (its data file,
atom types and per-type masses, and its ``pair_coeff`` / ``wall/gran`` arguments of the
Table-1 law), lets LAMMPS settle it back to rest at a 10x larger dt with a viscous drag
(``fix viscous``), then without, and writes a restart file: that keeps the pair and base
spring history. Every timed run (:func:`run`) reads the restart on 1 or more ranks, runs a
warm-up at the benchmark dt, prints the at-rest check, and runs the timed steps; the time
is LAMMPS's own "Loop time" of that last ``run``.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

from common import DT, G, PeerError, Result, config_for

from diskpile.config import RunConfig
from diskpile.lammps import Deck, DeckError, LammpsError, command_line

RELAX_DT = 3.16e-6
#: steps at RELAX_DT with the drag, then without; the drag [kg/s] (about critical for
#: the slowest pile modes, ~400 rad/s, of a 3.2e-4 kg disk)
RELAX_DRAG_STEPS, RELAX_FREE_STEPS, DRAG = 20_000, 10_000, 0.25
RESTART = "relaxed.restart"
LOOP = re.compile(r"^Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps", re.MULTILINE)
CHECK = re.compile(r"^@check (\S+) (\S+) (\S+)", re.MULTILINE)


def _hooke(cfg: RunConfig) -> str:
    """``Kn Kt gamma_n gamma_t xmu dampflag`` of gran/hooke/history (module docstring)."""
    law = cfg.contact_law()
    m = sorted(set(cfg.particles.masses))
    m_eff = m[0] * m[-1] / (m[0] + m[-1])
    gamma = law.eta_n / m_eff
    return f"{law.kn!r} {law.kt!r} {gamma!r} {gamma * law.eta_t / law.eta_n!r} {law.mu!r} 1"


class Style:
    """One LAMMPS configuration of the pile: its pair style, wall and launcher suffix."""

    def __init__(self, name: str, hooke: bool, suffix: tuple[str, ...] = ()):
        self.name, self.hooke, self.suffix = name, hooke, suffix

    def physics(self, deck: Deck, cfg: RunConfig, dt: float) -> list[str]:
        """Law, neighbour list, base, gravity and integrator (after read_data or
        read_restart: a restart restores the pair and wall springs into the pair style
        and fix re-made under the same names)."""
        if self.hooke:
            law = [f"pair_style gran/hooke/history {_hooke(cfg)}", "pair_coeff * *"]
            wall = f"fix base all wall/gran hooke/history {_hooke(cfg)} yplane 0.0 NULL contacts"
        else:
            law = ["pair_style granular", f"pair_coeff * * {deck.pair}"]
            wall = f"fix base all wall/gran granular {deck.wall} yplane 0.0 NULL contacts"
        # the skin diskpile sizes for a pile at rest (integration.skin_min_dmax x D_max, as
        # YADE gets it): 0.01 D_max steps the 495-disk pile 4.8 % faster than 0.1 D_max
        # (gran/hooke/history, one rank, 5 runs in turns), and check yes rebuilds as needed
        return [
            *law, "comm_modify vel yes",
            f"neighbor {cfg.skin_min!r} bin", "neigh_modify delay 0 every 1 check yes",
            f"timestep {dt!r}", wall, f"fix grav all gravity {G!r} vector 0 -1 0",
            "fix nve all nve/sphere disc", "fix 2d all enforce2d",
        ]

    def prepare(self, st, folder: Path, timeout: float = 3600.0):
        """Write the pile, settle it on LAMMPS and write the restart; returns what
        :meth:`run` takes."""
        return prepare(self, st, folder, timeout)

    def run(self, prep, cores: int, warmup: int, steps: int) -> Result:
        """One timed run of ``steps`` steps on ``cores`` MPI ranks."""
        return run(self, prep, cores, warmup, steps)


def _lmp(folder: Path, deck_name: str, ranks: int, timeout: float,
         suffix: tuple[str, ...] = ()) -> str:
    try:
        cmd = command_line(ranks) + [*suffix, "-in", deck_name, "-log", "none", "-nonbuf"]
    except LammpsError as err:
        raise PeerError(str(err)) from None
    try:
        out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True, check=False,
                             timeout=timeout)
    except subprocess.TimeoutExpired:
        raise PeerError(f"LAMMPS ran past {timeout:.0f} s in {folder}") from None
    if out.returncode != 0:
        err = [ln for ln in (out.stdout + out.stderr).splitlines() if "ERROR" in ln]
        tail = err or (out.stdout + out.stderr).strip().splitlines()[-3:]
        raise PeerError(f"LAMMPS failed (exit {out.returncode}): {' | '.join(tail)}")
    return out.stdout


def prepare(style: Style, st, folder: Path, timeout: float = 3600.0
            ) -> tuple[Path, Deck, RunConfig]:
    """Write the pile, settle it on LAMMPS in ``style`` and write the restart; returns what
    :func:`run` takes."""
    folder.mkdir(parents=True, exist_ok=True)
    cfg = config_for(st)
    start = st.replace(vel=st.vel * 0.0, omega=st.omega * 0.0)
    deck = Deck(cfg, folder, ("relax",), start=start)
    try:
        deck.write()  # start.data (and the protocol deck, unused here)
    except DeckError as err:
        raise PeerError(f"LAMMPS data file: {err}") from None
    lines = ["units si", "dimension 2", "atom_style sphere", "boundary p fm p",
             "processors * 1 1", "read_data start.data", *deck.types.set_masses(),
             *style.physics(deck, cfg, RELAX_DT),
             f"fix drag all viscous {DRAG!r}", "thermo 0", f"run {RELAX_DRAG_STEPS}",
             "unfix drag", f"run {RELAX_FREE_STEPS}", f"write_restart {RESTART}"]
    (folder / "in.prepare").write_text("\n".join(lines) + "\n")
    _lmp(folder, "in.prepare", 1, timeout, style.suffix)
    return folder, deck, cfg


def run(style: Style, prep, cores: int, warmup: int, steps: int) -> Result:
    """One timed run of ``steps`` steps on ``cores`` MPI ranks in ``style``."""
    folder, deck, cfg = prep
    lines = ["processors * 1 1", f"read_restart {RESTART}", *style.physics(deck, cfg, DT),
             "compute cn all contact/atom",
             "variable w atom mass*" + repr(G),
             "compute sums all reduce sum c_cn f_base[1] f_base[3] v_w",
             "thermo_style custom step c_sums[1] c_sums[2] c_sums[3] c_sums[4]",
             f"thermo {warmup}", f"run {warmup}",
             'print "@check $(c_sums[1]/2+c_sums[2]) $(c_sums[3]:%.17g) $(c_sums[4]:%.17g)"',
             f"thermo {steps}", f"run {steps}"]
    name = f"in.run{cores}"
    (folder / name).write_text("\n".join(lines) + "\n")
    out = _lmp(folder, name, cores, timeout=600.0 + steps * len(deck.start.radius) / 1e5,
               suffix=style.suffix)
    loops, check = LOOP.findall(out), CHECK.search(out)
    if len(loops) != 2 or check is None or int(loops[-1][2]) != steps:
        raise PeerError(f"LAMMPS output without the check or loop times in {folder}")
    contacts, base, weight = (float(v) for v in check.groups())
    return Result(wall=float(loops[-1][0]), base=base, weight=weight,
                  contacts=round(contacts))



GRANULAR = Style("granular", hooke=False)
HOOKE = Style("gran/hooke/history", hooke=True)
HOOKE_OMP = Style("gran/hooke/history/omp", hooke=True, suffix=("-sf", "omp", "-pk", "omp", "1"))
