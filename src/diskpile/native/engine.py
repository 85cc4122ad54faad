"""The native engine: a State, a ContactLaw and gravity, stepped by the numba kernels.

``Engine`` owns mutable copies of the State's arrays while it runs and hands out frozen
:class:`~diskpile.state.State` snapshots. Python sees the run only between chunks of
steps: neighbour rebuilds, diagnostics and observers happen there, never per step::

    engine = Engine(state, law, dt=3.16e-7, gravity=10.0)
    engine.advance(100_000)
    state = engine.state()

Room: the one class that moves between Python objects and the kernels. Imports ``box``,
``contacts``, ``diagnostics``, ``errors``, ``law``, ``native.check``, ``native.contact``,
``native.layout``, ``native.loop``, ``native.neighbors``, ``relax``, ``state``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ..box import Box
from ..contacts import SLIDING, overlaps
from ..diagnostics import Diagnostics
from ..errors import DiskpileError
from ..law import ContactLaw
from ..relax import RestCriteria
from ..state import ContactForces, Neighbors, State
from . import check, layout, loop
from .contact import MAX_OVERLAP, overlap_limit
from .layout import FX, FY, KI, KM, TH, TQ, VX, VY, W, X, Y
from .neighbors import FRAMES, NeighborList


class BlowUpError(DiskpileError, RuntimeError):
    """The integration became unphysical (non-finite values or a large overlap)."""


class Engine:
    """Velocity-Verlet DEM of disks with the linear spring-dashpot-Coulomb law.

    Args:
        state: initial :class:`State`. When it carries a neighbour list for all its disks,
            its forces and list are taken as they are, so a saved State continues bit for
            bit; otherwise (a new State, or disks appended by
            :func:`diskpile.state.add_disks`) the list is rebuilt, carrying the springs of
            the pairs it had, and the forces are evaluated afresh.
        law: the :class:`ContactLaw`.
        dt: time step [s].
        gravity: acceleration of gravity [m/s^2]: a number g acting along -y, or a
            vector (gx, gy).
        skin: largest Verlet skin [m]; default 0.1 x the largest diameter.
        skin_min: smallest Verlet skin [m]; default skin / 10. Each neighbour-list build
            sizes the skin to the fastest disk, ``2 * REBUILD_STEPS * v_max * dt`` within
            [skin_min, skin], and a call of :meth:`advance` rebuilds a list whose skin is
            more than twice that size (a pile come to rest). Pass ``skin_min = skin`` for
            a fixed skin. The force law does not depend on the skin (pairs apart add
            nothing, the rest keep their order); with ``folds = "rounded"`` the
            trajectory's rounding does: each build folds the positions into the box
            (x - k * width), and when that happens depends on the skin, so another skin
            gives another realization of a chaotic pile (measured: the paper's pile, seed
            2, dt 3.16e-6 s, deposited at skin_dmax 0.1 and 0.2: disks up to 1.7 cm apart).
        threads: 1 runs the serial kernel; more runs the multithreaded twin (same bits).
        folds: "rounded" (the default) keeps the positions in the box's coordinates;
            "exact" holds them in a frame where every fold and every pair separation is
            exact (:func:`~diskpile.native.neighbors.binade_frame`, the periods rounded
            to it), so the trajectory is the same bits for any skin, any rebuild
            schedule and any number of threads; each disk's skin is then sized to its
            own speed (``NeighborList(per_disk=True)``), and a State's list is listed
            anew (a State keeps one skin). The States handed out are in the box's
            coordinates either way.
    """

    _image: np.ndarray          # copies of the State's, set by name in __init__
    _mass: np.ndarray
    _inertia: np.ndarray

    def __init__(self, state: State, law: ContactLaw, dt: float, gravity: float = 10.0,
                 skin: float | None = None, threads: int = 1,
                 skin_min: float | None = None, folds: str = "rounded"):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads!r}")
        if folds not in FRAMES:
            raise ValueError(f"folds must be 'rounded' or 'exact', got {folds!r}")
        self.law = law
        self._dt = float(dt)
        self.threads = int(threads)
        # the engine's frame: the box's own coordinates, or (exact folds) the box's corner
        # at an origin where every fold and pair separation is exact, the periods
        # rounded to it (neighbors.binade_frame)
        self._frame = FRAMES[folds]
        self._width, ox = self._frame(float(state.box.width))
        self._height, oy = self._frame(float(state.box.height)) if state.box.height \
            else (0.0, 0.0)
        self._origin = np.array([ox, oy])
        self.box = Box(self._width, self._height or None)
        self._law = law.as_array()
        self._time = float(state.time)
        self._step = int(state.step)
        self._phase = loop.AT_STEP
        for name in ("image", "mass", "inertia"):
            setattr(self, "_" + name, np.array(getattr(state, name), copy=True))
        self._external = None
        self.set_gravity(gravity)
        self._radius = np.array(state.radius, copy=True)
        self._lim = overlap_limit(self._radius)
        # the packed records the kernels run on, and named views of their columns
        self._kin = layout.pack_disks(state.pos, state.vel, state.omega, state.radius,
                                      self._mass, self._inertia, self._dt)
        if folds == "exact":
            self._kin[:, X:Y + 1] += self._origin
        self._acc = np.zeros((state.n, layout.ACC_FIELDS))
        self._theta = self._acc[:, TH]
        self._theta[:] = state.theta
        self._pos = self._kin[:, X:Y + 1]
        self._vel = self._kin[:, VX:VY + 1]
        self._omega = self._kin[:, W]
        self._force = self._acc[:, FX:FY + 1]
        self._torque = self._acc[:, TQ]
        self._force[:] = state.force
        self._torque[:] = state.torque
        nb = state.neighbors
        skin_max = float(0.2 * state.radius.max() if skin is None else skin)
        skin_min = float(skin_max / 10 if skin_min is None else skin_min)
        if not 0 < skin_min <= skin_max:
            raise ValueError(f"skin_min must lie in (0, skin = {skin_max:g}], "
                             f"got {skin_min!r}")
        self.nlist = NeighborList(self._radius, self._mass, self._law, self._width,
                                  self._height, skin_max, skin_min, self._origin,
                                  per_disk=folds == "exact")
        if nb is None or len(nb.ref_pos) != state.n:
            self._xi_base = np.zeros(state.n)
            carry = None
            if nb is not None:
                carry = nb.pairs, nb.xi
                self._xi_base[:len(nb.xi_base)] = nb.xi_base
            self._rebuild(carry=carry)
            self._fn_base = np.zeros(state.n)
            self._ft_base = np.zeros(state.n)
            self._compute_forces()
        else:
            c = state.contacts
            assert c is not None        # a State with its list has the list's forces
            self._xi_base = nb.xi_base.copy()
            self._fn_base, self._ft_base = c.fn_base.copy(), c.ft_base.copy()
            if self.nlist.per_disk:
                # a State keeps one skin, not each disk's: list anew, the springs and
                # forces carried (with exact folds when a list is built changes no bit)
                self._rebuild(carry=(nb.pairs, nb.xi, c.fn, c.ft))
            else:
                self.nlist.restore(nb.pairs, nb.shift, nb.xi, c.fn, c.ft,
                                   nb.ref_pos + self._origin, nb.skin, self._nchunk())

    # -- neighbour list -----------------------------------------------------------------
    @property
    def skin(self) -> float:
        """The skin [m] of the current neighbour list (with exact folds, each disk having
        its own, the largest)."""
        return self.nlist.skin

    def _rebuild(self, skin: float | None = None, carry=None):
        """List the pairs anew (``skin`` [m]: default sized to the fastest disk)."""
        self.nlist.rebuild(self._pos, self._image, self._vel, self.dt, self._nchunk(), skin,
                           carry)

    def _nchunk(self) -> int:
        """Chunks of disks, one per thread actually used."""
        # numba.config's options are set at import from the environment: not declared
        return max(1, min(self.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]

    @property
    def dt(self) -> float:
        """Time step [s]; setting it re-derives the kick factors of the disk record."""
        return self._dt

    @dt.setter
    def dt(self, value: float):
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"dt must be a positive number, got {value!r}")
        self._dt = float(value)
        self._kin[:, KM], self._kin[:, KI] = layout.kick_factors(
            self._dt, self._mass, self._inertia)

    def _advance(self, nsteps: int, phase: int, dt: float):
        nl = self.nlist
        return loop.advance(self._kin, self._acc, self._mass, nl.idx, nl.prs,
                              self._xi_base, self._fn_base, self._ft_base, nl.ref,
                              self._height, self._body, self._law, dt, nl.half,
                              self._lim, nsteps, phase, self._nchunk() > 1)

    def _compute_forces(self):
        """Forces at the current state, springs and velocities unchanged (dt = 0)."""
        layout.reset_forces(self._acc, self._body)
        done, status, bad, _ = self._advance(0, loop.PENDING, 0.0)
        if status == loop.BAD:
            self._check_blow_up()

    # -- stepping -----------------------------------------------------------------------
    def set_gravity(self, g):
        """Set gravity [m/s^2] (a number g along -y, or (gx, gy)) for the following steps;
        the forces already computed keep the old value until the next step."""
        vec = np.array([0.0, -g], dtype=np.float64) if np.ndim(g) == 0 else \
            np.array(g, dtype=np.float64).reshape(2)
        if not np.all(np.isfinite(vec)):
            raise ValueError(f"gravity must be finite, got {g!r}")
        self._g = vec
        self.gravity = g
        self._body = layout.body_forces(self._mass, self._g, self._external)

    def set_external(self, force):
        """Set an external force on every disk [N], (N, 2) (e.g. a point force on one
        disk), or None for none, for the following steps (added to gravity; the forces
        already computed keep the old value until the next step)."""
        if force is not None:
            force = np.array(force, dtype=np.float64).reshape(len(self._mass), 2)
            if not np.all(np.isfinite(force)):
                raise ValueError("external forces must be finite")
        self._external = force
        self._body = layout.body_forces(self._mass, self._g, force)

    def strain_width(self, strain: float):
        """Stretch the pile at once by the affine lateral strain ``strain`` [-]: the period
        and every x become (1 + strain) times larger (negative: compression), velocities
        and y unchanged.

        The tangential spring of every touching pair takes the affine part of its relative
        tangential displacement, xi += strain d_x n_y (d = x_j - x_i, n = d / |d|; the
        engine's xi integrates (v_i - v_j).t, t = (-n_y, n_x)), as if the strain had been
        applied slowly without relaxation; the base is stretched with the pile (the base
        springs are unchanged: a flat base has no x to follow). Then the list is rebuilt
        and the forces recomputed (the normal springs see the new overlaps). The state
        is not at rest afterwards: relax it.
        """
        f = 1.0 + float(strain)
        if not (f > 0 and math.isfinite(f)):
            raise ValueError(f"strain must be finite and > -1, got {strain!r}")
        nl = self.nlist
        i, j = nl.pairs[:, 0], nl.pairs[:, 1]
        d = self._pos[j] + nl.shift * self.box.periods - self._pos[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        touch = dist < self._radius[i] + self._radius[j]
        nl.prs.xi[touch] += strain * d[touch, 0] * d[touch, 1] / dist[touch]
        x = (self._pos[:, 0] - self._origin[0]) * f
        self._width, self._origin[0] = self._frame(self._width * f)
        self._pos[:, 0] = x + self._origin[0]
        nl.width = self._width
        nl.origin[0] = self._origin[0]
        self.box = Box(self._width, self.box.height)
        self._rebuild()
        self._compute_forces()

    def advance(self, nsteps: int) -> int:
        """Advance ``nsteps`` steps; returns the number taken (always ``nsteps``).

        Raises:
            BlowUpError: on a non-finite velocity or an overlap above 5 % of a radius; the
                engine then holds the bad state, so keep the last good snapshot yourself.
        """
        left = int(nsteps)
        if self.threads > 1:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
        sized = self.nlist.sized_skin(self._vel, self.dt)
        if left > 0 and self._phase == loop.AT_STEP and self.skin > 2.0 * sized:
            self._rebuild()     # slowed down: a thinner skin (each disk's) lists fewer pairs
        while left > 0 or self._phase == loop.PENDING:
            done, status, disk, self._phase = self._advance(left, self._phase, self.dt)
            left -= done
            self._step += done
            self._time += done * self.dt
            if status == loop.REBUILD:
                self._check_finite()
                self._rebuild()
            elif status == loop.BAD:
                self._check_blow_up()
        self._check_finite()
        return int(nsteps)

    def _check_finite(self):
        """Raise :class:`BlowUpError` when a position or velocity is not finite (the step
        loops leave this test to the rebuild a NaN position always asks for)."""
        if not np.isfinite(self._kin[:, :W + 1]).all():
            self._check_blow_up()

    def _check_blow_up(self):
        """After the kernel flagged a step: raise :class:`BlowUpError` when a velocity is
        non-finite or an overlap exceeds MAX_OVERLAP of the smaller radius of its pair
        (the kernel's test is a cheaper bound, so a flag may be a near miss: the run
        then goes on)."""
        bad_vel = ~np.all(np.isfinite(self._kin[:, :W + 1]), axis=1)
        delta, base = overlaps(self.state(copy=False))
        i, j = self.nlist.pairs[:, 0], self.nlist.pairs[:, 1]
        ratio = delta / np.minimum(self._radius[i], self._radius[j])
        worst = np.zeros(len(self._radius))
        np.maximum.at(worst, i, ratio)
        np.maximum.at(worst, j, ratio)
        worst = np.maximum(worst, base / self._radius)
        if bad_vel.any():
            disk = int(np.argmax(bad_vel))
            why = "non-finite position or velocity"
        elif worst.max(initial=0.0) > MAX_OVERLAP:
            disk = int(np.argmax(worst))
            why = (f"overlap {100 * worst[disk]:.3g} % of a radius exceeds "
                   f"{100 * MAX_OVERLAP:g} %")
        else:
            return
        where = f"at step {self._step} (t = {self._time:.6g} s), disk {disk}"
        raise BlowUpError(f"{why} {where}: dt = {self.dt:.3g} s is likely too large for "
                          f"kn = {self.law.kn:.3g} N/m (or the stiffness too small for the "
                          f"load)")

    def run(self, nsteps: int, every: int = 1000):
        """Generator: advance ``nsteps`` steps, yielding :class:`Diagnostics` every
        ``every`` steps and at the end."""
        left = int(nsteps)
        while left > 0:
            k = min(every, left)
            self.advance(k)
            left -= k
            yield self.diagnostics()

    # -- output -------------------------------------------------------------------------
    def state(self, copy: bool = True) -> State:
        """Frozen snapshot of the current state: copies, or with ``copy=False`` views of the
        engine's own arrays, valid only until the engine moves on (the protocol's checks
        read them at once; a copy of 10^5 disks costs ~20 ms). The positions and the
        list's reference positions are new arrays either way: they are taken from the
        engine's frame into the box's coordinates (see ``folds``)."""
        box, nl = self.box, self.nlist
        c = np.copy if copy else (lambda a: a)
        return State(box=box, pos=self._pos - self._origin, image=c(self._image),
                     vel=c(self._vel),
                     theta=c(self._theta), omega=c(self._omega), radius=c(self._radius),
                     mass=c(self._mass), inertia=c(self._inertia), force=c(self._force),
                     torque=c(self._torque),
                     neighbors=Neighbors(c(nl.pairs), c(nl.shift), c(nl.prs.xi),
                                         c(self._xi_base), nl.ref - self._origin,
                                         self.skin),
                     contacts=ContactForces(c(nl.prs.fn), c(nl.prs.ft), c(self._fn_base),
                                            c(self._ft_base)),
                     time=self._time, step=self._step)

    @property
    def step(self) -> int:
        """The current step, counted from the start of the run (the State's ``step``)."""
        return self._step

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._time

    def diagnostics(self) -> Diagnostics:
        """Diagnostics of the current state."""
        return self.check()[0]

    def check(self, rattler_contacts: int = 2,
              fast_speed: float = math.inf) -> tuple[Diagnostics, RestCriteria]:
        """The protocol's check of the current state, compiled (:mod:`.check`): its
        :class:`Diagnostics` and :class:`~diskpile.relax.RestCriteria` for a rule of
        ``rattler_contacts`` and ``max_speed`` = ``fast_speed`` [m/s]. The same numbers,
        to rounding, as :func:`~diskpile.diagnostics.diagnostics` and
        :func:`~diskpile.relax.rest_criteria` of :meth:`state`."""
        nl = self.nlist
        v = check.pile_sums(self._kin, self._acc, self._image, self._mass, self._inertia,
                            nl.pairs, nl.shift, nl.prs.xi, nl.prs.fn, nl.prs.ft,
                            self._xi_base, self._fn_base, self._ft_base, self._width,
                            self._height, self._origin, self._law, self._g, SLIDING,
                            int(rattler_contacts), float(fast_speed))
        f = dict(zip(check.FIELDS, v.tolist()))
        d = Diagnostics(step=self._step, time=self._time, kinetic=f["kinetic"],
                        elastic=f["elastic"], potential=f["potential"],
                        max_speed=f["max_speed"], unbalanced=f["unbalanced"],
                        contacts=int(f["contacts"]), base_contacts=int(f["base_contacts"]),
                        sliding=int(f["sliding"]))
        rest = RestCriteria(unbalanced=f["unbalanced_carrying"],
                            max_speed=f["max_speed_carrying"],
                            kinetic_per_disk=f["kinetic_per_disk"], rattlers=int(f["rattlers"]),
                            rattler_max_speed=f["rattler_max_speed"],
                            contacts=int(f["force_contacts"]), fast=int(f["fast"]),
                            carrying=int(f["carrying"]))
        return d, rest
