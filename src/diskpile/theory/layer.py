"""Plane linear elasticity of a periodic layer on a rigid base under a surface point force.

Used to compare the granular pile's response to a small force on one surface disk (the
increment of the base reaction, and of the stress inside) with continuum elasticity, as in
Reydellet & Clement, PRL 86, 3308 (2001) and Goldenberg & Goldhirsch, Nature 435, 188
(2005): the width of the base profile against the pile height tells elastic from other
(e.g. hyperbolic, "force chain") propagation.

Problem. A 2D layer ``0 <= y <= h``, periodic in x with period W (one period of the
periodic pile; the load repeats every W), bonded to a rigid base (``u_x = u_y = 0`` at
y = 0), free on top except for a force at ``x = x0``: a vertical force P pushing DOWN and
a horizontal force Q along +x, i.e. with tension positive::

    sigma22(x, h) = -P delta(x - x0),    sigma12(x, h) = Q delta(x - x0).

No body force (this is the increment). Orthotropic material with axes x, y (Voigt
notation, engineering shear strain gamma = 2 E12)::

    sigma11 = C11 E11 + C12 E22,   sigma22 = C12 E11 + C22 E22,   sigma12 = C66 gamma

The stiffness is symmetric: a DEM tensor whose C1122 and C2211 differ (non-reciprocal)
must be given one C12 (e.g. their mean); fully anisotropic terms (C16, C26) are not
supported.

Fourier method. Every field is ``f0(y) + sum_{n>=1} 2 Re[f_n(y) exp(i k_n (x - x0))]``
with ``k_n = 2 pi n / W``. The n = 0 term is the uniform load P/W, Q/W carried straight to
the base: sigma22 = -P/W, sigma12 = Q/W, sigma11 = -(C12/C22) P/W, u_x = Q y / (W C66),
u_y = -P y / (W C22). For n >= 1, with ``u_x = i U``, ``u_y = V``, ``sigma12 = i T``,
``sigma22 = S`` (all times exp(i k x)) the Navier equations become a real first-order
system in ``eta = k y`` for ``z = (U, V, T/(k c), S/(k c))``, ``c = (C11 + C22)/2``::

    dz/deta = A z,   A = [[0, -1, c/C66, 0], [C12/C22, 0, 0, c/C22],
                          [Cb/c, 0, 0, -C12/C22], [0, 0, 1, 0]]

(rows: strain-displacement, equilibrium), ``Cb = C11 - C12^2/C22``; ``sigma11 = -k Cb U +
(C12/C22) S``. A does not depend on k. Its eigenvalues (the characteristic roots) come in
pairs ``+-lambda`` with ``Re lambda > 0`` (positive definiteness); isotropy gives the
defective double root ``lambda = 1`` (fields ``(a + b k y) exp(+-k y)``). "Elliptic"
orthotropy, ``S66 + 2 S12 = 2 sqrt(S11 S22)`` in compliances, maps exactly onto isotropy
(1/E = sqrt(S11 S22), nu = -S12/sqrt(S11 S22)) by ``y = beta y'``, ``beta = (S11/S22)^(1/4)``:
its base profile is that of an isotropic layer of height h/beta, narrower when C22 > C11.

Numerical stability. The two invariant subspaces of A (Re > 0: fields decaying downwards
from the top; Re < 0: decaying upwards from the base) are taken from an ordered real Schur
decomposition, an orthonormal basis that stays well conditioned when the roots coincide
(no eigenvectors are used, so the isotropic Jordan block needs no special case). In each
subspace the 2x2 matrix exponential is written in closed form, always in its decaying
direction: the growing modes are referred to the top, the decaying ones to the base::

    z(eta) = X+ expm(A+ (eta - H)) a + X- expm(A- eta) b,   H = k h,

so that nothing exceeds O(1) for any k h (the terms underflow to zero instead): u(0) = 0
and the top tractions give a 4x4 system per mode whose matrix tends to the (invertible)
half-space pair ``[[0, X-_u], [X+_t, 0]]`` as k h grows.

Singular part. The point force makes the series diverge at the surface. The half-space
(h -> infinity) part of each mode, ``X+ expm(-A+ k d) X+_t^-1 t_n`` at depth d = h - y, is
summed over n in closed form (geometric series of ``exp(-k (lambda d - i (x - x0)))``, and
a logarithm for the displacements, whose terms carry 1/k; the divided differences in
lambda are written stably so that the double root is smooth). What is left, the effect of
the base, decays like ``exp(-lambda k (2h - d))``, at worst ``exp(-lambda k h)`` at the
base, at every depth. So the default number of modes depends on h/W only:
``N = ceil(DECAY W / (2 pi lambda_min h))``, ``lambda_min = min Re lambda``: the last term
is ``exp(-DECAY)`` ~ 4e-18 times a polynomial in k h, far below the 1e-10 relative the
base reaction needs, and the fields are then exact (to rounding) at every point
``0 <= y <= h`` except the load point itself.

References: the point force on an isotropic half-plane, Flamant (1892) (:func:`flamant`;
Johnson, Contact Mechanics, 1985, §2.2); elastic layers on a rigid base under surface
loads (tabulated isotropic solutions), Poulos & Davis, Elastic Solutions for Soil and Rock
Mechanics (1974).

Units: any consistent set. In diskpile's 2D convention P, Q are forces [N] and moduli and
stresses are [N/m]; per unit thickness (plane strain) P, Q are [N/m] and moduli and
stresses [Pa]. Stresses come out in units of P / length, displacements of P / modulus.

Room: a plane-elastic layer on a rigid base under a surface point force. Imports
``errors``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import schur

from ..errors import DiskpileError

__all__ = ["DECAY", "LayerError", "Orthotropic", "base_reaction", "default_modes",
           "displacement", "flamant", "profile_width", "stress"]

#: exponent ``lambda_min k_N h`` reached by the last mode of the default series
DECAY = 40.0
#: the most (mode, point) pairs evaluated at once (memory bound of the summation)
_CHUNK = 1 << 19


class LayerError(DiskpileError, ValueError):
    """An invalid input to the layer solution (one line)."""


@dataclass(frozen=True)
class Orthotropic:
    """A positive-definite orthotropic 2D stiffness with axes x, y (Voigt notation).

    Attributes:
        C11, C22, C12, C66: moduli [N/m in 2D, any consistent unit]; sigma11 =
            C11 E11 + C12 E22, sigma22 = C12 E11 + C22 E22, sigma12 = C66 gamma12.

    Raises:
        LayerError: unless C11 > 0, C22 > 0, C66 > 0 and C11 C22 > C12^2 (all finite).
    """

    C11: float
    C22: float
    C12: float
    C66: float

    def __post_init__(self):
        c = (self.C11, self.C22, self.C12, self.C66)
        if not all(math.isfinite(v) for v in c):
            raise LayerError(f"material constants must be finite, got {c}")
        if not (self.C11 > 0 and self.C22 > 0 and self.C66 > 0
                and self.C11 * self.C22 > self.C12**2):
            raise LayerError(f"stiffness C11={self.C11}, C22={self.C22}, C12={self.C12}, "
                             f"C66={self.C66} is not positive definite")

    @classmethod
    def isotropic(cls, E: float, nu: float) -> Orthotropic:
        """Isotropic plane stiffness: C11 = C22 = E/(1-nu^2), C12 = nu C11,
        C66 = E/(2(1+nu)).

        Args:
            E: 2D Young's modulus; nu: 2D Poisson's ratio, -1 < nu < 1.
        """
        if not -1 < nu < 1:
            raise LayerError(f"Poisson's ratio must lie in (-1, 1), got {nu}")
        c11 = E / (1 - nu**2)
        return cls(c11, c11, nu * c11, E / (2 * (1 + nu)))

    @property
    def roots(self) -> np.ndarray:
        """(2,) complex characteristic roots lambda (Re > 0): mode n varies in depth d
        like exp(-lambda k_n d); both 1 for isotropy, a complex pair or two reals else."""
        return np.linalg.eigvals(_model(self).ap)


@dataclass(frozen=True)
class _Model:
    """The material's modal data (see the module docstring); ``+`` for Re > 0."""

    ref: float          # reference modulus of the scaled tractions
    xp: np.ndarray      # (4, 2) basis of the Re > 0 invariant subspace
    xm: np.ndarray      # (4, 2) basis of the Re < 0 invariant subspace
    ap: np.ndarray      # (2, 2) A restricted to it: A xp = xp ap
    am: np.ndarray      # (2, 2) A xm = xm am
    stress: np.ndarray  # (3, 4) amplitudes of (s11, s22, s12) from (kU, kV, T/c, S/c)
    lam_min: float      # min Re of the roots


@lru_cache(maxsize=32)
def _model(m: Orthotropic) -> _Model:
    c = 0.5 * (m.C11 + m.C22)
    r = m.C12 / m.C22
    a = np.array([[0.0, -1.0, c / m.C66, 0.0],
                  [r, 0.0, 0.0, c / m.C22],
                  [(m.C11 - m.C12 * r) / c, 0.0, 0.0, -r],
                  [0.0, 0.0, 1.0, 0.0]])
    tp, zp, _ = schur(a, output="real", sort="rhp")
    tm, zm, _ = schur(a, output="real", sort="lhp")
    ap = tp[:2, :2]
    st = np.array([[-(m.C11 - m.C12 * r) / c, 0, 0, r], [0, 0, 0, 1], [0, 0, 1j, 0]])
    return _Model(c, zp[:, :2], zm[:, :2], ap, tm[:2, :2], st,
                  float(np.linalg.eigvals(ap).real.min()))


def _mid_split(b: np.ndarray) -> tuple[float, complex]:
    """Mean m and half-difference s of the eigenvalues of a 2x2 matrix (m +- s)."""
    return 0.5 * (b[0, 0] + b[1, 1]), np.sqrt(complex(0.25 * (b[0, 0] - b[1, 1])**2
                                                      + b[0, 1] * b[1, 0]))


def _sinhc(z):
    z = np.asarray(z, dtype=complex)
    nz = np.where(z == 0, 1.0, z)
    return np.where(z == 0, 1.0, np.sinh(nz) / nz)


def _expm2(b: np.ndarray, t) -> tuple[np.ndarray, np.ndarray]:
    """expm(b t) = ch I + sh (b - m I) for a real 2x2 b (eigenvalues m +- s) and real t
    (...,): returns the real (ch, sh) shaped like t, in closed form ``ch = exp(m t)
    cosh(s t)``, ``sh = exp(m t) sinh(s t)/s``; for t where the eigenvalues of b t have
    Re <= 0 (the only use here) nothing overflows, and s -> 0 is smooth."""
    m, s = _mid_split(b)
    t = np.asarray(t, dtype=float)
    z = s * t
    small = np.abs(z) < 1
    zs = np.where(small, z, 0)
    ch = np.exp(m * t) * np.cosh(zs)
    sh = np.exp(m * t) * t * _sinhc(zs)
    if s != 0:                      # |s t| >= 1: the two exponentials, no cancellation
        ep, em = np.exp(np.where(small, 0, (m + s) * t)), np.exp(np.where(small, 0,
                                                                           (m - s) * t))
        ch = np.where(small, ch, 0.5 * (ep + em))
        sh = np.where(small, sh, (ep - em) / (2 * s))
    return ch.real, sh.real


def _expm2_matrix(b: np.ndarray, t) -> np.ndarray:
    """expm(b t) (..., 2, 2), as :func:`_expm2`."""
    ch, sh = _expm2(b, t)
    m = _mid_split(b)[0]
    return ch[..., None, None] * np.eye(2) + sh[..., None, None] * (b - m * np.eye(2))


def _log1p_over(z):
    """log(1 + z) / z for complex z, accurate for small |z| (1 at z = 0)."""
    a, b = z.real, z.imag
    lg = 0.5 * np.log1p(2 * a + a * a + b * b) + 1j * np.arctan2(b, 1 + a)
    nz = np.where(z == 0, 1.0, z)
    return np.where(z == 0, 1.0, lg / nz)


def _half_sums(ap: np.ndarray, alpha, theta, order: int):
    """Closed forms of ``sum_{n>=1} n^-order expm(-ap n alpha) exp(i n theta)`` as
    ``C I - S (ap - m I)`` (order 0 or 1): returns (C, S) shaped like alpha."""
    m, s = _mid_split(ap)
    w0 = m * alpha - 1j * theta
    d = s * alpha
    om_p, om_m = -np.expm1(-(w0 + d)), -np.expm1(-(w0 - d))      # 1 - q+, 1 - q-
    e0 = np.exp(-w0) * alpha * _sinhc(d)
    if order == 0:
        c = 0.5 * (np.exp(-(w0 + d)) / om_p + np.exp(-(w0 - d)) / om_m)
        return c, e0 / (om_p * om_m)
    c = -0.5 * (np.log(om_p) + np.log(om_m))
    return c, e0 / om_m * _log1p_over(2 * np.exp(-w0) * np.sinh(d) / om_m)


def default_modes(width: float, height: float, material: Orthotropic) -> int:
    """The default number of Fourier modes: ``ceil(DECAY W / (2 pi lambda_min h))``.

    Args:
        width: period W; height: layer height h (same length unit); material: stiffness.

    Returns:
        N >= 1, such that the base's term ``exp(-lambda_min k_N h)`` is ``exp(-DECAY)``.
    """
    _check_geometry(width, height)
    return max(1, math.ceil(DECAY * width / (2 * np.pi * _model(material).lam_min * height)))


def _check_geometry(width, height):
    if not (math.isfinite(width) and math.isfinite(height) and width > 0 and height > 0):
        raise LayerError(f"width and height must be positive and finite, got {width}, "
                         f"{height}")


def _series(x, y, width, height, material, P, Q, x0, modes, order):
    """The n >= 1 sums ``sum_n n^-order (k z_n)(y) exp(i k_n (x - x0))`` in units of
    1/(W ref): (npts, 4) complex, with the broadcast shape and the model."""
    _check_geometry(width, height)
    if not all(math.isfinite(v) for v in (P, Q, x0)):
        raise LayerError(f"P, Q and x0 must be finite, got {P}, {Q}, {x0}")
    if modes is None:
        modes = default_modes(width, height, material)
    if isinstance(modes, bool) or not isinstance(modes, (int, np.integer)) or modes < 0:
        raise LayerError(f"modes must be a non-negative integer or None, got {modes!r}")
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    shape = x.shape
    x, y = x.ravel(), y.ravel()
    if not (np.all(np.isfinite(x)) and np.all(y >= 0) and np.all(y <= height)):
        raise LayerError(f"points must have finite x and 0 <= y <= h = {height}")
    md = _model(material)
    xp, xm, ap, am = md.xp, md.xm, md.ap, md.am
    theta = 2 * np.pi * (((x - x0) / width + 0.5) % 1.0 - 0.5)
    p = np.linalg.solve(xp[2:], np.array([-1j * Q, -P]))             # top traction
    mcen = _mid_split(ap)[0]
    with np.errstate(divide="ignore", invalid="ignore"):        # the load point itself
        c, s = _half_sums(ap, 2 * np.pi * (height - y) / width, theta, order)
    out = c[:, None] * (xp @ p) - s[:, None] * (xp @ (ap - mcen * np.eye(2)) @ p)
    yu, inv = np.unique(y, return_inverse=True)
    groups = [np.nonzero(inv == j)[0] for j in range(len(yu))] if len(yu) <= 64 else None
    step = max(1, _CHUNK // (len(x) + len(yu)))
    rise = np.exp(1j * np.arange(min(step, modes))[:, None] * theta)   # exp(i m theta)
    for n0 in range(1, modes + 1, step):
        n = np.arange(n0, min(modes + 1, n0 + step))
        k = 2 * np.pi * n / width
        eh = _expm2_matrix(ap, -k * height)                           # (B, 2, 2)
        mat = np.empty((len(n), 4, 4))
        mat[:, :2, :2] = xp[:2] @ eh
        mat[:, :2, 2:] = xm[:2]
        mat[:, 2:, :2] = xp[2:]
        mat[:, 2:, 2:] = xm[2:] @ _expm2_matrix(am, k * height)
        rhs = np.zeros((len(n), 4), dtype=complex)
        rhs[:, :2] = -(xp[:2] @ eh @ p)
        sol = np.linalg.solve(mat, rhs[..., None])[..., 0]             # (da, b) per mode
        sol *= n[:, None] ** (-float(order))
        kz = np.zeros((len(n), len(yu), 4), dtype=complex)             # (B, J, 4)
        # growing modes from the top, decaying ones from the base: X expm(B t) coef
        for basis, coef, blk, t in ((xp, sol[:, :2], ap, yu - height),
                                    (xm, sol[:, 2:], am, yu)):
            ch, sh = _expm2(blk, k[:, None] * t)
            shift = blk - _mid_split(blk)[0] * np.eye(2)
            kz += ch[..., None] * (coef @ basis.T)[:, None]
            kz += sh[..., None] * (coef @ (basis @ shift).T)[:, None]
        phase = rise[:len(n)] * np.exp(1j * n0 * theta)               # exp(i n theta)
        if groups is None:                                # scattered depths
            out += np.einsum("bpi,bp->pi", kz[:, inv], phase)
        else:                                             # few depths: one product each
            for j, g in enumerate(groups):
                out[g] += phase[:, g].T @ kz[:, j]
    return out, shape, md


def stress(x, y, *, width: float, height: float, material: Orthotropic, P: float = 1.0,
           Q: float = 0.0, x0: float = 0.0, modes: int | None = None):
    """Stress increments in the layer (tension positive).

    Args:
        x, y: coordinates [length], broadcast together; 0 <= y <= h (y = 0 the base).
        width: period W [length]; height: layer height h [length]; material: stiffness.
        P: vertical force at (x0, h), positive DOWN [force; see the module's units].
        Q: horizontal force at (x0, h), positive along +x [force].
        x0: abscissa of the force [length].
        modes: number of Fourier modes of the base correction (default
            :func:`default_modes`; the half-space part is summed exactly anyway).

    Returns:
        (s11, s22, s12), arrays of the broadcast shape [P / length]; infinite or NaN at
        the load point itself.

    Raises:
        LayerError: bad geometry, modes, or a point outside the layer.
    """
    z, shape, md = _series(x, y, width, height, material, P, Q, x0, modes, 0)
    s = 2 * (z @ md.stress.T).real / width
    s0 = np.array([-material.C12 / material.C22 * P, -P, Q]) / width
    return tuple((s[:, i] + s0[i]).reshape(shape) for i in range(3))


def displacement(x, y, *, width: float, height: float, material: Orthotropic,
                 P: float = 1.0, Q: float = 0.0, x0: float = 0.0, modes: int | None = None):
    """Displacement increments in the layer (zero on the base).

    Args:
        As :func:`stress`.

    Returns:
        (ux, uy), arrays of the broadcast shape [P / modulus, a length]; the surface has a
        logarithmic singularity at the load point (infinite there).
    """
    z, shape, md = _series(x, y, width, height, material, P, Q, x0, modes, 1)
    y = np.broadcast_to(np.asarray(y, dtype=float), shape).ravel()
    u = z[:, :2] * np.array([1j, 1.0])
    u = 2 * u.real / (2 * np.pi * md.ref)
    ux = u[:, 0] + Q * y / (width * material.C66)
    uy = u[:, 1] - P * y / (width * material.C22)
    return ux.reshape(shape), uy.reshape(shape)


def base_reaction(x, *, width: float, height: float, material: Orthotropic, P: float = 1.0,
                  Q: float = 0.0, x0: float = 0.0, modes: int | None = None):
    """The load the layer transmits to the base, per unit length of base, at abscissae x.

    Sign convention (the same as the load's): ``p = -sigma22(x, 0)`` is the vertical force
    per length pushing DOWN on the base, equal to the force per length the base exerts UP
    on the layer, positive under a downward P; ``q = sigma12(x, 0)`` is the horizontal
    force per length the layer exerts on the base along +x (the base pushes the layer
    with -q). Over one period, the integrals of p and q are P and Q exactly.

    Args:
        x: abscissae [length], any shape; the others as :func:`stress`.

    Returns:
        (p, q), arrays shaped like x [P / length].
    """
    x = np.asarray(x, dtype=float)
    _, s22, s12 = stress(x, np.zeros_like(x), width=width, height=height, material=material,
                         P=P, Q=Q, x0=x0, modes=modes)
    return -s22, s12


def flamant(x, depth, P: float = 1.0):
    """Flamant's stress under a vertical line force P on an isotropic half-plane.

    The force acts DOWN at the origin of the surface; the point is at horizontal offset x
    and ``depth`` below the surface, in the layer's frame (y up, so y = -depth). With
    ``r^2 = x^2 + depth^2`` (tension positive)::

        s22 = -2 P depth^3 / (pi r^4),  s11 = -2 P x^2 depth / (pi r^4),
        s12 = +2 P x depth^2 / (pi r^4)

    (a purely radial compression -2 P cos(theta) / (pi r)). Johnson's ``tau_xz = -2 P x
    z^2 / (pi r^4)`` is the same shear with z pointing into the solid: s12 = -tau_xz. The
    stress does not depend on the elastic constants.

    Args:
        x: horizontal offsets [length]; depth: depths > 0 [length] (broadcast together).
        P: the force [force; see the module's units].

    Returns:
        (s11, s22, s12), arrays of the broadcast shape [P / length].
    """
    x, d = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(depth, dtype=float))
    f = 2 * P * d / (np.pi * (x * x + d * d) ** 2)
    return -f * x * x, -f * d * d, f * x * d


def profile_width(x, f, *, baseline: float = 0.0, period: float | None = None):
    """Full width at half maximum of a sampled single-peaked profile, and its peak.

    The peak is the largest finite sample (the first if several); the half level is
    ``baseline + (peak - baseline)/2``. From the peak, the nearest sample at or below the
    level is sought on each side and the crossing is interpolated linearly between it and
    its neighbour towards the peak. Non-finite samples are dropped first.

    Rule for NaN: the width is NaN when the peak does not exceed the baseline, or when the
    profile does not fall to the half level on both sides of the peak (e.g. a monotone
    profile, or one cut by the window); the peak is NaN only when no sample is finite.

    Args:
        x: (M,) strictly increasing sample abscissae [length].
        f: (M,) sampled values (e.g. a base reaction, or a histogram).
        baseline: level counted as zero (default 0).
        period: if given, the profile is periodic with this period (``x`` spanning less
            than one period): the search wraps around and the width may straddle the ends.

    Returns:
        (fwhm, peak): the width [unit of x] and the peak value [unit of f].

    Raises:
        LayerError: x and f not 1D of equal length, x not strictly increasing, or x
            spanning a period or more.
    """
    x, f = np.asarray(x, dtype=float), np.asarray(f, dtype=float)
    if x.ndim != 1 or x.shape != f.shape:
        raise LayerError(f"x and f must be 1D of equal length, got {x.shape}, {f.shape}")
    if x.size > 1 and not np.all(np.diff(x) > 0):
        raise LayerError("x must be strictly increasing")
    if period is not None and x.size and not x[-1] - x[0] < period:
        raise LayerError(f"x spans {x[-1] - x[0]}, not less than the period {period}")
    ok = np.isfinite(f)
    x, f = x[ok], f[ok]
    if not f.size:
        return math.nan, math.nan
    i = int(np.argmax(f))
    peak = float(f[i])
    level = baseline + 0.5 * (peak - baseline)
    if not peak > baseline:
        return math.nan, peak
    if period is None:
        xe, fe, lo, hi = x, f, 0, f.size
    else:
        xe = np.concatenate([x - period, x, x + period])
        fe = np.tile(f, 3)
        i += f.size
        lo, hi = i - f.size + 1, i + f.size
    left = np.nonzero(fe[lo:i] <= level)[0]
    right = np.nonzero(fe[i + 1:hi] <= level)[0]
    if not (left.size and right.size):
        return math.nan, peak
    j, r = lo + left[-1], i + 1 + right[0]
    xl = xe[j] + (level - fe[j]) * (xe[j + 1] - xe[j]) / (fe[j + 1] - fe[j])
    xr = xe[r - 1] + (fe[r - 1] - level) * (xe[r] - xe[r - 1]) / (fe[r - 1] - fe[r])
    return float(xr - xl), peak
