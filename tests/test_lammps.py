"""The LAMMPS backend: the protocol on LAMMPS, read back by the same analysis, and
cross-validated against the native engine on the 60-disk pile (docs/lammps.md)."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import SMALL

from diskpile import config
from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.runfile import load_run
from diskpile.lammps import LammpsError, LammpsExperiment, command_line
from diskpile.lammps.deck import Deck
from diskpile.lammps.runner import PROGRESS
from diskpile.lammps.xval import compare, run_both
from diskpile.protocol import Experiment, RunError

try:
    command_line()
except LammpsError as exc:  # pragma: no cover - `make test` installs LAMMPS
    pytest.skip(f"LAMMPS is not installed ({exc})", allow_module_level=True)

#: the 60-disk pile is 5 diameters tall: half-width slices and margins
SMALL_PILE = Options(slice_dmax=0.75, exclude_base_dmax=0.75, exclude_top_dmax=0.75)
#: measured agreement is ~5e-5 (docs/lammps.md); the bounds leave a factor 20
FORCE_TOL = 1e-3
INCREMENT_TOL = 1e-3
AFTER_DEPOSIT = ("relax", "perturb", "relax_after")


@pytest.fixture(scope="module")
def agreement(reference, small_cfg, tmp_path_factory):
    """The native pile at rest, springs dropped, relaxed, gravity-reduced and relaxed again
    on both engines; the agreement figures of :func:`diskpile.lammps.xval.compare`."""
    native, lammps = run_both(small_cfg, reference.stages["before"].state,
                              tmp_path_factory.mktemp("xv"))
    return compare(native, lammps, SMALL_PILE)


@pytest.mark.parametrize("stage", ["before", "after"])
def test_static_contact_forces_agree(agreement, stage):
    a = agreement[stage]
    assert a["same_contacts"] and a["contacts"] > 50
    assert a["max_dfn"] < FORCE_TOL and a["max_dft"] < FORCE_TOL
    assert a["base_reaction"] < 1e-5
    assert a["max_dpos"] < 1e-4
    native_steps, lammps_steps = a["steps"]
    assert abs(native_steps - lammps_steps) <= 0.1 * native_steps   # measured: equal


def test_increments_agree(agreement):
    for key, (native, lammps, rel) in agreement["increments"].items():
        assert rel < INCREMENT_TOL, (key, native, lammps)
    assert max(agreement["profiles"].values()) < INCREMENT_TOL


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


def test_not_at_rest_ends_the_run(small_cfg, reference, tmp_path):
    """A relaxation that runs out of relax.max_time stops the deck there, as natively."""
    cfg = dataclasses.replace(small_cfg, relax=dataclasses.replace(small_cfg.relax,
                                                                   max_time=0.003))
    start = reference.stages["deposited"].state
    run = LammpsExperiment(cfg, tmp_path / "lammps", AFTER_DEPOSIT, start=start,
                           quiet=True).run()
    native = Experiment(cfg, tmp_path / "native", AFTER_DEPOSIT, start=start,
                        quiet=True).run()
    assert run.status == native.status == "not_at_rest"
    assert list(run.stages) == list(native.stages) == ["before"]
    assert run.stages["before"].attrs["status"] == "not_at_rest"
    assert run.progress["results"]["relax"]["steps"] == \
        native.progress["results"]["relax"]["steps"] == 2 * cfg.relax.check_every


@pytest.mark.parametrize("backend", [[], ["--backend", "lammps"]], ids=["native", "lammps"])
def test_progress_shows_what_holds_a_relaxation(backend, tmp_path, capsys):
    """During a relaxation the progress bar shows the speed the rest rule bounds (the
    fastest force-carrying disk), on both engines; the deposition's bar does not."""
    assert main(["run", str(SMALL), "--out", str(tmp_path / "run"), *backend]) == 0
    bars = [seg.strip() for seg in capsys.readouterr().err.split("\r")]
    relax = [b for b in bars if b.startswith(("relax:", "relax_after:")) and "t=" in b]
    assert relax and all(", carrying max " in b and b.endswith(" m/s]") for b in relax)
    assert not any("carrying max" in b for b in bars if b.startswith("deposit:"))


def test_fast_fraction_in_the_deck(small_cfg, reference, tmp_path):
    """relax.fast_fraction > 0 bounds the count of force-carrying disks at or above
    max_speed in the deck, as diskpile.relax does (the discriminating case is tested
    natively in test_protocol): a run from rest reaches rest under it on LAMMPS, and a
    bound no disk meets still holds the relaxation to relax.max_time."""
    start = reference.stages["before"].state
    for max_speed, status in ((small_cfg.relax.max_speed, "at_rest"), (1e-30, "not_at_rest")):
        cfg = dataclasses.replace(small_cfg, relax=dataclasses.replace(
            small_cfg.relax, max_speed=max_speed, max_time=0.3, fast_fraction=0.05))
        run = LammpsExperiment(cfg, tmp_path / status, ("relax",), start=start,
                               quiet=True).run()
        assert run.stages["before"].attrs["status"] == status
        deck = (tmp_path / status / "lammps" / "in.diskpile").read_text()
        assert "c_sums[9]<=0.05*c_sums[1]" in deck and "c_maxs[2]<" not in deck


def _layer_atoms(path):
    """(ids, diameters, x, y) of a layer data file's atoms."""
    lines = path.read_text().splitlines()
    rows = [line.split() for line in lines[lines.index("Atoms # sphere") + 2:] if line]
    a = np.array(rows, dtype=float)
    return a[:, 0].astype(int), a[:, 2], a[:, 4], a[:, 5]


def test_deck_layers_follow_the_numbering(small_cfg, tmp_path):
    """deposition.numbering = "x" on LAMMPS: each layer's data file holds the release
    order's atoms (the same diameters at the same places), their ids in order of x."""
    files = {}
    for numbering in ("release", "x"):
        cfg = config.override(small_cfg, {"deposition.numbering": numbering})
        Deck(cfg, tmp_path / numbering, ("deposit",)).write()
        files[numbering] = sorted((tmp_path / numbering).glob("layer_*.data"))
    assert len(files["x"]) == len(files["release"]) >= 2
    for rel, byx in zip(files["release"], files["x"]):
        (ids0, d0, x0, y0), (ids1, d1, x1, y1) = _layer_atoms(rel), _layer_atoms(byx)
        assert np.array_equal(ids0, ids1) and np.all(np.diff(x1) >= 0)
        order = np.lexsort((y0, x0))
        assert np.array_equal(d0[order], d1) and np.array_equal(x0[order], x1)
        assert np.array_equal(y0[order], y1)


def test_deck_refuses_exact_folds(small_cfg, tmp_path):
    """integration.folds = "exact" is the native engine's: the deck refuses it in one line
    naming the key, before writing anything."""
    from diskpile.lammps.deck import DeckError

    cfg = config.override(small_cfg, {"integration.folds": "exact"})
    with pytest.raises(DeckError, match="integration.folds") as err:
        Deck(cfg, tmp_path / "deck", ("deposit",)).write()
    assert "\n" not in str(err.value) and not (tmp_path / "deck").exists()


def _caught_in_relax_after(tmp_path, out):
    """(the small pile's config with a longer hold, so that a run is caught in
    relax_after; a LAMMPS run of it into ``out`` in a child process, once its first
    relaxation is saved). The child gets the default SIGINT even where the test runs with
    SIGINT ignored (a background job of a non-interactive shell), where Python would raise
    no KeyboardInterrupt and the run would finish (exit 0)."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SMALL.read_text().replace("hold_time = 0.005", "hold_time = 0.3"))
    proc = subprocess.Popen([sys.executable, "-m", "diskpile", "run", str(cfg), "--backend",
                             "lammps", "--quiet", "--out", str(out)],
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    progress = out / "lammps" / PROGRESS
    deadline = time.monotonic() + 300
    while not (progress.exists() and "relax" in json.loads(progress.read_text())["saved"]):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.02)
    return cfg, proc


def test_interrupted_run_resumes_after_the_last_saved_stage(small_cfg, tmp_path):
    """Ctrl-C after the first relaxation was saved: the second call runs only the gravity
    change and the second relaxation, from LAMMPS's restart file (springs and wall
    history included), and ends where an uninterrupted run ends (not bit for bit: a
    restart evaluates its first forces with full-step velocities; measured 3e-15 m)."""
    out, full = tmp_path / "run", tmp_path / "full"
    cfg, proc = _caught_in_relax_after(tmp_path, out)
    args = ["run", str(cfg), "--backend", "lammps", "--quiet", "--out"]
    progress = out / "lammps" / PROGRESS
    proc.send_signal(signal.SIGINT)
    assert proc.wait(60) == 130 and not (out / "run.h5").exists()
    assert main([*args, str(out)]) == 0
    log = (out / "lammps" / "log.lammps").read_text()
    assert "read_restart stage_before.restart" in log    # this execution's log only:
    assert "@ deposit " not in log and "@ relax " not in log and "@ relax_after " in log
    assert not progress.exists()
    assert main([*args, str(full)]) == 0
    resumed, whole = load_run(out / "run.h5"), load_run(full / "run.h5")
    assert resumed.status == whole.status == "complete"
    for name in ("deposited", "before", "after"):
        a, b = resumed.stages[name].state, whole.stages[name].state
        np.testing.assert_allclose(a.pos, b.pos, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.contacts.fn_base, b.contacts.fn_base, rtol=0,
                                   atol=1e-9)
    res, full_res = resumed.progress["results"], whole.progress["results"]
    assert [res[s]["steps"] for s in res] == [full_res[s]["steps"] for s in full_res]
    # a run of another configuration in the folder is refused, the saved one untouched
    other = tmp_path / "other.toml"
    other.write_text(cfg.read_text().replace("seed = 3", "seed = 4"))
    (out / "run.h5").unlink()
    progress.write_text(json.dumps({"config": other.read_text(), "stages": [],
                                    "saved": [], "marks": {}, "diag": {}}))
    assert main(["run", str(cfg), "--backend", "lammps", "--quiet", "--out", str(out)]) == 2
    for bad in ("{not json", "[]", '{"config": 1}'):
        progress.write_text(bad)
        with pytest.raises(RunError, match=r"progress\.json: unreadable"):
            LammpsExperiment(small_cfg, out, quiet=True).run()


def test_sigterm_stops_lammps_and_the_run_resumes(small_cfg, tmp_path):
    """SIGTERM during a LAMMPS run (runctl.stop_on_signals, as the native protocol): the
    runner stops LAMMPS (its whole process group) and exits 143 with the last saved stage
    kept, from which the next call resumes."""
    out = tmp_path / "run"
    cfg, proc = _caught_in_relax_after(tmp_path, out)
    args = ["run", str(cfg), "--backend", "lammps", "--quiet", "--out", str(out)]
    progress = out / "lammps" / PROGRESS
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 143 and not (out / "run.h5").exists()
    log = out / "lammps" / "log.lammps"
    size = log.stat().st_size
    time.sleep(1.0)
    assert log.stat().st_size == size, "LAMMPS kept running after the runner stopped"
    assert "relax" in json.loads(progress.read_text())["saved"]
    assert main(args) == 0 and load_run(out / "run.h5").status == "complete"


@pytest.fixture(scope="module")
def lammps_pile(small_cfg, tmp_path_factory):
    """The 60-disk pile's whole protocol on LAMMPS (its restart file of "before" is where
    the load cases start)."""
    return LammpsExperiment(small_cfg, tmp_path_factory.mktemp("lmp_pile"), quiet=True).run()


def test_load_cases_on_lammps_agree_with_the_native_engine(lammps_pile, tmp_path):
    """The shear and point cases on LAMMPS, from the LAMMPS run's restart (contact history
    included), against the native engine from the stored "before" state (its springs
    rebuilt from the law): the same increments, displacements to 2e-3 of their largest
    (measured: 9e-7 for the shear case, 2e-5 and 2e-4 for two point forces; the ends of
    the relaxations differ by the engines' rest criteria, docs/lammps.md); the lateral
    case, which has no LAMMPS form, runs natively."""
    from diskpile import anisotropy, pointload

    path = lammps_pile.path
    lmp = anisotropy.run_cases(path, tmp_path / "lmp", lammps={"np_": 1, "command": None},
                               quiet=True)
    nat = anisotropy.run_cases(path, tmp_path / "nat", quiet=True)
    assert load_run(lmp["shear"]).progress["backend"] == "lammps"
    assert load_run(lmp["lateral"]).progress.get("backend", "native") == "native"
    before = load_run(path).stages["before"].state

    def du(run_file):
        st = load_run(run_file).stages["after"]
        assert st.attrs["status"] == "at_rest"
        return st.state.unwrapped - before.unwrapped

    d_l, d_n = du(lmp["shear"]), du(nat["shear"])
    assert load_run(lmp["shear"]).stages["after"].attrs["gravity_x"] == pytest.approx(
        load_run(nat["shear"]).stages["after"].attrs["gravity_x"])
    assert np.abs(d_l - d_n).max() < 2e-3 * np.abs(d_n).max()
    r = anisotropy.measure(lmp, SMALL_PILE)
    assert r["cases"]["shear"]["backend"] == "lammps"
    p_l = pointload.run_positions(path, tmp_path / "pl", 1, quiet=True,
                                  lammps={"np_": 1, "command": None})
    p_n = pointload.run_positions(path, tmp_path / "pn", 1, quiet=True)
    a_l, a_n = load_run(p_l[0]).stages["after"].attrs, load_run(p_n[0]).stages["after"].attrs
    assert a_l["point_disk"] == a_n["point_disk"]
    assert a_l["point_force_y"] == pytest.approx(a_n["point_force_y"], rel=1e-12)
    d_l, d_n = du(p_l[0]), du(p_n[0])
    assert np.abs(d_l - d_n).max() < 2e-3 * np.abs(d_n).max()


def test_lammps_cases_need_a_lammps_run(reference, tmp_path, capsys):
    """A native run has no LAMMPS restart: one line, exit 2, nothing run."""
    rc = main(["elastic", str(reference.path), "--out", str(tmp_path / "e"), "--backend",
               "lammps", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--backend lammps needs a run made on LAMMPS" in err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "e" / "shear").exists()
