"""The load cases and the full elastic tensor: the engine's lateral strain against the frozen
network's, Maxwell-Betti reciprocity of the network, and the three cases on the 60-disk pile."""

from __future__ import annotations

import json

import numpy as np
import pytest

from diskpile import anisotropy, config
from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.native import Engine
from diskpile.frame import Frame
from diskpile.measure import tensor
from diskpile.theory import frozen

#: the 60-disk test pile is 5 diameters tall: half-width slices, half-width margins
SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)


@pytest.fixture(scope="module")
def before(reference):
    st = reference.stages["before"]
    return Frame.from_state(st.state, float(st.attrs["gravity"]))


@pytest.mark.parametrize("folds", ["rounded", "exact"])
def test_engine_lateral_strain_is_the_frozen_networks_affine_stretch(reference, small_cfg,
                                                                      folds):
    """The engine's jump (springs included) and the frozen network's prescribed part of
    Delta agree contact by contact: the overlap changes by -d0n (to second order in the
    strain) and the tangential spring by -d0t (ft = -kt xi, dft = kt Delta.t); with either
    frame of the positions (exact folds: the stretched period rounded to its frame)."""
    state = reference.stages["before"].state
    law = small_cfg.contact_law()
    e = -2e-4
    eng = Engine(state, law, dt=small_cfg.integration.dt, gravity=small_cfg.gravity.g,
                 folds=folds)
    eng.strain_width(e)
    after = eng.state()
    assert after.box.width == pytest.approx(state.box.width * (1 + e), rel=1e-15)
    np.testing.assert_allclose(after.unwrapped[:, 0], state.unwrapped[:, 0] * (1 + e),
                               rtol=1e-14)
    np.testing.assert_array_equal(after.unwrapped[:, 1], state.unwrapped[:, 1])
    fr = Frame.from_state(state, small_cfg.gravity.g)
    d0n, d0t = frozen.affine_stretch(fr, e)
    key_b = {(a, b): k for k, (a, b) in enumerate(zip(fr.i, fr.j)) if b >= 0}
    nb0, nb1 = state.neighbors, after.neighbors
    xi0 = dict(zip(map(tuple, nb0.pairs.tolist()), nb0.xi))
    xi1 = dict(zip(map(tuple, nb1.pairs.tolist()), nb1.xi))

    def overlap(s, pairs, shift):
        d = s.pos[pairs[:, 1]] + shift * s.box.periods - s.pos[pairs[:, 0]]
        return dict(zip(map(tuple, pairs.tolist()),
                        s.radius[pairs[:, 0]] + s.radius[pairs[:, 1]] - np.hypot(*d.T)))

    ov0 = overlap(state, nb0.pairs, nb0.shift)
    ov1 = overlap(after, nb1.pairs, nb1.shift)
    checked = 0
    for (a, b), k in key_b.items():
        pair = (min(a, b), max(a, b))
        sign = 1.0 if a < b else -1.0    # the engine's t is that of the pair (i < j)
        assert ov1[pair] - ov0[pair] == pytest.approx(-d0n[k], abs=1e-3 * abs(d0n[k]) + 1e-15)
        cap = law.mu * fr.fn[k]
        if abs(law.kt * (xi0[pair] + sign * -d0t[k])) < 0.999 * cap:   # not capped
            assert xi1[pair] - xi0[pair] == pytest.approx(sign * -d0t[k], rel=1e-9,
                                                          abs=1e-18)
            checked += 1
    assert checked > 0.5 * len(key_b)     # the others sit at the cap (30 % here)


def test_frozen_network_is_reciprocal_to_solver_precision(before, small_cfg):
    """Maxwell-Betti on the symmetric K: the virial of the gravity case equals
    dg sum m u_y of the lateral case over e (1e-6 relative, the acceptance; it holds to
    ~1e-12), and the gravity and shear loads do each other equal work."""
    law = small_cfg.contact_law()
    dg, gx, e = -1.0, 0.2, -1e-4
    ra = frozen.solve(before, dg, law)
    rb = frozen.solve(before, 0.0, law, dgx=gx)
    rc = frozen.solve(before, 0.0, law, strain=e)
    fa, fb = frozen.load(before, dg), frozen.load(before, 0.0, gx)
    assert frozen.virial(before, ra) == pytest.approx(-(fa @ rc.dq) / e, rel=1e-6)
    assert frozen.virial(before, rb) == pytest.approx(-(fb @ rc.dq) / e, rel=1e-6)
    assert fa @ rb.dq == pytest.approx(fb @ ra.dq, rel=1e-6)
    # the affine part is in du, not in the periodic unknowns
    np.testing.assert_allclose(rc.du[:, 0] - rc.dq.reshape(-1, 3)[:, 0], e * before.pos[:, 0])


def test_frozen_lateral_strain_is_linear_and_balanced(before, small_cfg):
    """Doubling the strain doubles the response; the force increments of the stretched
    network balance every supported disk (the residual the solver reports)."""
    law = small_cfg.contact_law()
    r1 = frozen.solve(before, 0.0, law, strain=-1e-4)
    r2 = frozen.solve(before, 0.0, law, strain=-2e-4)
    np.testing.assert_allclose(r2.dfn, 2 * r1.dfn, rtol=1e-8, atol=1e-12 * np.abs(r1.dfn).max())
    assert r1.residual < 1e-8
    after = frozen.frozen_after_frame(before, r1)
    assert after.width == pytest.approx(before.width * (1 - 1e-4), rel=1e-14)


def test_combine_recovers_a_known_orthotropic_tensor():
    """The case algebra on exact continuum values: for a tensor C, case a gives C22, C12,
    case b C66, case c dsigma11 = C11 e + C12 dE22 with dE22 = -C21 e / C22."""
    c11, c22, c12, c21, c66 = 5.0e3, 9.0e3, 4.0e3, 4.5e3, 2.2e3
    e = -1e-4
    e22 = -c21 * e / c22
    got = tensor.combine({"C22": c22, "C12": c12}, {"C66": c66},
                         {"dsigma11_lateral": c11 * e + c12 * e22, "dsigma22_lateral": 0.0,
                          "dE22_lateral": e22}, e)
    for k, v in dict(C11=c11, C22=c22, C12=c12, C21=c21, C66=c66).items():
        assert got[k] == pytest.approx(v, rel=1e-12)
    assert got["youngs_modulus_vertical"] == pytest.approx(c22 - c12 * c21 / c11, rel=1e-12)
    assert got["ratio_C66_to_isotropic"] == pytest.approx(c66 / (0.5 * (c11 - c12)))


@pytest.fixture(scope="module")
def cases(reference, tmp_path_factory):
    out = tmp_path_factory.mktemp("elastic")
    return out, anisotropy.pile(reference.path, out, SMALL_PILE, quiet=True)


def test_three_cases_on_the_small_pile(cases, small_cfg):
    """Each load case runs on the 60-disk pile and gives the tensor with errors for the
    DEM and the frozen network, the Voigt tensor, and the contact changes per case."""
    out, r = cases
    for c in ("shear", "lateral"):
        assert (out / c / "run.h5").exists()
    for col in ("dem", "frozen_network", "voigt"):   # 5 D_max tall: only signs are noisy
        for k in tensor.COMPONENTS:
            assert np.isfinite(r[col][k]) and np.isfinite(r[col][f"{k}_err"]), (col, k)
            assert r[col][f"{k}_err"] > 0, (col, k)
    assert all(r["voigt"][k] > 0 for k in tensor.COMPONENTS)
    assert r["voigt"]["C12"] == r["voigt"]["C21"]
    assert abs(r["frozen_network"]["betti_ratio_linear"] - 1) < 1e-6
    # the measured frames of the network carry its geometric non-linearity, ~ the strain
    assert abs(r["frozen_network"]["betti_ratio"] - 1) < 1e-2
    assert r["cases"]["lateral"]["strain"] == pytest.approx(small_cfg.perturb.strain,
                                                            rel=1e-9)
    assert r["cases"]["shear"]["gravity_x"] == pytest.approx(
        small_cfg.perturb.shear * small_cfg.gravity.g)
    for c in anisotropy.CASES:
        assert {"opened", "closed", "sliding_after", "elastic"} <= set(r["cases"][c])
    on_disk = json.loads((out / anisotropy.FILE).read_text())
    assert on_disk["dem"]["C66"] == r["dem"]["C66"]
    assert "| C66 (case b) |" in (out / "elastic.md").read_text()


def test_rerun_reuses_the_cases_and_the_tensor(cases, reference):
    out, r = cases
    mtime = (out / anisotropy.FILE).stat().st_mtime_ns
    again = anisotropy.pile(reference.path, out, SMALL_PILE, quiet=True)
    assert json.dumps(again) == json.dumps(json.loads(json.dumps(r)))   # NaN-safe
    assert (out / anisotropy.FILE).stat().st_mtime_ns == mtime


def test_a_large_load_is_flagged_not_fitted(reference, tmp_path, capsys):
    """A lateral strain of 1 % opens and slides far more than 2 % of the contacts: the
    results say so and the command exits 1."""
    rc = main(["elastic", str(reference.path), "--out", str(tmp_path), "--strain", "0.01",
               "--quiet", "--slice-dmax", "0.75"])
    r = json.loads((tmp_path / anisotropy.FILE).read_text())
    assert rc == 1 and not r["elastic_response"] and not r["cases"]["lateral"]["elastic"]
    assert any(w.startswith("case lateral: response not elastic") for w in r["warnings"])
    assert "case lateral: response not elastic" in capsys.readouterr().out


@pytest.mark.parametrize("key, value, message", [
    ("case", "twist", "perturb.case = 'twist': must be one of"),
    ("shear", 0.0, "perturb.shear = 0.0: must be non-zero"),
    ("strain", 0.5, "perturb.strain = 0.5: must be in [-0.01, 0.01]"),
])
def test_bad_load_cases_are_one_line_errors(key, value, message):
    with pytest.raises(config.ConfigError, match=message.replace("[", r"\[").replace(
            "]", r"\]").replace("(", r"\(").replace(")", r"\)")):
        config.from_dict({"perturb": {key: value}})


def test_the_tensor_needs_a_gravity_run(reference, tmp_path, capsys):
    shear_run = tmp_path / "x"
    anisotropy.run_cases(reference.path, shear_run, quiet=True)
    rc = main(["elastic", str(shear_run / "shear" / "run.h5"), "--out", str(tmp_path / "y")])
    err = capsys.readouterr().err
    assert rc == 2 and "perturb.case = 'shear'" in err and len(err.strip().splitlines()) == 1


def test_point_force_profiles_on_the_small_pile(reference, tmp_path):
    """Two force positions on the 60-disk pile: every profile carries the whole force to
    the base (integral 1: the DEM to its rest tolerance, the network and the layer to
    round-off), the files are written, and a rerun reuses the cases."""
    from diskpile import pointload

    r = pointload.pile(reference.path, tmp_path, SMALL_PILE, positions=2, quiet=True)
    dx = np.asarray(r["bin_over_height"])
    for m in ("dem", "frozen_network", "isotropic_elastic"):
        total = float(np.sum(np.asarray(r[m]["profile"]) * dx))
        # the DEM's rest leaves the total vertical force balanced to ~1e-3 of the pile's
        # weight (60 disks), i.e. ~1e-2 of a force of 5 disk weights
        assert total == pytest.approx(1.0, abs=2e-2 if m == "dem" else 1e-6), m
        assert np.isfinite(r[m]["peak"])
    assert "error" in r["anisotropic_elastic"]          # no tensor given
    assert r["force_disk_weights"] == pytest.approx(5.0)
    assert len(r["load_x"]) == 2 and (tmp_path / "point_load.png").exists()
    assert (tmp_path / "x_0.000000" / "run.h5").exists()
    assert (tmp_path / "x_0.500000" / "run.h5").exists()
    again = pointload.pile(reference.path, tmp_path, SMALL_PILE, positions=2, quiet=True)
    assert json.dumps(again["dem"]) == json.dumps(r["dem"])


def test_binned_profile_integrates_to_the_force():
    """pointload.profile on synthetic base forces: bins centred on the load, the whole
    period covered, sum(t dx) = sum(df) / F."""
    from diskpile import pointload

    rng = np.random.default_rng(7)
    width = 1.0
    dx = rng.uniform(-0.5, 0.5, 200)
    df = rng.normal(1.0, 0.3, 200)
    x, t, w = pointload.profile(dx, df, 50.0, width, 0.07)
    assert x[np.argmin(np.abs(x))] == pytest.approx(0.0, abs=1e-12)
    assert w.sum() == pytest.approx(width, rel=1e-12) and np.all(w > 0)
    assert np.sum(t * w) == pytest.approx(df.sum() / 50.0, rel=1e-12)


@pytest.mark.parametrize("kind", ["hex", "square"])
def test_lattice_dem_network_and_voigt_agree(kind, tmp_path):
    """The ordered controls: on a lattice of equal disks (10 x 12, in-row compression
    2e-4) every disk is a centre of symmetry of its contacts, so the affine field with the
    mean rotation balances every disk and mean strain is exact in the bulk: DEM = frozen
    network = Voigt (the lattice's closed form: hexagonal, isotropic with lambda =
    sqrt(3) (kn - kt) / 4, mu = sqrt(3) (kn + kt) / 4; square, C11 = C22 = kn, C12 = C21 =
    0, C66 = kt / 2, per unit area). Tolerances (docs/anisotropy.md): DEM against network,
    the strains' non-linearity and the prestress stiffness the network omits, O(1e-4 ..
    1e-3): 1 %; network against Voigt for C11, C22, C12, C21, the rows nearest base and top
    being out of the interior: 1 %; for C66, the couple a depth gradient of the shear
    stress puts on each disk, O(d / h) (hexagonal: 3.6 % at 12 rows, 1.6 % at 24; square:
    0.6 %): 6 %. The disordered pile breaks all three."""
    from test_lattice import lattice_cfg

    from diskpile import lattice
    from diskpile.protocol import Experiment

    cfg = lattice_cfg(kind, 12)
    run = Experiment(cfg, tmp_path / kind, quiet=True).run()
    r = anisotropy.pile(run.path, tmp_path / kind / "elastic", SMALL_PILE, quiet=True)
    assert r["elastic_response"]
    law, unit = cfg.contact_law(), cfg.units.stress2d
    kn, kt = law.kn / unit, law.kt / unit
    if kind == "hex":
        iso = lattice.hex_voigt(kn, kt)
        voigt = {"C11": iso.M, "C22": iso.M, "C12": iso.lam, "C21": iso.lam, "C66": iso.G}
    else:
        voigt = {"C11": kn, "C22": kn, "C12": 0.0, "C21": 0.0, "C66": 0.5 * kt}
    for k in tensor.COMPONENTS:
        scale = abs(voigt[k]) or voigt["C11"]      # the square lattice's C12 = C21 = 0
        tol = (6e-2 if k == "C66" else 1e-2) * scale
        assert abs(r["frozen_network"][k] - voigt[k]) < tol, k
        assert abs(r["voigt"][k] - voigt[k]) < 1e-2 * scale, k
        assert abs(r["dem"][k] - r["frozen_network"][k]) < 1e-2 * scale, k
    assert r["dem"]["ratio_C11_to_C22"] == pytest.approx(1.0, abs=1e-2)
    if kind == "hex":
        assert r["dem"]["betti_ratio"] == pytest.approx(1.0, abs=1e-2)
    else:       # cubic: shear is kt / kn of the isotropic value, and no Poisson coupling
        assert r["dem"]["ratio_C66_to_isotropic"] == pytest.approx(kt / kn, rel=2e-2)
