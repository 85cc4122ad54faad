"""The elastic layer on a rigid base under a surface point force: global equilibrium,
Flamant's limit, the thin and thick layer limits, the field equations, one Fourier mode
against an independent boundary-value solve, and the helpers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from diskpile.errors import DiskpileError
from diskpile.theory import layer
from diskpile.theory.layer import LayerError, Orthotropic

ISO = Orthotropic.isotropic(2.0, 0.3)
TALL = Orthotropic(1.0, 3.0, 0.3, 0.35)       # C22 > C11, two distinct real roots
WIDE = Orthotropic(3.0, 1.0, 0.3, 0.35)       # C11 > C22, the swapped one
PAIR = Orthotropic(3.0, 1.0, 0.2, 1.5)        # a complex pair of roots
MATERIALS = pytest.mark.parametrize("mat", [ISO, TALL, PAIR], ids=["iso", "tall", "pair"])


def _d4(f, t, step):
    """Fourth-order central difference of f at t."""
    return (-f(t + 2 * step) + 8 * f(t + step) - 8 * f(t - step) + f(t - 2 * step)) / (
        12 * step)


@MATERIALS
@pytest.mark.parametrize("h", [0.05, 1.0])
def test_base_reaction_integrates_to_the_load(mat, h):
    W, P, Q = 2.0, 1.7, -0.6
    x = np.arange(4096) * W / 4096           # the trapezoid rule is spectral for a period
    p, q = layer.base_reaction(x, width=W, height=h, material=mat, P=P, Q=Q, x0=0.37)
    assert p.mean() * W == pytest.approx(P, rel=1e-8)
    assert q.mean() * W == pytest.approx(Q, rel=1e-8)


@pytest.mark.parametrize("h", [50.0, 100.0, 200.0])
def test_thick_layer_tends_to_flamant(h):
    W, d = 20 * h, 1.0
    x = np.linspace(-3 * d, 3 * d, 61)
    s11, s22, s12 = layer.stress(x, h - d, width=W, height=h, material=ISO)
    f11, f22, f12 = layer.flamant(x, d)
    peak = 2 / (np.pi * d)
    # s22 and s12: the base changes them by O((d/h)^3) (the correction field, on the
    # scale h, has zero traction at the surface); s11 feels the horizontal constraint of
    # the base at O(d/h): about 0.66 d/h here (6e-6, 3.5e-5 and 0.013 at h = 50)
    assert np.abs(s22 - f22).max() < 2e-5 * peak * (50 / h) ** 3
    assert np.abs(s12 - f12).max() < 1e-4 * peak * (50 / h) ** 3
    assert np.abs(s11 - f11).max() < 0.8 * peak * d / h


def test_flamant_error_decreases_with_depth_of_layer():
    d, x = 1.0, np.linspace(-3, 3, 31)
    err = []
    for h in (25.0, 50.0, 100.0):
        s = layer.stress(x, h - d, width=20 * h, height=h, material=ISO)
        err.append(max(np.abs(a - b).max() for a, b in zip(s, layer.flamant(x, d))))
    assert err[0] > 1.9 * err[1] and err[1] > 1.9 * err[2]   # ~ 1/h (the s11 term)


def test_flamant_is_radial_compression():
    x, d = np.array([-2.0, 0.5, 3.0]), np.array([1.0, 2.0, 0.3])
    s11, s22, s12 = layer.flamant(x, d, P=2.0)
    r = np.hypot(x, d)
    er = np.stack([x / r, -d / r])          # from the load point to (x, -d), y up
    sr = -2 * 2.0 * (d / r) / (np.pi * r)
    np.testing.assert_allclose(s11, sr * er[0] ** 2, rtol=1e-14)
    np.testing.assert_allclose(s22, sr * er[1] ** 2, rtol=1e-14)
    np.testing.assert_allclose(s12, sr * er[0] * er[1], rtol=1e-14)


def test_thin_layer_base_reaction_scales_with_height():
    W, out = 1.0, []
    for h in (0.01, 0.005):
        x = np.linspace(-4 * h, 4 * h, 801)          # the same 1/100 h sampling
        p, _ = layer.base_reaction(x, width=W, height=h, material=ISO)
        out.append(layer.profile_width(x, p))
    (w1, p1), (w2, p2) = out
    # h << W: an infinite layer, whose base profile is (P/h) F(x/h); the images are
    # exponentially small, and the samples scale with h too
    assert w1 / 0.01 == pytest.approx(w2 / 0.005, rel=1e-8)
    assert p1 * 0.01 == pytest.approx(p2 * 0.005, rel=1e-10)
    assert 1.0 < w1 / 0.01 < 1.3             # about 1.12 h for nu = 0.3


@pytest.mark.parametrize("h", [1.0, 2.0, 4.0])
def test_tall_layer_base_reaction_is_uniform(h):
    W = 1.0
    p, q = layer.base_reaction(np.linspace(0, W, 65), width=W, height=h, material=ISO)
    # the first mode, k = 2 pi / W, decays like exp(-k h) times a polynomial in k h;
    # (k h)^2 exp(-k h) bounds it here by a factor 1.7 to 8
    kh = 2 * np.pi * h / W
    assert np.abs(p - 1 / W).max() < kh**2 * np.exp(-kh) / W
    assert np.abs(q).max() < kh**2 * np.exp(-kh) / W


@MATERIALS
def test_field_equations(mat):
    W, h, x0, P, Q = 2.0, 1.0, 0.3, 1.0, 0.4
    kw = dict(width=W, height=h, material=mat, P=P, Q=Q, x0=x0)
    gx, gy = np.meshgrid(np.linspace(-0.9, 0.9, 7), np.linspace(0.1, 0.8, 5))
    gx, gy = gx.ravel(), gy.ravel()
    step = 1e-3

    def comp(i, along):
        if along == "x":
            return lambda t: layer.stress(t, gy, **kw)[i]
        return lambda t: layer.stress(gx, t, **kw)[i]

    s11, s22, s12 = layer.stress(gx, gy, **kw)
    scale = np.abs(np.concatenate([s11, s22, s12])).max()
    div1 = _d4(comp(0, "x"), gx, step) + _d4(comp(2, "y"), gy, step)
    div2 = _d4(comp(2, "x"), gx, step) + _d4(comp(1, "y"), gy, step)
    # the truncation error of the stencil is ~ step^4 (and rounding eps / step)
    assert np.abs(div1).max() < 1e-5 * scale / h
    assert np.abs(div2).max() < 1e-5 * scale / h

    # the strains of the displacement give back the stress through C
    def ux(a, b):
        return layer.displacement(a, b, **kw)[0]

    def uy(a, b):
        return layer.displacement(a, b, **kw)[1]

    e11 = _d4(lambda t: ux(t, gy), gx, step)
    e22 = _d4(lambda t: uy(gx, t), gy, step)
    g12 = _d4(lambda t: ux(gx, t), gy, step) + _d4(lambda t: uy(t, gy), gx, step)
    np.testing.assert_allclose(mat.C11 * e11 + mat.C12 * e22, s11, atol=1e-7 * scale)
    np.testing.assert_allclose(mat.C12 * e11 + mat.C22 * e22, s22, atol=1e-7 * scale)
    np.testing.assert_allclose(mat.C66 * g12, s12, atol=1e-7 * scale)

    # free top away from the force, clamped base
    xt = x0 + np.linspace(0.05, W - 0.05, 40)
    _, t22, t12 = layer.stress(xt, h, **kw)
    assert np.abs(t22).max() < 1e-12 * P / W       # rounding only: the sums are exact
    assert np.abs(t12).max() < 1e-12 * P / W
    bx, by = layer.displacement(xt, 0.0, **kw)
    assert np.abs(bx).max() < 1e-12 * P / mat.C66
    assert np.abs(by).max() < 1e-12 * P / mat.C66


@MATERIALS
def test_large_k_h_is_stable(mat):
    # 4000 modes reach k h ~ 6000 on this layer: nothing overflows, and the extra modes
    # change nothing (the default series is already exact to rounding)
    kw = dict(width=4.0, height=1.0, material=mat, P=1.0, Q=0.5)
    x, y = np.linspace(0.05, 3.95, 30), np.array([[0.0], [0.3], [1.0]])
    a = layer.stress(x, y, **kw)
    b = layer.stress(x, y, modes=4000, **kw)
    for u, v in zip(a, b):
        assert np.all(np.isfinite(v))
        np.testing.assert_allclose(v, u, rtol=0, atol=1e-13)


def test_double_root_is_smooth():
    # isotropy is the defective double root; a nearby orthotropic material (C22 up by
    # 1e-7: two distinct roots 1 +- 2e-4) must give the same answer to O(1e-7)
    kw = dict(width=2.0, height=0.5, P=1.0, Q=0.3)
    near = Orthotropic(ISO.C11, ISO.C22 * (1 + 1e-7), ISO.C12, ISO.C66)
    x, y = np.linspace(-0.975, 0.975, 40), np.array([[0.0], [0.45], [0.5]])
    for u, v in zip(layer.stress(x, y, material=ISO, **kw),
                    layer.stress(x, y, material=near, **kw)):
        np.testing.assert_allclose(v, u, rtol=0, atol=1e-6 * np.abs(u).max())


def _bvp_mode(mat, k, h, top, vertical):
    """One Fourier mode of the bonded layer by scipy's collocation BVP solver, from the
    second-order Navier equations in (U, V) written directly for that parity:
    vertical: u_x = U sin, u_y = V cos, top cos-coefficient of s22 = ``top``;
    horizontal: u_x = U cos, u_y = V sin, top cos-coefficient of s12 = ``top``.
    Returns the base coefficient of -s22 (vertical) or of s12 (horizontal)."""
    c11, c22, c12, c66 = mat.C11, mat.C22, mat.C12, mat.C66
    sg = 1.0 if vertical else -1.0

    def ode(y, z):
        u, du, v, dv = z
        return np.vstack([du, (sg * (c12 + c66) * k * dv + c11 * k**2 * u) / c66,
                          dv, (-sg * (c12 + c66) * k * du + c66 * k**2 * v) / c22])

    def bc(za, zb):
        u, du, v, dv = zb
        if vertical:
            top_bc = [du - k * v, c12 * k * u + c22 * dv - top]
        else:
            top_bc = [c66 * (du + k * v) - top, -c12 * k * u + c22 * dv]
        return np.array([za[0], za[2], *top_bc])

    y = np.linspace(0, h, 101)
    # tol 1e-8 on the residual gives the base coefficient to ~1e-11 (checked at 1e-10)
    sol = solve_bvp(ode, bc, y, np.zeros((4, y.size)), tol=1e-8, max_nodes=100000)
    assert sol.success
    z0 = sol.sol(0.0)
    return -c22 * z0[3] if vertical else c66 * z0[1]


@pytest.mark.parametrize("mat", [ISO, TALL, PAIR], ids=["iso", "tall", "pair"])
@pytest.mark.parametrize("n", [1, 3])
def test_one_mode_against_solve_bvp(mat, n):
    W, h, P, Q, M = 2.0, 0.7, 1.3, 0.8, 256
    x = np.arange(M) * W / M
    k = 2 * np.pi * n / W
    p, _ = layer.base_reaction(x, width=W, height=h, material=mat, P=P)
    _, q = layer.base_reaction(x, width=W, height=h, material=mat, Q=Q)
    # the cos coefficients of the sampled base profiles (no aliasing: k_M h ~ 560)
    ap = 2 / M * np.sum(p * np.cos(k * x))
    aq = 2 / M * np.sum(q * np.cos(k * x))
    assert ap == pytest.approx(_bvp_mode(mat, k, h, -2 * P / W, True), rel=1e-6)
    assert aq == pytest.approx(_bvp_mode(mat, k, h, 2 * Q / W, False), rel=1e-6)


def _elliptic(s11, s22, s12):
    """The orthotropic material of compliances S11, S22, S12 with S66 = 2 (sqrt(S11 S22)
    - S12) ("elliptic" orthotropy)."""
    c = np.linalg.inv([[s11, s12], [s12, s22]])
    return Orthotropic(float(c[0, 0]), float(c[1, 1]), float(c[0, 1]),
                       float(1 / (2 * (np.sqrt(s11 * s22) - s12))))


def test_elliptic_orthotropy_maps_onto_isotropy():
    # With y = beta y', beta = (S11/S22)^(1/4), the stresses s11 = s11'/beta^2, s22 =
    # s22', s12 = s12'/beta and displacements u' = (u_x, beta u_y) turn an elliptic
    # orthotropic layer of height h into an isotropic one (1/E' = sqrt(S11 S22), nu' =
    # -S12/sqrt(S11 S22)) of height h/beta, with the same P and Q' = beta Q; the bonded
    # base and the free top map onto themselves. An exact check of the orthotropic code
    # (C22 = 3 C11; the double root is 1/beta, not 1) against the isotropic one.
    s11, s22, s12 = 1.0, 1 / 3, -0.1
    mat = _elliptic(s11, s22, s12)
    beta = (s11 / s22) ** 0.25
    iso = Orthotropic.isotropic(1 / np.sqrt(s11 * s22), -s12 / np.sqrt(s11 * s22))
    W, h, P, Q, x0 = 2.0, 0.6, 1.0, 0.4, 0.2
    x, y = np.linspace(-1, 1, 21)[:, None], np.array([0.0, 0.1, 0.35, 0.59])
    a = layer.stress(x, y, width=W, height=h, material=mat, P=P, Q=Q, x0=x0)
    b = layer.stress(x, y / beta, width=W, height=h / beta, material=iso, P=P, Q=beta * Q,
                     x0=x0)
    scale = np.abs(b[1]).max()
    for u, v in zip(a, (b[0] / beta**2, b[1], b[2] / beta)):
        np.testing.assert_allclose(u, v, rtol=0, atol=1e-12 * scale)    # rounding: 5e-16
    ua = layer.displacement(x, y, width=W, height=h, material=mat, P=P, Q=Q, x0=x0)
    ub = layer.displacement(x, y / beta, width=W, height=h / beta, material=iso, P=P,
                            Q=beta * Q, x0=x0)
    scale = np.abs(ub[1]).max()
    np.testing.assert_allclose(ua[0], ub[0], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(beta * ua[1], ub[1], rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(mat.roots, [1 / beta] * 2, atol=1e-7)


def test_vertical_stiffness_narrows_the_base_profile():
    # The elliptic mapping above gives the base profile of height h/beta: a width
    # (S22/S11)^(1/4) ~ (C11/C22)^(1/4) that of the isotropic one, narrower for C22 > C11.
    # The same holds for these (non-elliptic) materials: 0.58 h against 1.12 h (isotropic,
    # same C12 and C66) and 1.01 h (C11 and C22 swapped).
    W, h = 1.0, 0.05
    x = np.linspace(-0.5, 0.5, 4001)
    iso = Orthotropic(1.0, 1.0, 0.3, 0.35)
    w = {m: layer.profile_width(x, layer.base_reaction(x, width=W, height=h,
                                                       material=m)[0])[0]
         for m in (iso, TALL, WIDE)}
    assert w[TALL] < 0.65 * w[iso]
    assert w[TALL] < 0.65 * w[WIDE]


def test_roots_and_default_modes():
    np.testing.assert_allclose(ISO.roots, [1.0, 1.0], atol=1e-7)   # sqrt(eps): defective
    r = np.sort(TALL.roots.real)
    # the biquadratic C22 C66 l^4 - (C11 C22 - C12^2 - 2 C12 C66) l^2 + C11 C66 = 0
    b = TALL.C11 * TALL.C22 - TALL.C12**2 - 2 * TALL.C12 * TALL.C66
    want = np.sqrt(np.roots([TALL.C22 * TALL.C66, -b, TALL.C11 * TALL.C66]))
    np.testing.assert_allclose(r, np.sort(want), rtol=1e-12)
    n = layer.default_modes(4.0, 1.0, TALL)
    assert r.min() * 2 * np.pi * n / 4.0 * 1.0 >= layer.DECAY


def test_errors():
    assert issubclass(LayerError, DiskpileError) and issubclass(LayerError, ValueError)
    with pytest.raises(LayerError, match="positive definite"):
        Orthotropic(1.0, 1.0, 1.0, 0.5)
    with pytest.raises(LayerError, match="positive definite"):
        Orthotropic(1.0, 1.0, 0.2, 0.0)
    with pytest.raises(LayerError, match="finite"):
        Orthotropic(1.0, np.nan, 0.2, 0.3)
    with pytest.raises(LayerError, match="Poisson"):
        Orthotropic.isotropic(1.0, 1.0)
    kw = dict(width=1.0, height=1.0, material=ISO)
    with pytest.raises(LayerError, match="0 <= y"):
        layer.stress(0.0, 1.5, **kw)
    with pytest.raises(LayerError, match="modes"):
        layer.stress(0.0, 0.5, modes=-1, **kw)
    with pytest.raises(LayerError, match="positive"):
        layer.base_reaction(0.0, width=1.0, height=0.0, material=ISO)


def test_profile_width_gaussian_and_periodic():
    sig = 0.7
    x = np.linspace(-5, 5, 1001)
    g = 3.0 * np.exp(-0.5 * (x - 0.4) ** 2 / sig**2)
    w, peak = layer.profile_width(x, g)
    assert w == pytest.approx(2 * np.sqrt(2 * np.log(2)) * sig, rel=1e-3)
    assert peak == pytest.approx(3.0, rel=1e-3)
    # the same peak centred on the end of a periodic window, with a NaN bin
    xp = np.linspace(0, 10, 1000, endpoint=False)
    gp = 3.0 * np.exp(-0.5 * ((xp - 9.9 + 5) % 10 - 5) ** 2 / sig**2)
    gp[500] = np.nan
    assert layer.profile_width(xp, gp, period=10.0)[0] == pytest.approx(w, rel=1e-3)
    assert np.isnan(layer.profile_width(xp, gp)[0])         # cut by the window
    # a baseline: the half level is measured from it
    wb, _ = layer.profile_width(x, g + 1.0, baseline=1.0)
    assert wb == pytest.approx(w, rel=1e-12)


def test_profile_width_nan_rules():
    x = np.linspace(0, 1, 11)
    w, peak = layer.profile_width(x, x)                     # monotone
    assert np.isnan(w) and peak == 1.0
    assert np.isnan(layer.profile_width(x, -1 - x)[0])       # never above the baseline
    assert all(np.isnan(layer.profile_width(x, np.full(11, np.nan))))
    with pytest.raises(LayerError, match="increasing"):
        layer.profile_width(x[::-1], x)
    with pytest.raises(LayerError, match="period"):
        layer.profile_width(x, x, period=0.5)
