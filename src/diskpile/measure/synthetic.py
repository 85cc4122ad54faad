"""Synthetic increments with a known answer, for validating the estimators of
:mod:`diskpile.measure.elastic` on a real pile's geometry.

The "truth" is the continuum solution of a pile of height h under a gravity change
(lateral confinement, E11 = 0): dsigma22 = s (y - h), dsigma11 = nu dsigma22 and
dE22 = dsigma22 / C22(y), with the load s = rho dg per unit height and the constrained
modulus C22 = E / (1 - nu^2), uniform or varying linearly with height. The vertical
displacement is its integral from the base, u_y(y) = int_0^y dE22, u_x = 0.

The noise imitates what a DEM pile adds (measured on the paper's piles, docs/precision.md):

* displacements: a smooth Gaussian random field (random Fourier modes periodic in x, of
  correlation length ``correlation``) of rms ``smooth`` and a white
  per-disk part of rms ``white``, both in units of (the interior mean |dE22|) x D_max. The
  smooth part makes the slice strains scatter about their line (measured: 12-20 % of the
  mean |dE22|), the white part the per-disk strain fluctuation (measured: ~50 %);
* stresses: a white per-disk part of rms ``stress_noise`` times the interior mean
  |dsigma22| (measured slice scatter 2-10 %).

Every draw comes from ``numpy.random.default_rng(seed)``.

Room: synthetic increments with a known answer, for validating the estimators. Imports
nothing of diskpile.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Truth", "Noise", "draw"]


@dataclass(frozen=True)
class Truth:
    """The continuum solution the synthetic increments follow.

    Attributes:
        C22: constrained modulus at height ``y_ref`` [stress unit].
        nu: the ratio dsigma11 / dsigma22 [-].
        load: s = rho dg, the slope of dsigma22 in height [stress unit per m] (> 0 for a
            gravity reduction: dsigma22 = s (y - h) < 0 below the top).
        h: height of the free surface [m].
        gradient: relative change of C22 per metre of height [1/m] (0: uniform).
        y_ref: the height where C22 holds [m].
    """

    C22: float
    nu: float
    load: float
    h: float
    gradient: float = 0.0
    y_ref: float = 0.0

    def modulus(self, y: np.ndarray) -> np.ndarray:
        """(N,) C22 at heights y [stress unit]."""
        return self.C22 * (1.0 + self.gradient * (np.asarray(y) - self.y_ref))

    def e22(self, y: np.ndarray) -> np.ndarray:
        """(N,) dE22 at heights y [-]."""
        return self.load * (np.asarray(y) - self.h) / self.modulus(y)

    def uy(self, y: np.ndarray, points: int = 2001) -> np.ndarray:
        """(N,) u_y(y) = int_0^y dE22 [m] (trapezoidal rule on a fine grid)."""
        grid = np.linspace(0.0, max(float(np.max(y)), self.h), points)
        e = self.e22(grid)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (e[1:] + e[:-1]) * np.diff(grid))])
        return np.interp(y, grid, cum)


@dataclass(frozen=True)
class Noise:
    """Noise amplitudes (see the module docstring).

    Attributes:
        smooth: rms of the smooth displacement field [(mean |dE22|) D_max].
        white: rms of the per-disk displacement noise [(mean |dE22|) D_max].
        correlation: correlation length of the smooth field [D_max].
        modes: number of random Fourier modes of the smooth field.
        stress_noise: rms of the per-disk stress noise [mean |dsigma22|].
    """

    smooth: float = 1.0
    white: float = 0.8
    correlation: float = 2.0
    modes: int = 256
    stress_noise: float = 0.3


def draw(pos: np.ndarray, width: float, d_max: float, truth: Truth, noise: Noise,
         seed: int, interior: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One synthetic draw on the disk centres ``pos`` (N, 2) [m] of a periodic strip of
    width ``width`` [m].

    Args:
        interior: (N,) the disks whose mean |dE22| and |dsigma22| set the noise scale
            (default: all).

    Returns:
        (u (N, 2) displacement increments [m], dsigma (N, 2) per-disk dsigma11, dsigma22
        [stress unit]).
    """
    rng = np.random.default_rng(seed)
    pos = np.asarray(pos, float)
    x, y = pos[:, 0], pos[:, 1]
    interior = np.ones(len(y), bool) if interior is None else interior
    e_scale = float(np.mean(np.abs(truth.e22(y[interior]))))
    s22 = truth.load * (y - truth.h)
    s_scale = float(np.mean(np.abs(s22[interior])))
    u = np.zeros_like(pos)
    u[:, 1] = truth.uy(y)
    # smooth field: random Fourier modes, wave vectors drawn from an isotropic normal of
    # std 1/correlation (a Gaussian covariance of length ~correlation), kx rounded to the
    # period's 2 pi n / width (n = 0 included: the horizontally uniform part)
    xi = noise.correlation * d_max
    k = rng.normal(0.0, 1.0 / xi, (noise.modes, 2))
    kx = 2 * np.pi / width * np.round(k[:, 0] * width / (2 * np.pi))
    ky = k[:, 1]
    phase = rng.uniform(0.0, 2 * np.pi, (noise.modes, 2))
    amp = rng.normal(size=(noise.modes, 2))
    arg = np.outer(x, kx) + np.outer(y, ky)
    field = np.stack([np.cos(arg + phase[:, c]) @ amp[:, c] for c in range(2)], axis=1)
    field *= noise.smooth * e_scale * d_max / np.sqrt(np.mean(field[interior] ** 2))
    u += field + rng.normal(0.0, noise.white * e_scale * d_max, pos.shape)
    sig = np.stack([truth.nu * s22, s22], axis=1)
    sig += rng.normal(0.0, noise.stress_noise * s_scale, sig.shape)
    return u, sig
