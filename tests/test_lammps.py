"""The LAMMPS backend: the protocol on LAMMPS, read back by the same analysis, and
cross-validated against the native engine on the 60-disk pile (docs/lammps.md)."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import SMALL

from diskpile.analysis import Options, analyse
from diskpile.cli.main import main
from diskpile.io import contact_list, load_run
from diskpile.lammps import LammpsError, LammpsExperiment, command_line
from diskpile.protocol import Experiment

try:
    command_line()
except LammpsError as exc:  # pragma: no cover - `make test` installs LAMMPS
    pytest.skip(f"LAMMPS is not installed ({exc})", allow_module_level=True)

#: the 60-disk pile is 5 diameters tall: half-width slices and margins
SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)
AFTER_DEPOSIT = ("relax", "perturb", "relax_after")
#: measured agreement is ~5e-5 (docs/lammps.md); the bounds leave a factor 20
FORCE_TOL = 1e-3
MODULUS_TOL = 1e-3


@pytest.fixture(scope="module")
def engines(reference, small_cfg, tmp_path_factory):
    """The native pile at rest, springs dropped (LAMMPS cannot load them), relaxed, its
    gravity reduced and relaxed again on both engines."""
    start = reference.stages["before"].state.replace(neighbors=None, contacts=None)
    out = tmp_path_factory.mktemp("xv")
    native = Experiment(small_cfg, out / "native", AFTER_DEPOSIT, start=start,
                        quiet=True).run().run
    lammps = LammpsExperiment(small_cfg, out / "lammps", AFTER_DEPOSIT, start=start,
                              quiet=True).run().run
    return native, lammps


def _forces(state):
    c = contact_list(state)
    return {(int(i), int(j)): (fn, ft) for i, j, fn, ft in zip(c["i"], c["j"], c["fn"],
                                                                c["ft"])}


@pytest.mark.parametrize("stage", ["before", "after"])
def test_static_contact_forces_agree(engines, stage):
    native, lammps = (r.stages[stage].state for r in engines)
    a, b = _forces(native), _forces(lammps)
    assert set(a) == set(b)
    fa, fb = (np.array([f[k] for k in sorted(a)]) for f in (a, b))
    scale = fa[:, 0].mean()
    assert np.abs(fa - fb).max() < FORCE_TOL * scale
    g = engines[0].stages[stage].attrs["gravity"]
    weight = native.mass.sum() * g
    assert abs(lammps.contacts.fn_base.sum() - native.contacts.fn_base.sum()) < 1e-5 * weight
    assert np.abs(lammps.unwrapped - native.unwrapped).max() < 1e-4 * native.radius.min()


def test_increments_agree(engines):
    (rn, rows_n), (rl, rows_l) = (analyse(r, SMALL_PILE) for r in engines)
    for key in ("poisson_ratio", "C22", "C12", "youngs_modulus", "slope_dsigma11",
                "slope_dsigma22", "slope_dE22", "strain_fluctuation"):
        assert rl[key] == pytest.approx(rn[key], rel=MODULUS_TOL), key
    prof_n = np.array([[r["dsigma22"], r["dE22"]] for r in rows_n], float)
    prof_l = np.array([[r["dsigma22"], r["dE22"]] for r in rows_l], float)
    assert np.allclose(prof_l, prof_n, rtol=MODULUS_TOL, atol=MODULUS_TOL
                       * np.nanmax(np.abs(prof_n), axis=0), equal_nan=True)


def test_stage_lengths_and_rest_agree(engines):
    native, lammps = engines
    for stage in AFTER_DEPOSIT:
        a, b = native.progress["results"][stage], lammps.progress["results"][stage]
        assert (a["status"], a["steps"]) == (b["status"], b["steps"])
    assert lammps.stages["after"].attrs["rattlers"] == native.stages["after"].attrs["rattlers"]


def test_whole_protocol_on_lammps(small_cfg, tmp_path):
    """deposit -> relax -> perturb -> relax_after from the config, stored as the native
    engine stores it, analysed by the unchanged command line."""
    out = tmp_path / "run"
    cfg_file = str(SMALL)
    assert main(["run", cfg_file, "--out", str(out), "--backend", "lammps",
                 "--quiet"]) == 0
    run = load_run(out / "run.h5")
    assert run.status == "complete" and list(run.stages) == ["deposited", "before", "after"]
    assert run.progress["backend"] == "lammps"
    for name, stage in run.stages.items():
        assert stage.state.n == small_cfg.particles.n
        assert stage.attrs["gravity"] == pytest.approx(
            small_cfg.gravity.g * (small_cfg.perturb.factor if name == "after" else 1.0))
    before = run.stages["before"].state
    assert run.stages["before"].attrs["unbalanced"] < small_cfg.relax.unbalanced
    weight = before.mass.sum() * small_cfg.gravity.g
    assert before.contacts.fn_base.sum() == pytest.approx(weight, rel=1e-3)
    assert np.array_equal(np.sort(before.radius), np.sort(run.stages["deposited"].state.radius))
    assert (out / "lammps" / "in.diskpile").is_file()
    assert main(["analyse", str(out / "run.h5"), "--slice-dmax", "0.75"]) == 0
    assert (out / "analysis.json").is_file()
    # a second call reuses the finished run
    assert main(["run", cfg_file, "--out", str(out), "--backend", "lammps",
                 "--quiet"]) == 0


def test_lammps_failure_names_folder_and_log(small_cfg, reference, tmp_path, capsys):
    start = reference.stages["before"].state
    bad = f"{' '.join(command_line())} -echo nonsense"
    with pytest.raises(LammpsError, match=r"LAMMPS failed in .*lammps \(exit status"):
        LammpsExperiment(small_cfg, tmp_path, ("relax",), start=start, command=bad,
                         quiet=True).run()
    with pytest.raises(LammpsError, match=r'pip install "diskpile\[lammps\]"'):
        LammpsExperiment(small_cfg, tmp_path, command="no-such-lmp-launcher").run()
    assert main(["run", str(SMALL), "--out", str(tmp_path / "x"), "--backend",
                 "lammps", "--lammps-command", "no-such-lmp-launcher"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "diskpile[lammps]" in err[0]
    with pytest.raises(ValueError, match="ranks"):
        command_line(0, None)
    assert command_line(3, f"{sys.executable} -x {{np}}")[-1] == "3"
