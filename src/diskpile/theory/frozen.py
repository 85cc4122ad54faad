"""Exact linear response of the frozen contact network to a load increment (docs/theory.md):
a gravity change, a horizontal gravity, a lateral strain of the period.

The contacts of a rest state are frozen: every force-carrying contact becomes a linear
normal spring ``kn`` and tangential spring ``kt`` (the engine's law without dashpots and,
by default, without the Coulomb cap), the base is a fixed ground, and the pile's response
to a gravity change ``dg = g_after - g_before`` is the solution of ``K dq = dF``.

Unknowns (3N): ``q_A = (u_x, u_y, theta)`` per disk [m, m, rad], theta anticlockwise.
For a contact c = (A, B) with unit normal n from A to B, tangent ``t = (-n_y, n_x)`` and
arm lengths a_A, a_B (centre to contact point)::

    Delta = u_B - u_A - (a_A theta_A + a_B theta_B) t
    W = 1/2 sum_c [ kn (Delta.n)^2 + kt_c (Delta.t)^2 ]
    dfn = -kn Delta.n            (normal force increment, compression positive)
    dft = kt_c Delta.t           (tangential force increment on A along t)

This is the engine's kinematics: the tangential spring grows by the relative tangential
velocity of A's contact point with respect to B's, ``g = v_A - v_B + (w_A a_A + w_B a_B)
t``, and ``ft = -kt * spring``; the force on A is ``-fn n + ft t`` and both disks get the
torque ``a ft``. A base contact (j = -1, n = (0, -1), t = (1, 0)) is a spring to the fixed
ground with ``Delta = -u_A - a_A theta_A t`` (contact point at the disk's bottom). The
load is ``dF_A = (0, -m_A dg, 0)``: gravity acts along -y, so a reduction (dg < 0) pushes
up; an added horizontal gravity ``dgx`` adds ``m_A dgx`` along x. Equilibrium is
``K dq = dF`` (contact forces ``-dW/dq`` plus the load vanish).

A lateral strain ``e`` (the period W and every x scaled by 1 + e, the load case "lateral"
of the engine, :meth:`diskpile.native.Engine.strain_width`) is a prescribed affine part:
the displacement is ``u = e x e_x + u'`` with ``u'`` periodic, so every disk-disk contact
gets ``Delta = Delta' + e b_x e_x`` (b = x_B - x_A, the minimum-image branch) and base
contacts none (the flat base is stretched with the pile). The unknowns are then
``q' = (u', theta)`` and ``K q' = dF - Bn^T kn d0n - Bt^T kt d0t`` with ``d0n = e b_x n_x``,
``d0t = e b_x t_x``; the force increments include the affine part. The generalised force
conjugate to ``e`` is the virial ``Pi = sum_(disk contacts) dF_x b_x`` (dF the force
increment on A), so that, K being symmetric, the responses to a load F and to a strain e
obey Maxwell-Betti reciprocity: ``Pi[F] = -(F . q'[e]) / e`` (:func:`virial`).

Choices (all documented in :func:`solve`):

* arms: ``"radius"`` (default) uses a_A = r_A, exactly as the engine's torque and contact
  velocity; ``"contact"`` uses |arm_i|, |arm_j| of the Frame (middle of the overlap, which
  differs by overlap/2 ~ 1e-3 of a radius).
* contacts with fn = 0 are dropped; contacts at the Coulomb limit,
  ``|ft| >= (1 - tol) mu fn`` (``mu_base`` for the base), are *sliding*: by default they
  keep only their normal spring (``sliding="normal"``, kt -> 0); ``"keep"`` keeps kt,
  ``"drop"`` removes the contact.
* the prestress (geometric) stiffness, terms ~ f/L from the rotation of a loaded contact,
  is omitted: it is O(f/(kn L)) ~ 1e-3 of the elastic terms here.
* masks ``drop`` and ``free`` (C,) remove a contact's springs, or only its tangential
  spring, on top of these rules (a dropped contact is treated as if fn = 0: its force is
  held, dfn = dft = 0).
* the network is *bilateral*: a contact carries tension (fn + dfn < 0) and tangential
  forces beyond the Coulomb cap. :func:`solve_unilateral` removes both by an active-set
  iteration: a contact in tension is *opened* (its springs removed and its force released,
  dfn = -fn, dft = -ft, the release applied to its disks as a load); a contact over its cap
  (|ft + dft| > mu (fn + dfn)) is *freed* (kt -> 0, its tangential force held, dft = 0).
  Holding ft is a stated approximation: the exact sliding law ft = mu fn would couple dft
  to dfn, which makes K non-symmetric; a held ft keeps K symmetric positive semi-definite
  (and the held ft of a freed contact whose fn decreases may end above mu (fn + dfn)).
  Contacts are only opened or freed, never re-closed or re-stuck, so the iteration ends.

Zero modes (singular K) are handled explicitly, never by returning a pseudo-solution:

1. *unsupported* disks, those with no force-carrying contact or in a cluster with no
   path of contacts to the base (graph components without the ground), get all three
   dofs fixed at zero; their load is reported as ``lost_load`` and left out of the
   residual;
2. *local* modes: the null space of each disk's own 3x3 stiffness block (rotation
   scaled by the radius), e.g. the rolling mode of a disk with one contact, or the
   rotation of a disk whose only springs are normal (all contacts sliding), are exact
   zero modes of K (K is positive semi-definite); they are projected out (the solution
   has no component along them), and the load along them, which no equilibrium can
   carry (a disk on one contact pushed sideways rolls away), is counted in
   ``lost_load`` and left out of the residual (~0 for a vertical load);
3. *collective* mechanisms (e.g. a chain of disks with two diametrically opposite
   contacts that can roll like gears) are found by an LDL-type factorisation with
   diagonal pivots of K + eps D: a pivot below ``pivot_tol`` of its diagonal marks one
   dof of a mechanism, which is fixed (the FE "auto-SPC"), and K is refactorised.

Every fixed mode is counted in the result; the result's ``residual`` is
``||K dq - dF|| / ||dF||`` over the supported disks (rotational rows divided by the
radius, so every row is a force), and :func:`solve` raises :class:`FrozenError` when it
exceeds ``max_residual`` (the load drives a mechanism, or the solve failed). Opening
contacts in :func:`solve_unilateral` can leave disks unsupported (reported as above) or
on a mechanism (raised as above).

Room: the frozen contact network: the sparse linear response, bilateral and unilateral.
Imports ``errors``, ``frame``. Long because the network's assembly, solve and the
mechanism analysis share their sparse blocks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components

from ..errors import DiskpileError
from ..frame import Frame, FrameError

SLIDING = ("normal", "keep", "drop")
ARMS = ("radius", "contact")
#: the keywords of :func:`network` (the others of :func:`solve` go to the solver)
NETWORK_KEYS = ("kn", "kt", "mu", "mu_base", "tol", "sliding", "arms", "drop", "free")


class FrozenError(DiskpileError, ValueError):
    """A frozen-network solve that cannot give a valid answer (one line)."""


@dataclass(frozen=True)
class Network:
    """The frozen springs of a Frame (arrays over all C contacts of the Frame).

    Attributes:
        keep: (C,) contacts that carry a spring (fn > 0, not dropped by the sliding rule
            nor by the ``drop`` mask).
        sliding: (C,) contacts at the Coulomb limit (whatever the treatment).
        kn, kt: (C,) normal and tangential stiffness of each contact [N/m] (0 if not kept;
            kt 0 also for sliding contacts under "normal" and for ``free`` contacts).
        arm_a, arm_b: (C,) arm lengths of i and j [m] (arm_b of base rows unused).
        bn, bt: (C, 3N) sparse maps q -> Delta.n and q -> Delta.t [m].
    """

    keep: np.ndarray
    sliding: np.ndarray
    kn: np.ndarray
    kt: np.ndarray
    arm_a: np.ndarray
    arm_b: np.ndarray
    bn: sp.csr_matrix
    bt: sp.csr_matrix

    @property
    def stiffness(self) -> sp.csr_matrix:
        """(3N, 3N) K = Bn^T kn Bn + Bt^T kt Bt [N/m, N, N m]."""
        return (self.bn.T @ sp.diags(self.kn) @ self.bn
                + self.bt.T @ sp.diags(self.kt) @ self.bt).tocsr()


@dataclass(frozen=True)
class FrozenResponse:
    """The frozen network's response to a load increment (gravity ``dg``, horizontal
    gravity ``dgx``, lateral strain ``strain``).

    Attributes:
        du: (N, 2) displacement increments [m], the affine part ``strain x e_x`` of a
            lateral strain included; dtheta: (N,) rotations [rad].
        dfn, dft: (C,) force increments of the Frame's contacts [N] (0 where not kept,
            -fn and -ft where ``opened``).
        keep, sliding: (C,) masks as in :class:`Network` (``keep`` False where opened).
        n_sliding: number of sliding contacts (treated as ``sliding_mode``).
        sliding_mode: "normal", "keep" or "drop".
        unsupported: indices of disks fixed entirely (no contact or no path to the base).
        local_modes: number of per-disk zero modes projected out.
        collective_modes: number of mechanism dofs fixed by the pivot test.
        lost_load: |load on the unsupported disks and along local zero modes| / |load| [-].
        residual: ||K dq - dF|| / ||dF|| over the supported disks [-].
        dg: the gravity change [m/s^2]; gravity: g before [m/s^2].
        stiffness: the (3N, 3N) sparse K [N/m, N, N m].
        opened: (C,) contacts opened by :func:`solve_unilateral` (they went into
            tension); all False for :func:`solve` (the default, None, means that).
        freed: (C,) contacts freed by :func:`solve_unilateral` (over their Coulomb cap:
            kt -> 0, ft held) and not opened later; all False for :func:`solve`.
        iterations: number of linear solves of :func:`solve_unilateral`; 0 for
            :func:`solve`.
        dgx: the added horizontal gravity [m/s^2]; strain: the lateral strain [-].
        affine: (N, 2) the affine part of ``du``, ``strain x`` along x [m] (zeros
            without a lateral strain; None means that).
    """

    du: np.ndarray
    dtheta: np.ndarray
    dfn: np.ndarray
    dft: np.ndarray
    keep: np.ndarray
    sliding: np.ndarray
    n_sliding: int
    sliding_mode: str
    unsupported: np.ndarray
    local_modes: int
    collective_modes: int
    lost_load: float
    residual: float
    dg: float
    gravity: float
    stiffness: sp.csr_matrix = field(repr=False)
    opened: np.ndarray | None = None
    freed: np.ndarray | None = None
    iterations: int = 0
    dgx: float = 0.0
    strain: float = 0.0
    affine: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        for name in ("opened", "freed"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(len(self.dfn), bool))
        if self.affine is None:
            object.__setattr__(self, "affine", np.zeros_like(self.du))

    @property
    def fixed_dofs(self) -> int:
        """Number of dofs fixed or projected out (3 per unsupported disk + the modes)."""
        return 3 * len(self.unsupported) + self.local_modes + self.collective_modes

    @property
    def dq(self) -> np.ndarray:
        """(3N,) the solution (u_x, u_y, theta per disk), without the affine part of a
        lateral strain (the periodic unknowns q')."""
        return np.column_stack([self.du - self.affine, self.dtheta]).ravel()

    def after_frame(self, before: Frame) -> Frame:
        """The predicted "after" Frame (see :func:`frozen_after_frame`)."""
        return frozen_after_frame(before, self)


def _law_values(law, kn, kt, mu, mu_base):
    def pick(name, value):
        if value is not None:
            return float(value)
        if law is None or not hasattr(law, name):
            raise FrozenError(f"frozen network: no {name} given (pass law= or {name}=)")
        return float(getattr(law, name))

    kn, kt, mu = pick("kn", kn), pick("kt", kt), pick("mu", mu)
    if mu_base is None:
        mu_base = getattr(law, "mu_base", mu) if law is not None else mu
    return kn, kt, mu, float(mu_base)


def _mask(name: str, value, c: int) -> np.ndarray:
    """(C,) boolean mask ``value`` (None: all False), checked against C contacts."""
    if value is None:
        return np.zeros(c, bool)
    m = np.asarray(value)
    if m.shape != (c,) or m.dtype != bool:
        raise FrozenError(f"frozen network: {name} must be a ({c},) boolean mask, got "
                          f"{m.dtype} {m.shape}")
    return m


def network(frame: Frame, law=None, *, kn=None, kt=None, mu=None, mu_base=None,
            tol: float = 1e-3, sliding: str = "normal", arms: str = "radius",
            drop=None, free=None) -> Network:
    """The frozen springs of ``frame``.

    Args:
        frame: the rest state.
        law: an object with ``kn, kt, mu, mu_base`` (e.g. :class:`diskpile.law.ContactLaw`);
            the keyword values override it.
        tol: a contact slides when |ft| >= (1 - tol) mu fn.
        sliding: "normal" (kt -> 0, default), "keep" (kt kept) or "drop" (no spring).
        arms: "radius" (engine) or "contact" (|arm_i|, |arm_j| of the Frame).
        drop: (C,) bool, contacts that carry no spring at all (as if fn = 0); None: none.
        free: (C,) bool, contacts without tangential spring (kt -> 0, free to slide);
            None: none. Both apply on top of the rules above.
    """
    if sliding not in SLIDING:
        raise FrozenError(f"frozen network: sliding = {sliding!r}, expected one of {SLIDING}")
    if arms not in ARMS:
        raise FrozenError(f"frozen network: arms = {arms!r}, expected one of {ARMS}")
    kn, kt, mu, mu_base = _law_values(law, kn, kt, mu, mu_base)
    n, c = frame.n, len(frame.i)
    drop, free = _mask("drop", drop, c), _mask("free", free, c)
    base = frame.base
    mu_c = np.where(base, mu_base, mu)
    carrying = frame.fn > 0
    slide = carrying & (np.abs(frame.ft) >= (1.0 - tol) * mu_c * frame.fn)
    keep = carrying & ~(slide & (sliding == "drop")) & ~drop
    kn_c = np.where(keep, kn, 0.0)
    kt_c = np.where(keep & ~(slide & (sliding == "normal")) & ~free, kt, 0.0)
    if arms == "radius":
        arm_a = frame.radius[frame.i]
        arm_b = np.where(base, 0.0, frame.radius[np.maximum(frame.j, 0)])
    else:
        arm_a = np.hypot(*frame.arm_i.T)
        arm_b = np.where(base, 0.0, np.hypot(*frame.arm_j.T))
    nrm, tan = frame.normal, frame.tangent
    a, b = frame.i, np.maximum(frame.j, 0)
    disk = ~base
    rows = np.arange(c)
    # Delta.n = n.(u_B - u_A); Delta.t = t.(u_B - u_A) - a_A theta_A - a_B theta_B
    zero = np.zeros(c)
    cols_a = 3 * a[:, None] + np.arange(3)
    cols_b = 3 * b[:, None] + np.arange(3)
    vals_na = np.column_stack([-nrm, zero])
    vals_ta = np.column_stack([-tan, -arm_a])
    vals_nb = np.column_stack([nrm, zero])
    vals_tb = np.column_stack([tan, -arm_b])

    def assemble(va, vb):
        r = np.concatenate([np.repeat(rows, 3), np.repeat(rows[disk], 3)])
        cc = np.concatenate([cols_a.ravel(), cols_b[disk].ravel()])
        v = np.concatenate([va.ravel(), vb[disk].ravel()])
        return sp.csr_matrix((v, (r, cc)), shape=(c, 3 * n))

    return Network(keep=keep, sliding=slide, kn=kn_c, kt=kt_c, arm_a=arm_a, arm_b=arm_b,
                   bn=assemble(vals_na, vals_nb), bt=assemble(vals_ta, vals_tb))


def stiffness(frame: Frame, law=None, **kw) -> sp.csr_matrix:
    """(3N, 3N) sparse stiffness K of the frozen network (keywords as :func:`network`)."""
    return network(frame, law, **kw).stiffness


def load(frame: Frame, dg: float, dgx: float = 0.0) -> np.ndarray:
    """(3N,) load increment of a gravity change dg [m/s^2] and an added horizontal
    gravity dgx [m/s^2]: (m dgx, -m dg, 0) per disk [N]."""
    f = np.zeros((frame.n, 3))
    f[:, 0] = frame.mass * dgx
    f[:, 1] = -frame.mass * dg
    return f.ravel()


def affine_stretch(frame: Frame, strain: float) -> tuple[np.ndarray, np.ndarray]:
    """(C,) the prescribed parts ``d0n = e b_x n_x``, ``d0t = e b_x t_x`` [m] of every
    contact's Delta.n, Delta.t under the lateral strain ``e`` (0 for base contacts)."""
    bx = np.where(frame.base, 0.0, frame.branch[:, 0]) * strain
    return bx * frame.normal[:, 0], bx * frame.tangent[:, 0]


def virial(frame: Frame, result: "FrozenResponse") -> float:
    """The generalised force conjugate to a lateral strain, ``Pi = sum dF_x b_x`` over the
    disk-disk contacts [N m] (dF = -dfn n + dft t the force increment on i, b and n of the
    rest state): with :func:`solve`, ``Pi[load F] = -(F . q'[strain e]) / e`` exactly
    (Maxwell-Betti, K symmetric)."""
    d = ~frame.base
    dfx = -result.dfn * frame.normal[:, 0] + result.dft * frame.tangent[:, 0]
    return float(np.sum(dfx[d] * frame.branch[d, 0]))


def _supported(frame: Frame, keep: np.ndarray) -> np.ndarray:
    """(N,) disks joined to the base by a path of kept contacts."""
    n = frame.n
    jj = np.where(frame.j < 0, n, frame.j)
    g = sp.coo_matrix((np.ones(keep.sum()), (frame.i[keep], jj[keep])), shape=(n + 1, n + 1))
    _, label = connected_components(g, directed=False)
    return label[:n] == label[n]


def _dissection(frame: Frame, keep: np.ndarray, leaf: int = 64) -> np.ndarray:
    """(N,) a nested-dissection order of the disks: recursive median cuts of the longer
    side (x taken modulo the period), the separator (the smaller side's disks touching the
    other side through a kept contact) ordered after both halves."""
    n = frame.n
    d = keep & ~frame.base
    adj = sp.coo_matrix((np.ones(d.sum()), (frame.i[d], frame.j[d])), shape=(n, n))
    adj = (adj + adj.T).tocsr()
    xy = np.array(frame.pos)
    xy[:, 0] %= frame.width
    side_of = np.full(n, -1)
    out = []
    todo = [("split", np.arange(n))]
    while todo:
        what, ids = todo.pop()
        if what == "emit" or len(ids) <= leaf:
            out.append(ids)
            continue
        p = xy[ids]
        ext = p.max(0) - p.min(0)
        if ext[0] > 0.9 * frame.width:  # spans the period: an x cut needs two separators
            ext[0] *= 0.5
        ax = int(np.argmax(ext))
        side = p[:, ax] <= np.median(p[:, ax])
        side_of[ids] = side
        sub = adj[ids]
        rows = np.repeat(np.arange(len(ids)), np.diff(sub.indptr))
        other = side_of[sub.indices]
        cross = (other >= 0) & (other != side[rows])
        side_of[ids] = -1
        touch = np.zeros(len(ids), bool)
        touch[rows[cross]] = True
        sa, sb = touch & side, touch & ~side
        sep = sa if sa.sum() <= sb.sum() else sb
        a, b = ids[side & ~sep], ids[~side & ~sep]
        if len(a) == 0 or len(b) == 0:
            out.append(ids)
            continue
        # stack: last pushed is done first; final order a, b, separator
        todo += [("emit", ids[sep]), ("split", b), ("split", a)]
    return np.concatenate(out)


def solve(frame: Frame, dg: float, law=None, *, kn=None, kt=None, mu=None, mu_base=None,
          tol: float = 1e-3, sliding: str = "normal", arms: str = "radius",
          drop=None, free=None, dgx: float = 0.0, strain: float = 0.0, force=None,
          null_tol: float = 1e-9, pivot_tol: float = 1e-7,
          eps: float = 1e-10, max_residual: float = 1e-6) -> FrozenResponse:
    """Linear response of the frozen network of ``frame`` to a load increment: the
    gravity change ``dg``, an added horizontal gravity ``dgx``, a lateral strain
    ``strain``, external forces ``force`` (any combination; the response is linear in
    each).

    Args:
        frame: the rest state ("before"), gravity ``frame.gravity``.
        dg: g_after - g_before [m/s^2] (< 0 for a reduction).
        dgx: added horizontal gravity [m/s^2] (the load case "shear").
        strain: relative change of the period [-] (the load case "lateral"; see the
            module docstring).
        force: (N, 2) external force increments on the disks [N] (the load case
            "point"), or None.
        law, kn, kt, mu, mu_base, tol, sliding, arms, drop, free: as :func:`network`
            (contacts without spring keep their force: dfn = dft = 0).
        null_tol: a per-disk block eigenvalue below null_tol * max(kn, kt) is a local
            zero mode (blocks scaled to force units: rotation dof r theta).
        pivot_tol: a factorisation pivot below pivot_tol times its diagonal entry marks a
            collective mechanism dof (fixed, then K is refactorised).
        eps: relative diagonal shift used only while searching for mechanism pivots.
        max_residual: raise :class:`FrozenError` above this relative residual.

    Returns:
        :class:`FrozenResponse` (``opened``, ``freed`` all False, ``iterations`` 0).
    """
    net = network(frame, law, kn=kn, kt=kt, mu=mu, mu_base=mu_base, tol=tol,
                  sliding=sliding, arms=arms, drop=drop, free=free)
    return _respond(frame, dg, net, sliding, dgx=dgx, strain=strain, force=force,
                    null_tol=null_tol, pivot_tol=pivot_tol, eps=eps,
                    max_residual=max_residual)


def _respond(frame: Frame, dg: float, net: Network, sliding: str, extra=None, *,
             dgx: float = 0.0, strain: float = 0.0, force=None,
             null_tol: float = 1e-9, pivot_tol: float = 1e-7, eps: float = 1e-10,
             max_residual: float = 1e-6) -> FrozenResponse:
    """Solve K dq = load(dg, dgx) - (the prescribed stretch's forces) (+ ``extra``, (3N,)
    [N, N, N m]) on ``net`` (see :func:`solve` for the keywords)."""
    n = frame.n
    k_phys = net.stiffness
    f_phys = load(frame, dg, dgx)
    if force is not None:
        f_phys = f_phys + np.column_stack([np.asarray(force, float).reshape(n, 2),
                                           np.zeros(n)]).ravel()
    d0n, d0t = affine_stretch(frame, strain)
    if strain != 0.0:
        f_phys = f_phys - net.bn.T @ (net.kn * d0n) - net.bt.T @ (net.kt * d0t)
    if extra is not None:
        f_phys = f_phys + extra
    # scaled dofs z = (u_x, u_y, r theta): every row in force units, blocks comparable
    scale = np.column_stack([np.ones(n), np.ones(n), 1.0 / frame.radius]).ravel()
    s = sp.diags(scale)
    ks = (s @ k_phys @ s).tocsr()
    fs = scale * f_phys
    kref = max(np.max(net.kn, initial=0.0), np.max(net.kt, initial=0.0))
    if kref <= 0:
        raise FrozenError("frozen network: no force-carrying contact")

    supported = _supported(frame, net.keep)
    # local zero modes: eigen-decomposition of each disk's own 3x3 block
    coo = ks.tocoo()
    same = coo.row // 3 == coo.col // 3
    blocks = np.zeros((n, 3, 3))
    np.add.at(blocks, (coo.row[same] // 3, coo.row[same] % 3, coo.col[same] % 3),
              coo.data[same])
    lam, vec = np.linalg.eigh(blocks)
    live = (lam > null_tol * kref) & supported[:, None]
    local_modes = int((~live[supported]).sum())
    # the load along a local zero mode (a disk on one contact pushed sideways rolls) has
    # no equilibrium: it is lost, like that of an unsupported disk
    null = supported[:, None] & ~live
    along = np.einsum("dik,di->dk", vec, fs.reshape(n, 3)) * null
    f_null = np.einsum("dik,dk->di", vec, along).ravel()
    # basis T: for each supported disk, its non-null block eigenvectors
    d_idx, k_idx = np.nonzero(live)
    ncol = len(d_idx)
    t_rows = (3 * d_idx[:, None] + np.arange(3)).ravel()
    t_cols = np.repeat(np.arange(ncol), 3)
    t_vals = vec[d_idx, :, k_idx].ravel()
    basis = sp.csr_matrix((t_vals, (t_rows, t_cols)), shape=(3 * n, ncol))
    kr = (basis.T @ ks @ basis).tocsc()
    fr = basis.T @ fs

    # fill-reducing order: geometric nested dissection of the disks (dofs kept by disk)
    rank = np.empty(n, np.int64)
    rank[_dissection(frame, net.keep)] = np.arange(n)
    order = np.argsort(rank[d_idx], kind="stable")
    kr = kr[order][:, order].tocsc()
    fr = fr[order]
    # collective mechanisms: diagonal-pivot (LDL-type) factorisation of K + eps D; a
    # pivot below pivot_tol of its diagonal is a mechanism dof: fix it and refactorise
    diag = kr.diagonal()
    free = np.ones(ncol, bool)
    collective = 0
    for _ in range(50):
        sub = kr[free][:, free] if collective else kr
        dsub = diag[free]
        lu = spla.splu((sub + sp.diags(eps * dsub)).tocsc(), permc_spec="NATURAL",
                       diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        piv = np.abs(lu.U.diagonal())
        small = piv < pivot_tol * dsub[lu.perm_c]
        if not small.any():
            break
        where = np.flatnonzero(free)[lu.perm_c[small]]
        free[where] = False
        collective += len(where)
    else:  # pragma: no cover - pathological
        raise FrozenError("frozen network: mechanism search did not converge")
    # solve K y = f with the shifted factors and iterative refinement (each step gains
    # a factor ~ eps * cond; stop at round-off)
    y = np.zeros(ncol)
    rhs = fr[free]
    yf = np.zeros(free.sum())
    fscale = np.linalg.norm(rhs)
    last: float | np.floating = np.inf
    for _ in range(10):
        r = rhs - sub @ yf
        rn = np.linalg.norm(r)
        if fscale == 0 or rn <= 1e-14 * fscale or rn > 0.5 * last:
            break
        yf += lu.solve(r)
        last = rn
    y[free] = yf
    y = y[np.argsort(order)]
    z = basis @ y
    dq = scale * z

    sup3 = np.repeat(supported, 3)
    res = (ks @ z - (fs - f_null))[sup3]
    fnorm = np.linalg.norm(fs[sup3])
    residual = float(np.linalg.norm(res) / fnorm) if fnorm > 0 else 0.0
    total = np.linalg.norm(fs)
    lost = float(np.hypot(np.linalg.norm(fs[~sup3]), np.linalg.norm(f_null)) / total) \
        if total > 0 else 0.0
    if not np.all(np.isfinite(dq)) or residual > max_residual:
        raise FrozenError(f"frozen network: relative residual {residual:.3g} > "
                          f"{max_residual:g} (the load drives a mechanism of the network)")
    dn = net.bn @ dq + d0n
    dt = net.bt @ dq + d0t
    q = dq.reshape(n, 3)
    affine = np.zeros((n, 2))
    affine[:, 0] = strain * frame.pos[:, 0]
    return FrozenResponse(du=q[:, :2] + affine, dtheta=q[:, 2].copy(), dfn=-net.kn * dn,
                         dft=net.kt * dt, keep=net.keep, sliding=net.sliding,
                         n_sliding=int(net.sliding.sum()), sliding_mode=sliding,
                         unsupported=np.flatnonzero(~supported), local_modes=local_modes,
                         collective_modes=collective, lost_load=lost, residual=residual,
                         dg=float(dg), gravity=frame.gravity, stiffness=k_phys,
                         dgx=float(dgx), strain=float(strain), affine=affine)


def _worst_per_disk(frame: Frame, candidate: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """(C,) the candidate contacts whose ``violation`` is the largest among the candidate
    contacts of each of their disks (one change per disk and solve: changing every
    violating contact at once can strip a disk of a support it still needs)."""
    n = frame.n
    v = np.where(candidate, violation, -np.inf)
    best = np.full(n + 1, -np.inf)
    jj = np.where(frame.j < 0, n, frame.j)
    np.maximum.at(best, frame.i, v)
    np.maximum.at(best, jj, v)
    best[n] = np.inf  # the ground never limits a base contact
    return candidate & (v >= best[frame.i]) & ((v >= best[jj]) | frame.base)


def solve_unilateral(frame: Frame, dg: float, law=None, *, max_iter: int = 50,
                     extra=None, **kw) -> FrozenResponse:
    """Response of the frozen network without tension or over-cap friction (active set).

    Starts from the network of :func:`solve` (the same keywords, the same sliding rule,
    ``drop`` and ``free`` included) and repeats: solve; every kept contact in tension
    after the increment, fn + dfn < 0, is *opened*; every other kept contact with a
    tangential spring whose force after the increment exceeds its Coulomb cap,
    |ft + dft| > mu_c (fn + dfn) (``mu_base`` for base contacts), is *freed*; until no
    contact changes. The opened and freed sets only grow (a freed contact may still be
    opened later), so at most 2C + 1 solves are needed. Contacts in the ``drop`` mask keep
    their force (dfn = dft = 0, as in :func:`solve`); opened ones release it.

    An opened contact loses both springs and its force: dfn = -fn, dft = -ft in the
    result, so that :func:`frozen_after_frame` gives it zero force. Releasing that force,
    balanced in the rest state, loads its disks: the load is ``load(frame, dg) -
    sum_open (Bn^T fn - Bt^T ft)`` (the generalised force of the released contact forces,
    torques a ft included), and force and moment balance hold with the opened contacts
    counted at their -fn, -ft. A freed contact loses kt and *keeps its tangential force*
    (dft = 0). This is a stated approximation, for symmetry: the exact sliding law
    ft + dft = sign(ft) mu_c (fn + dfn) would couple dft to dfn, i.e. a non-symmetric K
    (a non-associated slider); held, ft enters no equation and K stays symmetric positive
    semi-definite. The held ft of a freed contact can therefore end above mu_c (fn + dfn)
    when its fn decreases (as can that of a contact sliding in the rest state, whose kt
    the "normal" rule already removes). Opened contacts are not re-closed, freed ones not
    re-stuck.

    Each solve changes at most one contact per disk, the most violating one (tension
    first; the Coulomb cap only once no contact is in tension): opening every tensile
    contact at once strips a disk whose contacts all go into tension together (e.g. one
    on the base pressed down by a single neighbour) of the support it still needs, and on
    the paper's piles left most networks on a mechanism. Disks left unsupported are fixed
    (``unsupported``, and ``lost_load``, which counts the released forces on them, as for
    :func:`solve`). A disk left on a mechanism (on one oblique contact,
    or wedged between freed contacts) raises :class:`FrozenError`, as in :func:`solve`.
    The released forces carry the rest state's own imbalance: where a zero mode remains
    (a disk left on one base contact rolls), it shows as a ``residual`` of the order of
    the rest criterion's unbalanced-force ratio, so ``max_residual`` may need raising.

    Args:
        frame: the rest state ("before").
        dg: g_after - g_before [m/s^2].
        law: as :func:`network`.
        max_iter: the most linear solves; :class:`FrozenError` if contacts still change.
        extra: (3N,) a generalised load added to the gravity change's [N, N, N m] (e.g.
            the out-of-balance forces an incremental path carries), or None.
        **kw: the keywords of :func:`solve`.

    Returns:
        :class:`FrozenResponse` of the last solve, ``dfn``, ``dft`` of the opened contacts
        set to -fn, -ft, with ``opened``, ``freed`` (not opened later) and ``iterations``
        (the number of linear solves: 1 when the bilateral answer has no contact to
        change).
    """
    net_kw = {k: kw.pop(k) for k in NETWORK_KEYS if k in kw}
    sliding = net_kw.get("sliding", "normal")
    c = len(frame.i)
    drop = _mask("drop", net_kw.pop("drop", None), c)
    free = _mask("free", net_kw.pop("free", None), c)
    _, _, mu, mu_base = _law_values(law, *(net_kw.get(k) for k in ("kn", "kt", "mu",
                                                                     "mu_base")))
    mu_c = np.where(frame.base, mu_base, mu)
    opened, freed = np.zeros(c, bool), np.zeros(c, bool)
    for it in range(1, max_iter + 1):
        net = network(frame, law, drop=drop | opened, free=free | freed, **net_kw)
        fn_o = np.where(opened, frame.fn, 0.0)
        ft_o = np.where(opened, frame.ft, 0.0)
        release = net.bt.T @ ft_o - net.bn.T @ fn_o if opened.any() else None
        if extra is not None:
            release = extra if release is None else release + extra
        res = _respond(frame, dg, net, sliding, release, **kw)
        fn1, ft1 = frame.fn + res.dfn, frame.ft + res.dft
        tension = net.keep & (fn1 < 0)
        over = net.keep & ~tension & (net.kt > 0) & (np.abs(ft1) > mu_c * fn1)
        if not (tension.any() or over.any()):
            break
        if tension.any():
            opened |= _worst_per_disk(frame, tension, -fn1)
        else:
            freed |= _worst_per_disk(frame, over, np.abs(ft1) - mu_c * fn1)
    else:
        raise FrozenError(f"frozen network: unilateral iteration still changing contacts "
                          f"after max_iter = {max_iter} solves")
    dfn = np.where(opened, -frame.fn, res.dfn)
    dft = np.where(opened, -frame.ft, res.dft)
    return dataclasses.replace(res, dfn=dfn, dft=dft, opened=opened,
                               freed=freed & ~opened, iterations=it)


def frozen_after_frame(before: Frame, result: FrozenResponse) -> Frame:
    """The "after" Frame predicted by the frozen network, for the stress/strain/profile
    measurements: positions ``pos + du``, forces ``fn + dfn``, ``ft + dft``, gravity
    ``g + dg``, the period ``(1 + strain) W``, the same contacts (in the same order) with
    disk-pair normals recomputed from the displaced centres (the branch stretched by the
    strain; the base normal stays (0, -1)). Raises :class:`FrozenError` where the
    increment overlaps disks beyond what a Frame allows (a disk on a near-mechanism, its
    block stiffness just above the null test, moved far by the load)."""
    if result.du.shape != before.pos.shape or len(result.dfn) != len(before.i):
        raise FrozenError("frozen after frame: the result belongs to another frame")
    return displaced_frame(before, result.du, before.fn + result.dfn,
                           before.ft + result.dft, before.gravity + result.dg,
                           result.strain, result.affine)


def displaced_frame(before: Frame, du: np.ndarray, fn: np.ndarray, ft: np.ndarray,
                    gravity: float, strain: float = 0.0, affine=None) -> Frame:
    """The Frame of ``before``'s contacts (the same order) after the displacements ``du``
    (N, 2) [m], with forces ``fn``, ``ft`` (C,) [N] under ``gravity`` [m/s^2]: disk-pair
    normals recomputed from the displaced centres (the branch stretched by ``strain``, the
    period by 1 + strain, ``affine`` (N, 2) the affine part of ``du``), the base normal
    (0, -1). Raises :class:`FrozenError` where the displaced disks overlap beyond what a
    Frame allows."""
    pos = before.pos + du
    normal = np.array(before.normal)
    disk = ~before.base
    u = du if affine is None else du - affine   # periodic: the same for a disk's images
    b = before.branch[disk] + u[before.j[disk]] - u[before.i[disk]]
    b[:, 0] += strain * before.branch[disk, 0]
    normal[disk] = b / np.hypot(*b.T)[:, None]
    try:
        return Frame.from_arrays(before.width * (1.0 + strain), pos, before.radius,
                                 before.mass, before.i, before.j, normal, fn, ft, gravity)
    except FrameError as e:    # e.g. a disk on a near-mechanism moved far by the load
        raise FrozenError(f"frozen network: the predicted state is not a valid frame ({e}): "
                          "the load drives a near-mechanism of the network") from None


__all__ = ["FrozenError", "FrozenResponse", "Network", "network", "stiffness", "load",
           "affine_stretch", "virial", "solve", "solve_unilateral", "frozen_after_frame",
           "displaced_frame"]
