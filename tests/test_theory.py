"""Micromechanical moduli: the hexagonal lattice through the real contact law, isotropic
averages, the paper's factor 2, and the continuum solution."""

from __future__ import annotations

import numpy as np
import pytest

from diskpile.native.contact import pair_contact
from diskpile.theory import moduli

KN, KT = 1.27e4, 2.54e3


def _hex_lattice_stress(eps, a=0.004, dt=1e-7):
    """Stress [N/m] of an infinite hexagonal lattice of touching disks (radius a) under
    the affine strain ``eps`` (2, 2), each of the 3 contacts per disk evaluated by the
    engine's own contact routine on the strained geometry."""
    area = 2 * np.sqrt(3) * a**2                        # Voronoi cell of one disk
    F = np.eye(2) + eps
    sigma = np.zeros((2, 2))
    for ang in (0.0, np.pi / 3, 2 * np.pi / 3):         # each contact once per disk
        l0 = 2 * a * np.array([np.cos(ang), np.sin(ang)])
        l = F @ l0                                      # x_j - x_i after the strain
        du = l - l0                                     # u_j - u_i
        g = -du / dt                                    # v_i - v_j, applied over one dt
        fx, fy, fn, ft, xi, delta = pair_contact(l[0], l[1], l @ l, 2 * a, g[0], g[1], 0.0,
                                                 0.0, KN, KT, 0.0, 0.0, 1e9, dt)
        sigma += np.outer([fx, fy], l) / area           # f on i ⊗ (x_j - x_i)
    return sigma


def test_hexagonal_lattice_stress_is_the_correct_voigt_formula():
    eps = np.array([[-1.0e-6, 0.3e-6], [0.3e-6, -2.0e-6]])   # every contact compressed
    sigma = _hex_lattice_stress(eps)
    gamma, k = np.pi / (2 * np.sqrt(3)), 6
    v = moduli.voigt(moduli.x_isotropic(gamma, k), KN, KT)
    want = 2 * v.G * eps + v.lam * np.trace(eps) * np.eye(2)
    np.testing.assert_allclose(sigma, want, rtol=1e-5, atol=1e-5 * np.abs(want).max())
    paper = moduli.voigt_paper(gamma, k, KN, KT)
    want_paper = 2 * paper.G * eps + paper.lam * np.trace(eps) * np.eye(2)
    np.testing.assert_allclose(sigma, 2 * want_paper, rtol=1e-5,
                               atol=1e-5 * np.abs(want).max())


def test_voigt_tensor_of_isotropic_fabric():
    rng = np.random.default_rng(2)
    ang = rng.uniform(0, np.pi, 200_000)
    b = 0.008 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    area = 1.0
    c = moduli.voigt_tensor(b, area, KN, KT)
    X = np.sum(b**2) / area
    v = moduli.voigt(X, KN, KT)
    tol = 4 / np.sqrt(len(ang))                      # sampling error of the averages
    assert c[0, 0, 0, 0] == pytest.approx(v.M, rel=tol)
    assert c[1, 1, 1, 1] == pytest.approx(v.M, rel=tol)
    assert c[0, 0, 1, 1] == pytest.approx(v.lam, rel=3 * tol)
    assert c[0, 1, 0, 1] == pytest.approx(v.G, rel=tol)
    assert np.allclose(c, c.transpose(2, 3, 0, 1))


def test_hex_lattice_voigt_tensor_is_exactly_isotropic():
    ang = np.array([0.0, np.pi / 3, 2 * np.pi / 3])
    b = 0.008 * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    area = 2 * np.sqrt(3) * 0.004**2
    c = moduli.voigt_tensor(b, area, KN, KT)
    v = moduli.voigt(moduli.x_isotropic(np.pi / (2 * np.sqrt(3)), 6), KN, KT)
    np.testing.assert_allclose([c[0, 0, 0, 0], c[1, 1, 1, 1], c[0, 0, 1, 1], c[0, 1, 0, 1]],
                               [v.M, v.M, v.lam, v.G], rtol=1e-12)


def test_paper_numbers():
    """The paper's Voigt numbers (docs/errata.md#voigt) in its units (kn' = 2e4, kt' = 4e3,
    gamma = 0.83, k = 4.7)."""
    kn, kt = 2.0e4, 4.0e3
    v = moduli.voigt(moduli.x_isotropic(0.83, 4.7), kn, kt)
    p = moduli.voigt_paper(0.83, 4.7, kn, kt)
    r = moduli.uniform_stress(moduli.x_isotropic(0.83, 4.7), kn, kt)
    assert p.E == pytest.approx(9.31e3, rel=2e-3) and p.nu == pytest.approx(0.25)
    assert v.E == pytest.approx(1.86e4, rel=2e-3) and v.E == pytest.approx(2 * p.E)
    assert r.nu == pytest.approx(0.5) and r.E / v.E == pytest.approx(2 / 3)
    assert v.M == pytest.approx(19868, rel=1e-3) and v.lam == pytest.approx(4967, rel=1e-3)


def test_continuum_increment():
    m = moduli.Isotropic(K=3.0, G=1.0)
    y = np.array([0.0, 0.05, 0.1])
    s11, s22, e22 = moduli.continuum_increment(y, h=0.1, rho=5.0, dg=-1.0, model=m)
    np.testing.assert_allclose(s22, [0.5, 0.25, 0.0])
    np.testing.assert_allclose(s11, m.nu * s22)
    np.testing.assert_allclose(e22, (1 - m.nu**2) / m.E * s22)
