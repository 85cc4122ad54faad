"""The native engine: a State, a ContactLaw and gravity, stepped by the numba kernels.

``Engine`` owns mutable copies of the State's arrays while it runs and hands out frozen
:class:`~diskpile.state.State` snapshots. Python sees the run only between chunks of
steps: neighbour rebuilds, diagnostics and observers happen there, never per step::

    engine = Engine(state, law, dt=3.16e-7, gravity=10.0)
    for diag in engine.run(100_000, every=1000):   # a Diagnostics every 1000 steps
        ...
    state = engine.state()
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from . import kernel, neighbors
from .errors import DiskpileError
from .box import Box
from .law import ContactLaw
from .state import ContactForces, Neighbors, State

#: the skin of a new neighbour list lasts about this many steps at the fastest disk's speed
#: (a 495-disk list builds in ~10 steps' time, so builds then cost ~2 %)
REBUILD_STEPS = 500


class BlowUpError(DiskpileError, RuntimeError):
    """The integration became unphysical (non-finite values or a large overlap)."""


@dataclass(frozen=True)
class Diagnostics:
    """Whole-pile diagnostics at one instant.

    Attributes:
        step: steps taken; time: simulated time [s].
        kinetic: translational + rotational kinetic energy [J].
        elastic: energy stored in the normal and tangential springs [J].
        potential: gravitational energy sum m g y [J] (0 in a y-periodic box).
        max_speed: largest disk speed [m/s].
        unbalanced: mean |net force on a disk| / mean |contact force| [-] (nan without
            contacts).
        contacts: touching pairs, base contacts included; base_contacts: of which base.
        sliding: contacts at the Coulomb limit.
    """

    step: int
    time: float
    kinetic: float
    elastic: float
    potential: float
    max_speed: float
    unbalanced: float
    contacts: int
    base_contacts: int
    sliding: int

    @property
    def energy(self) -> float:
        """Total mechanical energy kinetic + elastic + potential [J]."""
        return self.kinetic + self.elastic + self.potential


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
            [skin_min, skin], and a call of :meth:`step` rebuilds a list whose skin is
            more than twice that size (a pile come to rest). Pass ``skin_min = skin`` for
            a fixed skin. Forces never depend on the skin (pairs apart add nothing, the
            rest keep their order), only the work per step does.
        threads: 1 runs the serial kernel; more runs the multithreaded twin (same bits).
    """

    def __init__(self, state: State, law: ContactLaw, dt: float, gravity: float = 10.0,
                 skin: float | None = None, threads: int = 1,
                 skin_min: float | None = None):
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be a positive number, got {dt!r}")
        if threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads!r}")
        self.law = law
        self._dt = float(dt)
        self.threads = int(threads)
        self.box = state.box
        self._width = float(state.box.width)
        self._height = float(state.box.height or 0.0)
        self._law = law.as_array()
        self._time = float(state.time)
        self._step = int(state.step)
        self._phase = kernel.AT_STEP
        for name in ("image", "mass", "inertia"):
            setattr(self, "_" + name, np.array(getattr(state, name), copy=True))
        self._external = None
        self.set_gravity(gravity)
        self._radius = np.array(state.radius, copy=True)
        self._lim = kernel.overlap_limit(self._radius)
        # the packed records the kernels run on, and named views of their columns
        self._D = kernel.pack_disks(state.pos, state.vel, state.omega, state.radius,
                                    self._mass, self._inertia, self._dt)
        self._A = np.zeros((state.n, kernel.FORCE_FIELDS))
        self._theta = self._A[:, kernel.TH]
        self._theta[:] = state.theta
        self._pos = self._D[:, kernel.X:kernel.Y + 1]
        self._vel = self._D[:, kernel.VX:kernel.VY + 1]
        self._omega = self._D[:, kernel.W]
        self._force = self._A[:, kernel.FX:kernel.FY + 1]
        self._torque = self._A[:, kernel.TQ]
        self._force[:] = state.force
        self._torque[:] = state.torque
        nb = state.neighbors
        self.skin_max = float(0.2 * state.radius.max() if skin is None else skin)
        self.skin_min = float(self.skin_max / 10 if skin_min is None else skin_min)
        if not 0 < self.skin_min <= self.skin_max:
            raise ValueError(f"skin_min must lie in (0, skin = {self.skin_max:g}], "
                             f"got {self.skin_min!r}")
        if nb is None or len(nb.ref_pos) != state.n:
            self.skin = self._sized_skin()
            self._xi_base = np.zeros(state.n)
            if nb is not None:
                self._pairs, self._xi = nb.pairs, nb.xi
                self._xi_base[:len(nb.xi_base)] = nb.xi_base
            self._rebuild()
            self._fn_base = np.zeros(state.n)
            self._ft_base = np.zeros(state.n)
            self._compute_forces()
        else:
            self.skin = float(nb.skin)
            self._pairs, self._shift = nb.pairs.copy(), nb.shift.copy()
            c = state.contacts
            self._set_pairs(nb.xi, c.fn, c.ft)
            self._xi_base = nb.xi_base.copy()
            self._ref = nb.ref_pos.copy()
            self._fn_base, self._ft_base = c.fn_base.copy(), c.ft_base.copy()
            self._index()

    # -- neighbour list -----------------------------------------------------------------
    def _sized_skin(self) -> float:
        """The skin [m] for a list built now: ``2 * REBUILD_STEPS * v_max * dt`` within
        [skin_min, skin_max]."""
        vmax = float(np.sqrt(np.max(self._vel[:, 0]**2 + self._vel[:, 1]**2, initial=0.0)))
        want = 2.0 * REBUILD_STEPS * vmax * self.dt
        return float(min(self.skin_max, max(self.skin_min, want))) if math.isfinite(want) \
            else self.skin_max

    def _rebuild(self, skin: float | None = None):
        """Fold the positions and list the pairs anew (``skin`` [m]: default sized)."""
        self.skin = self._sized_skin() if skin is None else skin
        neighbors.fold(self._pos, self._image, self._width, self._height)
        pairs, shift = neighbors.build(self._pos, self._radius, self._width, self._height,
                                       self.skin)
        old = getattr(self, "_pairs", None)
        xi = np.zeros(len(pairs)) if old is None else \
            neighbors.carry_history(old, self._xi, pairs, len(self._radius))
        self._pairs, self._shift = pairs, shift
        self._set_pairs(xi)
        self._ref = self._pos.copy()
        self._index()

    def _set_pairs(self, xi, fn=0.0, ft=0.0):
        """The pair arrays of the current list (springs ``xi`` [m], forces [N] or zero),
        with ``_xi``, ``_fn``, ``_ft`` naming three of them."""
        self._prs = kernel.pairs_of(xi, self._shift, self._width, self._height, fn, ft)
        self._xi, self._fn, self._ft = self._prs.xi, self._prs.fn, self._prs.ft

    def _index(self):
        self._idx = kernel.index(self._pairs, self._radius, self._mass, self._law,
                                 self._nchunk())

    def _nchunk(self) -> int:
        """Chunks of disks, one per thread actually used."""
        return max(1, min(self.threads, numba.config.NUMBA_NUM_THREADS))

    @property
    def dt(self) -> float:
        """Time step [s]; setting it re-derives the kick factors of the disk record."""
        return self._dt

    @dt.setter
    def dt(self, value: float):
        if not (value > 0 and math.isfinite(value)):
            raise ValueError(f"dt must be a positive number, got {value!r}")
        self._dt = float(value)
        self._D[:, kernel.KM], self._D[:, kernel.KI] = kernel.kick_factors(
            self._dt, self._mass, self._inertia)

    def _advance(self, nsteps: int, phase: int, dt: float):
        return kernel.advance(self._D, self._A, self._mass, self._idx, self._prs,
                              self._xi_base, self._fn_base, self._ft_base, self._ref,
                              self._height, self._body, self._law, dt, 0.5 * self.skin,
                              self._lim, nsteps, phase, self._nchunk() > 1)

    def _compute_forces(self):
        """Forces at the current state, springs and velocities unchanged (dt = 0)."""
        kernel.reset_forces(self._A, self._body)
        done, status, bad, _ = self._advance(0, kernel.PENDING, 0.0)
        if status == kernel.BAD:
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
        self._body = kernel.body_forces(self._mass, self._g, self._external)

    def set_external(self, force):
        """Set an external force on every disk [N], (N, 2) (e.g. a point force on one
        disk), or None for none, for the following steps (added to gravity; the forces
        already computed keep the old value until the next step)."""
        if force is not None:
            force = np.array(force, dtype=np.float64).reshape(len(self._mass), 2)
            if not np.all(np.isfinite(force)):
                raise ValueError("external forces must be finite")
        self._external = force
        self._body = kernel.body_forces(self._mass, self._g, force)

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
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        d = self._pos[j] + self._shift * self.box.periods - self._pos[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        touch = dist < self._radius[i] + self._radius[j]
        self._xi[touch] += strain * d[touch, 0] * d[touch, 1] / dist[touch]
        self._pos[:, 0] *= f
        self._width *= f
        self.box = Box(self._width, self.box.height)
        self._rebuild()
        self._compute_forces()

    def step(self, nsteps: int) -> int:
        """Advance ``nsteps`` steps; returns the number taken (always ``nsteps``).

        Raises:
            BlowUpError: on a non-finite velocity or an overlap above 5 % of a radius; the
                engine then holds the bad state, so keep the last good snapshot yourself.
        """
        left = int(nsteps)
        if self.threads > 1:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        sized = self._sized_skin()
        if left > 0 and self._phase == kernel.AT_STEP and self.skin > 2.0 * sized:
            self._rebuild(sized)        # slowed down: a thinner skin lists fewer pairs
        while left > 0 or self._phase == kernel.PENDING:
            done, status, disk, self._phase = self._advance(left, self._phase, self.dt)
            left -= done
            self._step += done
            self._time += done * self.dt
            if status == kernel.REBUILD:
                self._check_finite()
                self._rebuild()
            elif status == kernel.BAD:
                self._check_blow_up()
        self._check_finite()
        return int(nsteps)

    def _check_finite(self):
        """Raise :class:`BlowUpError` when a position or velocity is not finite (the step
        loops leave this test to the rebuild a NaN position always asks for)."""
        if not np.isfinite(self._D[:, :kernel.W + 1]).all():
            self._check_blow_up()

    def _check_blow_up(self):
        """After the kernel flagged a step: raise :class:`BlowUpError` when a velocity is
        non-finite or an overlap exceeds MAX_OVERLAP of the smaller radius of its pair
        (the kernel's test is a cheaper bound, so a flag may be a near miss: the run
        then goes on)."""
        bad_vel = ~np.all(np.isfinite(self._D[:, :kernel.W + 1]), axis=1)
        delta, base = overlaps(self.state())
        i, j = self._pairs[:, 0], self._pairs[:, 1]
        ratio = delta / np.minimum(self._radius[i], self._radius[j])
        worst = np.zeros(len(self._radius))
        np.maximum.at(worst, i, ratio)
        np.maximum.at(worst, j, ratio)
        worst = np.maximum(worst, base / self._radius)
        if bad_vel.any():
            disk = int(np.argmax(bad_vel))
            why = "non-finite position or velocity"
        elif worst.max(initial=0.0) > kernel.MAX_OVERLAP:
            disk = int(np.argmax(worst))
            why = (f"overlap {100 * worst[disk]:.3g} % of a radius exceeds "
                   f"{100 * kernel.MAX_OVERLAP:g} %")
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
            self.step(k)
            left -= k
            yield self.diagnostics()

    # -- output -------------------------------------------------------------------------
    def state(self) -> State:
        """Frozen snapshot of the current state (copies)."""
        box = self.box
        return State(box=box, pos=self._pos.copy(), image=self._image.copy(),
                     vel=self._vel.copy(), theta=self._theta.copy(),
                     omega=self._omega.copy(), radius=self._radius.copy(),
                     mass=self._mass.copy(), inertia=self._inertia.copy(),
                     force=self._force.copy(), torque=self._torque.copy(),
                     neighbors=Neighbors(self._pairs.copy(), self._shift.copy(),
                                         self._xi.copy(), self._xi_base.copy(),
                                         self._ref.copy(), self.skin),
                     contacts=ContactForces(self._fn.copy(), self._ft.copy(),
                                            self._fn_base.copy(), self._ft_base.copy()),
                     time=self._time, step=self._step)

    @property
    def steps(self) -> int:
        """Steps taken since the start of the run (the State's ``step``)."""
        return self._step

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._time

    def diagnostics(self) -> Diagnostics:
        """Diagnostics of the current state."""
        return diagnostics(self.state(), self.law, self.gravity)


def overlaps(state: State) -> tuple[np.ndarray, np.ndarray]:
    """Overlaps [m] of the listed pairs (P,) and of each disk with the base (N,) (0 where
    apart)."""
    nb = state.neighbors
    i, j = nb.pairs[:, 0], nb.pairs[:, 1]
    d = state.pos[j] + nb.shift * state.box.periods - state.pos[i]
    delta = np.maximum(state.radius[i] + state.radius[j] - np.hypot(d[:, 0], d[:, 1]), 0.0)
    if state.box.has_base:
        base = np.maximum(state.radius - state.pos[:, 1], 0.0)
    else:
        base = np.zeros(state.n)
    return delta, base


def diagnostics(state: State, law: ContactLaw, gravity) -> Diagnostics:
    """Compute :class:`Diagnostics` of a State (NumPy; cheap next to the stepping).

    ``gravity`` is g [m/s^2] along -y or a vector (gx, gy), as for :class:`Engine`."""
    c = state.contacts
    delta, dbase = overlaps(state)
    touch = delta > 0
    btouch = dbase > 0
    kin = 0.5 * float(np.sum(state.mass * np.sum(state.vel**2, axis=1))
                      + np.sum(state.inertia * state.omega**2))
    xi, xib = state.neighbors.xi, state.neighbors.xi_base
    ela = 0.5 * float(law.kn * (np.sum(delta**2) + np.sum(dbase**2))
                      + law.kt * (np.sum(xi[touch]**2) + np.sum(xib[btouch]**2)))
    gvec = np.array([0.0, -gravity]) if np.ndim(gravity) == 0 else np.asarray(gravity)
    pot = -float(np.sum(state.mass * (state.unwrapped @ gvec))) if state.box.has_base else 0.0
    fmag = np.concatenate([np.hypot(c.fn, c.ft)[touch], np.hypot(c.fn_base, c.ft_base)[btouch]])
    unb = float(np.mean(np.hypot(state.force[:, 0], state.force[:, 1])) / np.mean(fmag)) \
        if fmag.size and np.mean(fmag) > 0 else float("nan")
    slide = int(np.sum(touch & (c.fn > 0) & (np.abs(c.ft) >= law.mu * c.fn * (1 - 1e-12)))
                + np.sum(btouch & (c.fn_base > 0)
                         & (np.abs(c.ft_base) >= law.mu_base * c.fn_base * (1 - 1e-12))))
    speed = np.hypot(state.vel[:, 0], state.vel[:, 1])
    return Diagnostics(step=state.step, time=state.time, kinetic=kin, elastic=ela,
                       potential=pot, max_speed=float(speed.max()) if state.n else 0.0,
                       unbalanced=unb, contacts=int(touch.sum() + btouch.sum()),
                       base_contacts=int(btouch.sum()), sliding=slide)
