"""Incremental quasi-static path of a rest state under a changing gravity: the frozen
network updated step by step with the contacts that open, close, slide and stick again.

The frozen network (:mod:`diskpile.theory.frozen`) is the pile's response to an
infinitesimal load; a finite unloading changes the network on the way. This module
follows the path g0 -> g1 -> ... in load steps of at most ``step`` g0, with the
engine's contact law without its dashpots (linear normal spring kn on the overlap,
tangential spring kt capped at mu fn, ``mu_base`` on the base) and the kinematics of the
frozen network linearised about the rest state (normals and arms fixed: the
displacements are ~1e-4 of a radius). The state of the path is, per candidate pair (the
rest state's contacts and the pairs, base included, within ``max_gap`` of touching),
the overlap ``delta`` [m] (negative: a gap) and the tangential force ``ft`` [N]; a pair
carries force iff delta > 0, fn = kn delta.

One load step dg (an *elastic predictor, plastic corrector* scheme, the return mapping
of computational plasticity; Simo & Hughes, Computational Inelasticity, 1998, ch. 1-3):

1. the contacts at their cap after the previous step are *sliding* (kt -> 0), the others
   stick (kn, kt); :func:`diskpile.theory.frozen.solve_unilateral` solves the step,
   opening the contacts that would go into tension and freeing those that would pass
   their cap within it (``extra`` carries the out-of-balance force left by step 4);
2. the sliding law is solved to a fixed point within the step: every sliding or freed
   contact ends the step at ft = s mu fn (s its sliding direction, fn its force at the
   step's end), and the change of its force is a load on the step, solved again until
   those forces change by less than ``SETTLE`` of the largest cap (the exact law couples
   dft to dfn, a non-symmetric stiffness; as a load it keeps every solve symmetric). A
   sliding contact whose elastic trial ft + kt Delta.t no longer passes its cap in its
   sliding direction has stopped or reversed: it sticks (kt back). At most
   ``MAX_STICK_ITERATIONS`` solves, else the step is halved;
3. every pair's overlap moves by -Delta.n of the step; a gap that closes (delta > 0)
   makes a new contact with fn = kn delta and ft = 0; an opened contact keeps its gap;
   a sticking contact keeps its trial ft (within the cone by step 1); the dissipation of
   the step is |ft| |ft_trial - ft| / kt summed over the contacts that slid;
4. what the forces of step 3 leave out of balance (against the rest state's own, the rest
   criterion's, left alone) is added to the next step's load, so that errors do not
   accumulate.

Tests: with no event the path is the frozen network's linear response; it is the same for
steps of 1 % to 0.25 % of g within 1e-3. Where a step meets a mechanism (a disk or cluster
left without a stable support by the contacts that opened or slide: the pile would
rearrange dynamically, which no quasi-static path follows), the step is halved down to
``min_step``; the path then ends there (``breakdown``, the load factor reached, and the
reason). Disks left without any force-carrying contact are fixed and their load counted
as ``lost_load`` (as in the frozen network).

Room: the incremental network path of an unloading (contacts open, close, slide, stick).
Imports ``contacts``, ``frame``, ``theory.frozen``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..frame import Frame
from ..contacts import near_pairs
from .frozen import FrozenError, displaced_frame, network, solve_unilateral

__all__ = ["Breakdown", "PathState", "Path", "candidates", "start", "advance", "cycle_paths"]


class Breakdown(FrozenError):
    """The path met a mechanism at ``gravity`` [m/s^2] (one line, the reason)."""

    def __init__(self, message: str, gravity: float):
        super().__init__(message)
        self.gravity = gravity


@dataclass(frozen=True)
class PathState:
    """One point of the path (arrays over the P candidate pairs of :func:`candidates`).

    Attributes:
        gravity: g at this point [m/s^2].
        q: (3N,) displacement from the rest state (u_x, u_y, theta per disk) [m, m, rad].
        delta: (P,) overlap [m] (negative: the gap of a pair not in contact).
        ft: (P,) tangential force on i along the rest state's tangent [N].
        dissipated: frictional energy dissipated since the rest state [J].
        steps, solves: load steps and linear solves taken since the rest state.
        lost_load: the largest ``lost_load`` of a step so far [-].
    """

    gravity: float
    q: np.ndarray
    delta: np.ndarray
    ft: np.ndarray
    dissipated: float = 0.0
    steps: int = 0
    solves: int = 0
    lost_load: float = 0.0


@dataclass(frozen=True)
class Path:
    """The candidate pairs of a rest state and the constant parts of its path.

    Attributes:
        frame: the rest state's Frame extended by the candidate pairs (P of them; those
            out of contact with fn = ft = 0), the geometry every step is linearised on.
        contact: (P,) pairs in contact (fn > 0) in the rest state.
        kn, kt, mu: the contact law [N/m, N/m, -]; mu_c: (P,) mu or mu_base per pair.
        r0: (3N,) the rest state's own out-of-balance generalised force [N, N, N m].
        bn, bt: (P, 3N) maps q -> Delta.n, Delta.t of every pair (:class:`Network`).
    """

    frame: Frame
    contact: np.ndarray
    kn: float
    kt: float
    mu_c: np.ndarray
    r0: np.ndarray
    bn: Any         # scipy.sparse matrices
    bt: Any

    def fn(self, st: PathState) -> np.ndarray:
        """(P,) normal forces kn max(delta, 0) at ``st`` [N]."""
        return self.kn * np.maximum(st.delta, 0.0)

    def imbalance(self, st: PathState) -> np.ndarray:
        """(3N,) the out-of-balance generalised force at ``st`` (gravity + contacts)."""
        f = np.zeros((self.frame.n, 3))
        f[:, 1] = -self.frame.mass * st.gravity
        return f.ravel() + self.bn.T @ self.fn(st) - self.bt.T @ st.ft

    def frame_at(self, st: PathState) -> Frame:
        """The Frame of ``st``: disks displaced by q, the force-carrying pairs as its
        contacts (normals from the displaced centres), gravity ``st.gravity``."""
        on = st.delta > 0
        fr = self.frame
        sub = dataclasses.replace(fr, i=fr.i[on], j=fr.j[on], normal=fr.normal[on],
                                  fn=fr.fn[on], ft=fr.ft[on])
        q = st.q.reshape(-1, 3)
        return displaced_frame(sub, q[:, :2], self.fn(st)[on], st.ft[on], st.gravity)

    def changes(self, st: PathState) -> dict:
        """Pairs opened, closed and at the Coulomb cap at ``st`` relative to the rest
        state (counts, as :func:`diskpile.analysis.contact_changes`), and the masks."""
        on = st.delta > 0
        cap = self.mu_c * self.fn(st)
        sliding = on & (np.abs(st.ft) >= (1.0 - 1e-3) * cap)
        return {"opened": int(np.sum(self.contact & ~on)),
                "closed": int(np.sum(~self.contact & on)),
                "sliding": int(sliding.sum()), "opened_mask": self.contact & ~on,
                "closed_mask": ~self.contact & on, "sliding_mask": sliding}


def candidates(before: Frame, max_gap: float) -> Frame:
    """``before`` with the disk pairs and base gaps within ``max_gap`` [m] of touching
    that are not its contacts appended as pairs without force (normals along the
    minimum-image branch; the base's (0, -1))."""
    have = set(zip(before.i.tolist(), before.j.tolist()))
    have |= {(b, a) for a, b in have}
    i, j, _ = near_pairs(before.pos, before.radius, before.width, max_gap)
    new = np.array([(a, b) for a, b in zip(i.tolist(), j.tolist())
                    if a != b and (a, b) not in have], np.int64).reshape(-1, 2)
    d = before.pos[new[:, 1]] - before.pos[new[:, 0]]
    d = before.box.min_image(d)
    nrm = d / np.hypot(*d.T)[:, None]
    touching = set(before.i[before.base].tolist())
    low = np.flatnonzero(before.pos[:, 1] - before.radius <= max_gap)
    low = np.array([k for k in low.tolist() if k not in touching], np.int64)
    ii = np.concatenate([before.i, new[:, 0], low])
    jj = np.concatenate([before.j, new[:, 1], np.full(len(low), -1)])
    normal = np.concatenate([before.normal, nrm, np.tile([0.0, -1.0], (len(low), 1))])
    zeros = np.zeros(len(new) + len(low))
    return dataclasses.replace(before, i=ii, j=jj, normal=normal,
                               fn=np.concatenate([before.fn, zeros]),
                               ft=np.concatenate([before.ft, zeros]))


def start(before: Frame, law, max_gap: float | None = None) -> tuple[Path, PathState]:
    """The path's constants and its first point, the rest state ``before``.

    Args:
        before: the rest state.
        law: an object with ``kn, kt, mu, mu_base`` (:class:`diskpile.law.ContactLaw`).
        max_gap: pairs closer than this [m] are candidate contacts; None: 5 % of the
            smallest radius (the DEM's unloadings to 50 % close pairs within ~1 %).
    """
    gap = 0.05 * float(before.radius.min()) if max_gap is None else float(max_gap)
    fr = candidates(before, gap)
    contact = fr.fn > 0
    net = network(fr, law, sliding="keep")
    delta = np.where(contact, fr.fn / law.kn, fr.overlap)
    delta = np.where(contact | (delta < 0), delta, -1e-12)   # a listed pair without force
    mu_c = np.where(fr.base, law.mu_base, law.mu)
    path = Path(frame=fr, contact=contact, kn=float(law.kn), kt=float(law.kt), mu_c=mu_c,
                r0=np.zeros(3 * fr.n), bn=net.bn, bt=net.bt)
    st = PathState(gravity=fr.gravity, q=np.zeros(3 * fr.n), delta=delta,
                   ft=np.where(contact, fr.ft, 0.0))
    return dataclasses.replace(path, r0=path.imbalance(st)), st


#: the most re-solves of one step for sliding contacts that stick again
MAX_STICK_ITERATIONS = 50
#: the sliding forces have settled when they change by less than this share of the largest cap
SETTLE = 1e-4


def _step(path: Path, st: PathState, dg: float, law, max_residual: float) -> PathState:
    """One load step dg [m/s^2] from ``st`` (module docstring, steps 1-4)."""
    fn = path.fn(st)
    on = st.delta > 0
    sliding = on & (np.abs(st.ft) >= (1.0 - 1e-9) * path.mu_c * fn)
    fr = dataclasses.replace(path.frame, fn=fn, ft=np.where(on, st.ft, 0.0),
                             gravity=st.gravity)
    extra = path.imbalance(st) - path.r0
    solves = 0
    dft_slide = np.zeros(len(fn))
    for _ in range(MAX_STICK_ITERATIONS):
        res = solve_unilateral(fr, dg, law, sliding="keep", free=sliding,
                               extra=extra - path.bt.T @ dft_slide, max_residual=max_residual)
        solves += res.iterations
        dq = res.dq
        delta = st.delta - path.bn @ dq
        trial = st.ft + path.kt * (path.bt @ dq)
        cap = path.mu_c * path.kn * np.maximum(delta, 0.0)
        sign = np.where(st.ft != 0, np.sign(st.ft), np.sign(trial))
        # a sliding contact whose elastic trial does not pass its new cap in its sliding
        # direction has stopped (or reversed): it sticks, and the step is solved again
        stuck = sliding & (delta > 0) & (sign * trial < cap)
        # the others slide with ft = sign mu fn at the step's end: the change of their
        # force is a load on the next solve (a fixed point of the sliding law's coupling)
        free = (sliding | res.freed) & (delta > 0) & ~stuck
        new = np.where(free, sign * cap - st.ft, 0.0)
        settled = np.max(np.abs(new - dft_slide), initial=0.0) <= SETTLE * np.max(cap)
        if not stuck.any() and settled:
            break
        sliding = sliding & ~stuck
        dft_slide = new
    else:
        raise FrozenError("incremental path: the sliding contacts did not settle within "
                          f"{MAX_STICK_ITERATIONS} solves")
    on1 = delta > 0
    ft = np.where(on1 & on, np.where(free, sign * cap, np.clip(trial, -cap, cap)), 0.0)
    slip = np.where(on1 & on, np.abs(trial - ft), 0.0)   # a new contact starts at ft = 0
    return PathState(gravity=st.gravity + dg, q=st.q + dq, delta=delta, ft=ft,
                     dissipated=st.dissipated + float(np.sum(np.abs(ft) * slip) / path.kt),
                     steps=st.steps + 1, solves=st.solves + solves,
                     lost_load=max(st.lost_load, res.lost_load))


def advance(path: Path, st: PathState, gravity: float, law, *, step: float = 0.0025,
            min_step: float = 1e-4, max_residual: float = 1e-3) -> PathState:
    """The path from ``st`` to ``gravity`` [m/s^2] in steps of at most ``step`` times
    the rest state's g (``min_step`` the smallest a step is halved to when it meets a
    mechanism). Raises :class:`Breakdown` (with the gravity reached) where even the
    smallest step meets one."""
    g0 = path.frame.gravity
    h = step * g0
    while abs(gravity - st.gravity) > 1e-12 * g0:
        dg = float(np.clip(gravity - st.gravity, -h, h))
        try:
            st = _step(path, st, dg, law, max_residual)
        except FrozenError as e:
            if h <= min_step * g0 * (1 + 1e-9):
                raise Breakdown(f"incremental path: a mechanism at g = {st.gravity:.6g} "
                                f"m/s^2 ({e})", st.gravity) from None
            h = max(0.5 * h, min_step * g0)
            continue
        h = min(2.0 * h, step * g0)
    return st


def cycle_paths(before: Frame, law, factors, *, cycle: bool = True, step: float = 0.0025,
                min_step: float = 1e-4, max_gap: float | None = None) -> dict:
    """The unloading path of ``before`` through the gravity factors ``factors`` (strictly
    decreasing in (0, 1)) and, with ``cycle``, the reload from each back to the rest
    state's g.

    Returns:
        {"path": :class:`Path`, "rows": per factor {factor, unloaded: PathState,
        reloaded: PathState or None (None also where the reload meets a mechanism, with
        reload_breakdown: the reason)} up to the factor where the unloading meets a
        mechanism, "breakdown": None or {gravity [m/s^2], unloading (1 - g / g0),
        reason}, "step", "min_step"}.
    """
    path, st = start(before, law, max_gap)
    g0 = before.gravity
    rows, broke = [], None
    kw = {"step": step, "min_step": min_step}
    for f in factors:
        try:
            st = advance(path, st, f * g0, law, **kw)
        except Breakdown as e:
            broke = {"gravity": e.gravity, "unloading": 1.0 - e.gravity / g0,
                     "reason": str(e)}
            break
        row = {"factor": float(f), "unloaded": st, "reloaded": None}
        if cycle:
            try:
                row["reloaded"] = advance(path, st, g0, law, **kw)
            except Breakdown as e:
                row["reload_breakdown"] = str(e)
        rows.append(row)
    return {"path": path, "rows": rows, "breakdown": broke, "step": step,
            "min_step": min_step}
