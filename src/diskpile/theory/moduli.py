"""Micromechanical elastic moduli of 2D disk assemblies (docs/theory.md).

All moduli are 2D (force per length, N/m). The geometry enters through one number,
``X = (1/A) sum_c L_c^2`` [-] over the contacts c of an area A with branch lengths L_c
(for equal touching disks of radius a with area fraction gamma and k contacts per disk,
``X = 2 gamma k / pi``). Isotropic 2D elasticity: K = lambda + mu, G = mu,
E = 4KG/(K+G), nu = (K-G)/(K+G), M = lambda + 2 mu = K + G.

* :func:`voigt`: mean strain (kinematic), an upper bound for the frozen network;
* :func:`voigt_paper`: the paper's printed result, which uses X/2 (its contact displacement
  a E n is measured from one centre, while the spring acts on the centre-to-centre
  displacement 2 a E n): a factor 2 too soft;
* :func:`uniform_stress`: static (Reuss-type) estimate for isotropic fabric;
* :func:`voigt_tensor`: the anisotropic mean-strain stiffness from a contact list.

Room: closed-form moduli (Voigt, uniform stress, continuum) of disk packings. Imports
nothing of diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Isotropic:
    """Isotropic 2D moduli from the bulk and shear moduli K, G [N/m]."""

    K: float
    G: float

    @property
    def E(self) -> float:
        """Young's modulus 4KG/(K+G) [N/m]."""
        return 4 * self.K * self.G / (self.K + self.G)

    @property
    def nu(self) -> float:
        """Poisson's ratio (K-G)/(K+G) [-]."""
        return (self.K - self.G) / (self.K + self.G)

    @property
    def M(self) -> float:
        """Constrained modulus lambda + 2 mu = K + G [N/m] (= C22 = C1111)."""
        return self.K + self.G

    @property
    def lam(self) -> float:
        """Lame's lambda = K - G [N/m] (= C12 = C1122)."""
        return self.K - self.G

    def as_dict(self) -> dict:
        """K, G, E, nu, M, lambda as a dict."""
        return {"K": self.K, "G": self.G, "E": self.E, "nu": self.nu, "M": self.M,
                "lambda": self.lam}


def voigt(X: float, kn: float, kt: float) -> Isotropic:
    """Mean-strain moduli: K = X kn / 4, G = X (kn + kt) / 8.

    Args:
        X: (1/A) sum of squared branch lengths [-]; kn, kt: contact stiffnesses [N/m].
    """
    return Isotropic(K=X * kn / 4, G=X * (kn + kt) / 8)


def voigt_paper(gamma: float, k: float, kn: float, kt: float) -> Isotropic:
    """The paper's mean-strain result as printed: :func:`voigt` with X = gamma k / pi
    (half the correct 2 gamma k / pi). Its E = (gamma k/pi) kn (kn+kt)/(3kn+kt)."""
    return voigt(gamma * k / np.pi, kn, kt)


def uniform_stress(X: float, kn: float, kt: float) -> Isotropic:
    """Uniform-stress (static) estimate for isotropic fabric: K = X kn / 4,
    G = (X/2) kn kt / (kn + kt); nu = (kn - kt)/(kn + 3 kt)."""
    return Isotropic(K=X * kn / 4, G=0.5 * X * kn * kt / (kn + kt))


def x_isotropic(gamma: float, k: float) -> float:
    """X = 2 gamma k / pi for equal touching disks [-]."""
    return 2 * gamma * k / np.pi


def voigt_tensor(branch: np.ndarray, area: float, kn: float, kt: float) -> np.ndarray:
    """Anisotropic mean-strain stiffness C_ijkl [N/m], (2, 2, 2, 2), symmetric in (ij),
    (kl) and (ij)<->(kl), from the contacts' branch vectors (C, 2) [m] in ``area`` [m^2]:
    C = (1/A) sum L^2 [kn n_i n_j n_k n_l + kt (delta_ik - n_i n_k) n_j n_l], symmetrised.
    """
    b = np.asarray(branch, dtype=float)
    L2 = np.sum(b**2, axis=1)
    n = b / np.sqrt(L2)[:, None]
    eye = np.eye(2)
    nn = np.einsum("ci,cj->cij", n, n)
    c = kn * np.einsum("c,cij,ckl->ijkl", L2, nn, nn)
    c += kt * (np.einsum("c,ik,cj,cl->ijkl", L2, eye, n, n)
               - np.einsum("c,cik,cj,cl->ijkl", L2, nn, n, n))
    c = 0.5 * (c + c.transpose(1, 0, 2, 3))
    c = 0.5 * (c + c.transpose(0, 1, 3, 2))
    return c / area


def continuum_increment(y, h: float, rho: float, dg: float, model: Isotropic):
    """The isotropic-elastic solution of the pile (paper §2) for a gravity change.

    Args:
        y: heights [m]; h: pile height [m]; rho: mass per unit area of the pile
            (disk areal density x area fraction) [kg/m^2]; dg: change of g [m/s^2]
            (negative for a reduction); model: the moduli.

    Returns:
        (dsigma11, dsigma22, dE22) at y: dsigma22 = -rho dg (h - y) (tension positive,
        so a reduction of g gives positive increments), dsigma11 = nu' dsigma22 with
        nu' = lambda/M, dE22 = dsigma22 / M.
    """
    y = np.asarray(y, dtype=float)
    ds22 = rho * dg * (y - h)
    return model.lam / model.M * ds22, ds22, ds22 / model.M
