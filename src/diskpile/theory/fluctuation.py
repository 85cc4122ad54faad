"""Mean-field elastic tensors of a contact network: mean strain (Voigt), particle
fluctuation and pair fluctuation, each computed on the network's own contacts
(docs/theory.md).

Every estimate prescribes a trial displacement field relative to a homogeneous strain E
(symmetric 2x2) and reads the tensor from the contacts' relative displacements. Notation
(that of :mod:`diskpile.theory.frozen`): a contact c = (A, B) has branch b = x_B - x_A
(minimum image), unit normal n = b / |b|, tangent t = (-n_y, n_x), arms a_A, a_B (centre to
contact point) and springs kn, kt [N/m]. The dofs of a disk are q = (u_x, u_y, r theta)
(the rotation scaled by the radius r, so every dof is a length) and the contact's relative
displacement (Delta.n, Delta.t) = g_A q_A + g_B q_B with::

    g_A = [[-n_x, -n_y, 0], [-t_x, -t_y, -a_A / r_A]]
    g_B = [[ n_x,  n_y, 0], [ t_x,  t_y, -a_B / r_B]]

The mean field is u = E x, theta = 0: Delta0 = E b. Its out-of-balance force on disk p is
``f_p = sum_(c at p) g^T k Delta0`` (k = diag(kn, kt)) and the disk's own stiffness block
``D_p = sum_(c at p) g^T k g`` (3x3).

* **Voigt** (mean strain): Delta = Delta0. C = (1/A) sum_c L^2 [kn n n n n + kt (I - n n) n n].
* **Particle fluctuation** (after Kruyt & Rothenburg, Int. J. Solids Struct. 39, 311 (2002);
  Agnolin & Kruyt, Comput. Math. Appl. 55, 245 (2008)): each disk relaxes in the mean
  field, its neighbours held at the mean field: ``D_p dq_p = -f_p`` (a 3x3 solve per
  disk). Every disk takes its own relaxation at once, and the tensor is the energy of that
  field, ``W = (1/2) sum_c Delta.k Delta = (A/2) E:C:E`` with Delta = Delta0 + g_A dq_A +
  g_B dq_B. That field is kinematically admissible, so C_exact <= C_particle (minimum
  potential energy), and C_particle <= C_Voigt because K <= 2 D (for each contact
  (g_A x + g_B y).k(g_A x + g_B y) <= 2 (x.g_A^T k g_A x + y.g_B^T k g_B y)): the energy
  change from Voigt, ``-2 f.D^-1 f + f.D^-1 K D^-1 f``, is never positive. Both bounds
  hold in the energy norm (e.g. for C11, C22, C66 and every quadratic form).
* **Pair fluctuation** (Jenkins, Johnson, La Ragione & Makse, J. Mech. Phys. Solids 53, 197
  (2005); La Ragione & Jenkins, Proc. R. Soc. A 463, 735 (2007)): for each contact the two
  disks relax together, all their other neighbours following the mean field (a 6x6 solve
  per contact); the contact's force is that of its own pair's relaxation, and the tensor
  is the average stress, ``sigma = (1/A) sum_c dF_A (x) b`` with dF_A = kn Delta.n n +
  kt Delta.t t. Each contact sees a different trial field, so the estimate is neither the
  energy of one admissible field nor, in general, major-symmetric: its symmetric part is
  reported and the relative size of its antisymmetric part as ``asymmetry``. No bound
  follows from it; where it falls is measured (docs/theory.md).

On a lattice whose every disk is a centre of symmetry of its contacts (hexagonal, square)
the mean field is in equilibrium (f_p = 0): every estimate equals Voigt.

Zero modes of a disk's block (a disk on one contact rolls; a disk on normal springs only
turns freely) or of a pair's carry no load (f lies in the range of D, a sum of g^T k), and
the pseudo-inverse gives the relaxation orthogonal to them.

Tensors are 3x3 in Voigt notation, strain (E11, E22, 2 E12), stress (s11, s22, s12),
tension positive: C11 = C1111, C22 = C2222, C12 = C1122, C66 = C1212.

Room: the mean-field ladder (Voigt, particle and pair fluctuation) on a pile's own
network. Imports ``frame``, ``theory.frozen``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..frame import Frame
from . import frozen

__all__ = ["ESTIMATES", "Estimate", "Springs", "estimate", "moduli", "springs", "tensor"]

#: the estimates of :func:`estimate`, stiffest first
ESTIMATES = ("voigt", "particle", "pair")
#: the unit strains (E11, E22, 2 E12) as 2x2 tensors
_BASIS = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]],
                   [[0.0, 0.5], [0.5, 0.0]]])
#: relative cut-off of the pseudo-inverses' singular values
RCOND = 1e-10


@dataclass(frozen=True)
class Springs:
    """The disk-disk springs of a contact network (arrays over its C contacts).

    Attributes:
        n: number of disks.
        i, j: (C,) int, the disks A and B of each contact.
        branch: (C, 2) b = x_B - x_A [m] (minimum image).
        arm_i, arm_j: (C,) arm lengths of A and B [m].
        radius_i, radius_j: (C,) radii of A and B [m] (the rotation dof's scale).
        kn, kt: (C,) normal and tangential stiffness [N/m].
    """

    n: int
    i: np.ndarray
    j: np.ndarray
    branch: np.ndarray
    arm_i: np.ndarray
    arm_j: np.ndarray
    radius_i: np.ndarray
    radius_j: np.ndarray
    kn: np.ndarray
    kt: np.ndarray

    @property
    def normal(self) -> np.ndarray:
        """(C, 2) unit normals from A to B."""
        return self.branch / np.hypot(*self.branch.T)[:, None]

    @property
    def tangent(self) -> np.ndarray:
        """(C, 2) unit tangents t = (-n_y, n_x)."""
        n = self.normal
        return np.column_stack([-n[:, 1], n[:, 0]])

    def maps(self) -> tuple[np.ndarray, np.ndarray]:
        """(C, 2, 3) g_A and g_B: the dofs (u_x, u_y, r theta) of A and B to (Delta.n,
        Delta.t) [-]."""
        n, t = self.normal, self.tangent
        c = len(self.i)
        ga, gb = np.zeros((c, 2, 3)), np.zeros((c, 2, 3))
        ga[:, 0, :2], ga[:, 1, :2] = -n, -t
        gb[:, 0, :2], gb[:, 1, :2] = n, t
        ga[:, 1, 2] = -self.arm_i / self.radius_i
        gb[:, 1, 2] = -self.arm_j / self.radius_j
        return ga, gb

    def stiffness(self) -> np.ndarray:
        """(C, 2, 2) diag(kn, kt) per contact [N/m]."""
        k = np.zeros((len(self.i), 2, 2))
        k[:, 0, 0], k[:, 1, 1] = self.kn, self.kt
        return k


def springs(frame: Frame, law=None, **network_kw) -> Springs:
    """The disk-disk springs of a rest state as :func:`diskpile.theory.frozen.network`
    freezes them (contacts with fn > 0; sliding ones without kt by default; keywords as
    there). Base contacts are left out: the mean field is that of the bulk."""
    net = frozen.network(frame, law, **network_kw)
    use = net.keep & ~frame.base
    i, j = frame.i[use], frame.j[use]
    return Springs(n=frame.n, i=i, j=j, branch=frame.branch[use], arm_i=net.arm_a[use],
                   arm_j=net.arm_b[use], radius_i=frame.radius[i], radius_j=frame.radius[j],
                   kn=net.kn[use], kt=net.kt[use])


@dataclass(frozen=True)
class Estimate:
    """One mean-field estimate on a network.

    Attributes:
        name: one of :data:`ESTIMATES`.
        delta: (C, 3, 2) each contact's (Delta.n, Delta.t) [m] under the three unit strains
            (E11, E22, 2 E12).
        contribution: (C, 3, 3) each contact's share of A C [N m] (A the area): the energy
            form (``delta k delta``) for "voigt" and "particle", the stress average
            (``dF (x) b``, unsymmetrised) for "pair".
    """

    name: str
    delta: np.ndarray
    contribution: np.ndarray


def _affine(s: Springs) -> np.ndarray:
    """(C, 3, 2) Delta0 = E b in (n, t) components for the three unit strains [m]."""
    n, t = s.normal, s.tangent
    eb = np.einsum("kab,cb->cka", _BASIS, s.branch)
    return np.stack([np.einsum("cka,ca->ck", eb, n), np.einsum("cka,ca->ck", eb, t)], axis=2)


def _per_disk(s: Springs, ga, gb, k, d0) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3, 3) the disks' own blocks D_p [N/m] and (N, 3, 3) their mean-field forces
    f_p under the three unit strains (dofs x strains) [N]."""
    blocks = np.zeros((s.n, 3, 3))
    np.add.at(blocks, s.i, np.einsum("cab,cae,ced->cbd", ga, k, ga))
    np.add.at(blocks, s.j, np.einsum("cab,cae,ced->cbd", gb, k, gb))
    force = np.zeros((s.n, 3, 3))
    kd = np.einsum("cab,ckb->cak", k, d0)             # (C, 2, strains)
    np.add.at(force, s.i, np.einsum("cab,cak->cbk", ga, kd))
    np.add.at(force, s.j, np.einsum("cab,cak->cbk", gb, kd))
    return blocks, force


def _energy(delta: np.ndarray, k: np.ndarray) -> np.ndarray:
    """(C, 3, 3) Delta^(a) . k . Delta^(b) per contact."""
    return np.einsum("cka,cab,clb->ckl", delta, k, delta)


def estimate(s: Springs, name: str) -> Estimate:
    """The estimate ``name`` (:data:`ESTIMATES`) of the network ``s``."""
    if name not in ESTIMATES:
        raise ValueError(f"mean-field estimate {name!r}: expected one of {ESTIMATES}")
    ga, gb = s.maps()
    k = s.stiffness()
    d0 = _affine(s)
    if name == "voigt":
        return Estimate(name, d0, _energy(d0, k))
    blocks, force = _per_disk(s, ga, gb, k, d0)
    if name == "particle":
        dq = -np.linalg.pinv(blocks, rtol=RCOND, hermitian=True) @ force   # (N, 3, strains)
        delta = d0 + np.einsum("cab,cbk->cka", ga, dq[s.i]) \
            + np.einsum("cab,cbk->cka", gb, dq[s.j])
        return Estimate(name, delta, _energy(delta, k))
    # pair: the 6x6 block of A and B (their own blocks and the coupling through c)
    c = len(s.i)
    pair = np.zeros((c, 6, 6))
    pair[:, :3, :3], pair[:, 3:, 3:] = blocks[s.i], blocks[s.j]
    pair[:, :3, 3:] = np.einsum("cab,cae,ced->cbd", ga, k, gb)
    pair[:, 3:, :3] = np.transpose(pair[:, :3, 3:], (0, 2, 1))
    z = -np.linalg.pinv(pair, rtol=RCOND, hermitian=True) \
        @ np.concatenate([force[s.i], force[s.j]], axis=1)                   # (C, 6, strains)
    delta = d0 + np.einsum("cab,cbk->cka", ga, z[:, :3]) + np.einsum("cab,cbk->cka", gb, z[:, 3:])
    n, t = s.normal, s.tangent
    kd = np.einsum("cab,ckb->cka", k, delta)                                 # (C, strains, 2)
    df = kd[:, :, :1] * n[:, None, :] + kd[:, :, 1:] * t[:, None, :]        # (C, strains, 2)
    sig = np.einsum("cki,cj->ckij", df, s.branch)                            # (C, strains, 2, 2)
    sig = 0.5 * (sig + np.swapaxes(sig, 2, 3))
    contrib = np.stack([sig[:, :, 0, 0], sig[:, :, 1, 1], sig[:, :, 0, 1]], axis=1)
    return Estimate(name, delta, contrib)                                    # (C, stress, strain)


def tensor(contribution: np.ndarray, weight: np.ndarray, area: float) -> np.ndarray:
    """(3, 3) C = (1/area) sum_c weight_c contribution_c [N/m] (contribution (C, 3, 3)
    [N m], weight (C,) [-], area [m^2])."""
    return np.einsum("c,ckl->kl", weight, contribution) / area


def moduli(c: np.ndarray) -> dict[str, float]:
    """The pile's constants of a tensor (3, 3) [any stress unit], its symmetric part taken:
    C11, C22, C12, C66, ``poisson_ratio`` nu = C12 / C22 and ``youngs_modulus`` E' =
    (1 - nu^2) C22 (what the pile's estimators measure under lateral confinement, E11 = 0),
    and ``asymmetry`` ||C - C^T|| / ||C|| (0 for the energy forms)."""
    sym = 0.5 * (c + c.T)
    nu = sym[0, 1] / sym[1, 1]
    return {"C11": float(sym[0, 0]), "C22": float(sym[1, 1]), "C12": float(sym[0, 1]),
            "C66": float(sym[2, 2]), "poisson_ratio": float(nu),
            "youngs_modulus": float((1 - nu**2) * sym[1, 1]),
            "asymmetry": float(np.linalg.norm(c - c.T) / np.linalg.norm(c))}
