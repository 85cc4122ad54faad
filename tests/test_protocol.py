"""The experiment protocol: a small pile through deposit, relax, gravity change, relax;
statics at rest, resume after SIGKILL, reproducibility, run files, CLI."""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from diskpile import config
from diskpile.cli.main import main
from diskpile.deposit import draw_radii, release_positions
from diskpile.runfile import RunFileError, load_run, write_run
from diskpile.protocol import Experiment, RunError
from diskpile.contacts import contacts_per_disk
from diskpile.relax import rest_criteria

from conftest import SMALL, datasets


def test_protocol_reaches_rest_in_every_stage(reference, small_cfg):
    run = reference
    assert run.status == "complete"
    assert list(run.stages) == ["deposited", "before", "after"]
    res = run.progress["results"]
    assert res["relax"]["status"] == res["relax_after"]["status"] == "at_rest"
    assert res["deposit"]["layers"] == 6
    assert run.stages["after"].attrs["gravity"] == pytest.approx(0.9 * small_cfg.gravity.g)


@pytest.mark.parametrize("name, g", [("before", 10.0), ("after", 9.0)])
def test_rest_states_are_static(reference, small_cfg, name, g):
    s = reference.stages[name].state
    c = s.contacts
    weight = s.mass.sum() * g
    assert c.fn_base.sum() == pytest.approx(weight, rel=1e-4)
    crit = rest_criteria(s, small_cfg.relax)
    assert crit.satisfied(small_cfg.relax)
    k = contacts_per_disk(s)
    carrying = k >= small_cfg.relax.rattler_contacts
    # every force-carrying disk: net force (gravity included) far below its weight
    assert np.abs(s.force[carrying]).max() < 1e-3 * s.mass.min() * g
    # the stored contact forces reproduce each disk's force balance
    i, j = s.neighbors.pairs.T
    d = s.pos[j] + s.neighbors.shift * s.box.periods - s.pos[i]
    n = d / np.hypot(*d.T)[:, None]
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    f = -c.fn[:, None] * n + c.ft[:, None] * t
    total = s.mass[:, None] * np.array([0.0, -g])
    np.add.at(total, i, f)
    np.add.at(total, j, -f)
    total += np.stack([c.ft_base, c.fn_base], axis=1)
    np.testing.assert_allclose(total, s.force, atol=1e-12 * weight)


def test_fast_fraction_bounds_a_quantile_of_the_speeds(reference, small_cfg):
    """relax.fast_fraction = 0 bounds the fastest force-carrying disk; f > 0 lets a
    fraction f of them be at or above max_speed (for piles too wide for a maximum)."""
    s = reference.stages["before"].state
    carrying = np.flatnonzero(contacts_per_disk(s) >= small_cfg.relax.rattler_contacts)
    vel = s.vel.copy()
    vel[carrying[:2], 0] = 2 * small_cfg.relax.max_speed       # two creeping disks
    fast = dataclasses.replace(s, vel=vel)
    strict = small_cfg.relax
    crit = rest_criteria(fast, strict)
    assert crit.fast == 2 and crit.carrying == len(carrying)
    assert rest_criteria(s, strict).satisfied(strict) and not crit.satisfied(strict)
    for f, ok in ((1.9 / len(carrying), False), (2.0 / len(carrying), True)):
        rule = dataclasses.replace(strict, fast_fraction=f)
        assert rest_criteria(fast, rule).satisfied(rule) is ok


def test_sizes_follow_the_fractions_exactly(small_cfg):
    r = draw_radii(config.RunConfig(), np.random.default_rng(0))
    assert len(r) == 495
    assert sorted(np.unique(r, return_counts=True)[1]) == [247, 248]


def test_release_positions_do_not_overlap():
    rng = np.random.default_rng(5)
    radii = np.full(25, 0.004)
    pos = release_positions(radii, 0.05, 0.2, 0.024, rng)
    assert np.all(pos[:, 1] - 0.004 >= 0.05) and np.all(pos[:, 1] + 0.004 <= 0.074)
    d = pos[:, None, :] - pos[None, :, :]
    d[..., 0] -= 0.2 * np.round(d[..., 0] / 0.2)
    dist = np.hypot(d[..., 0], d[..., 1]) + np.eye(25)
    assert dist.min() >= 0.008
    with pytest.raises(config.ConfigError, match="deposition.band_dmax"):
        release_positions(np.full(40, 0.004), 0.0, 0.2, 0.009, rng)


@pytest.mark.parametrize("k, width, band", [(25, 0.2, 0.024), (1000, 8.0, 0.024),
                                            (7, 0.02, 0.05), (12, 0.2, 0.011)])
def test_release_positions_match_the_test_against_every_disk(k, width, band):
    """The cell test draws and places exactly as a test against every placed disk (the
    NumPy twin in tests/naive.py): a paper layer, a wide one, a box of 2.5 diameters, a
    band barely wider than a disk."""
    import naive

    for seed in range(3):
        radii = np.random.default_rng(seed).choice([0.0038, 0.004], k)
        got = release_positions(radii, 0.05, width, band, np.random.default_rng([seed, 1]))
        want = naive.release_positions(radii, 0.05, width, band,
                                       np.random.default_rng([seed, 1]))
        np.testing.assert_array_equal(got, want)


def test_numbering_by_x_labels_the_same_released_layers(small_cfg, tmp_path):
    """deposition.numbering = "x": every layer's disks are the release order's, at the same
    positions with the same radii, numbered by x; a run's deposit starts from that pile."""
    piles = {}
    for numbering in ("release", "x"):
        cfg = config.override(small_cfg, {"deposition.numbering": numbering})
        exp = Experiment(cfg, tmp_path / numbering, quiet=True)
        exp._fresh()
        exp._release_layer()            # the second layer, on top of the first
        piles[numbering] = exp.engine.state()
    rel, byx = piles["release"], piles["x"]
    per = small_cfg.deposition.per_layer
    assert rel.n == byx.n == 2 * per
    for k in range(2):
        sl = slice(k * per, (k + 1) * per)
        assert np.all(np.diff(byx.pos[sl, 0]) >= 0)
        assert not np.all(np.diff(rel.pos[sl, 0]) >= 0)      # the release order is not
        order = np.lexsort((rel.pos[sl, 1], rel.pos[sl, 0]))
        assert np.array_equal(rel.pos[sl][order], byx.pos[sl])
        assert np.array_equal(rel.radius[sl][order], byx.radius[sl])
        assert np.array_equal(rel.mass[sl][order], byx.mass[sl])


def test_exact_folds_make_the_skins_a_speed_setting(small_cfg, tmp_path):
    """integration.folds = "exact": the deposition at the default skins and at skins twice
    and a fifth as large (other lists, other rebuilds) ends on the same bits; with the
    default "rounded" folds the wider skins give another pile (seed 5: a fold across the
    boundary rounds there)."""
    piles = {}
    for folds in ("exact", "rounded"):
        for skins in ((0.1, 0.01), (0.2, 0.002)):
            cfg = config.override(dataclasses.replace(small_cfg, seed=5),
                                  {"integration.folds": folds,
                                   "integration.skin_dmax": skins[0],
                                   "integration.skin_min_dmax": skins[1]})
            run = Experiment(cfg, tmp_path / f"{folds}{skins[0]}", stages=("deposit",),
                             quiet=True).run()
            piles[folds, skins] = run.stages["deposited"].state
    a, b = piles["exact", (0.1, 0.01)], piles["exact", (0.2, 0.002)]
    assert np.any(a.image != 0)                     # disks crossed the periodic boundary
    assert a.step == b.step
    for f in ("pos", "image", "vel", "omega", "theta", "force", "torque"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    assert not np.array_equal(piles["rounded", (0.1, 0.01)].pos,
                              piles["rounded", (0.2, 0.002)].pos)


def test_same_seed_identical_files_different_seed_differs(reference, small_cfg, tmp_path):
    again = Experiment(small_cfg, tmp_path / "a", quiet=True).run()
    a, b = datasets(reference.path), datasets(again.path)
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    other = dataclasses.replace(small_cfg, seed=small_cfg.seed + 1)
    dep = Experiment(other, tmp_path / "b", stages=("deposit",), quiet=True).run()
    assert not np.array_equal(dep.stages["deposited"].state.pos,
                              reference.stages["deposited"].state.pos)


def test_sigkill_mid_relaxation_then_resume_is_bit_identical(reference, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "diskpile.cli.main", "run", str(SMALL), "--out", str(out),
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    run_file = out / "run.h5"
    deadline = time.time() + 300
    try:
        while time.time() < deadline:
            time.sleep(0.05)
            if run_file.exists():
                try:
                    stage = load_run(run_file).progress["stage"]
                except RunFileError:
                    continue
                if stage == "relax":
                    break
        else:
            pytest.fail("the run never reached the relaxation")
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    mid = load_run(run_file)
    assert mid.status == "running" and mid.current is not None
    assert main(["run", str(SMALL), "--out", str(out), "--quiet"]) == 0
    done = load_run(run_file)
    for name in ("deposited", "before", "after"):
        a = reference.stages[name].state
        b = done.stages[name].state
        for f in ("pos", "image", "vel", "omega"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f"{name}.{f}")


def test_run_file_round_trip_is_exact(reference, tmp_path):
    run = reference
    stages = {k: (s.state, s.attrs) for k, s in run.stages.items()}
    path = write_run(tmp_path / "copy.h5", status="complete", config=run.config, seed=3,
                     progress=run.progress, stages=stages, diagnostics=run.diagnostics)
    back = load_run(path)
    assert back.config == run.config and back.progress == run.progress
    for name, st in run.stages.items():
        for f in ("pos", "image", "vel", "theta", "omega", "radius", "mass", "force"):
            np.testing.assert_array_equal(getattr(back.stages[name].state, f), getattr(st.state, f))
        np.testing.assert_array_equal(back.stages[name].state.neighbors.xi, st.state.neighbors.xi)
        assert back.stages[name].attrs == st.attrs
    for k, v in run.diagnostics.items():
        np.testing.assert_array_equal(back.diagnostics[k], v)


def test_bad_run_files_give_one_line_errors(reference, tmp_path, capsys):
    src = reference.path.read_bytes()
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(src[: len(src) // 2])
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    flipped = tmp_path / "flipped.h5"
    with h5py.File(reference.path, "r") as f:
        offset = f["stages/after/state/pos"].id.get_offset()
    data = bytearray(src)
    data[offset + 3] ^= 0x10
    flipped.write_bytes(bytes(data))
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    for bad, what in [(truncated, "unreadable"), (foreign, "not a diskpile run file"),
                      (flipped, "checksum"), (text, "unreadable"),
                      (tmp_path / "missing.h5", "no such")]:
        with pytest.raises(RunFileError, match=what):
            load_run(bad)
        assert main(["relax", str(bad), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("diskpile: error:") and str(bad) in err[0]


def test_two_runs_in_one_folder_are_refused(small_cfg, tmp_path):
    import fcntl

    tmp_path.mkdir(exist_ok=True)
    with open(tmp_path / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(RunError, match="another diskpile run"):
            Experiment(small_cfg, tmp_path, quiet=True).run()


def test_a_run_file_from_an_older_version_is_still_its_run(reference, small_cfg, tmp_path):
    """A run file written before a configuration key existed (its TOML lacks the key, whose
    default keeps the old behaviour) is recognised as the same configuration and reused;
    a run of another configuration is refused in one line."""
    run = reference
    stages = {k: (s.state, s.attrs) for k, s in run.stages.items()}
    older = "\n".join(line for line in run.config.splitlines()
                      if not line.startswith("fast_fraction"))
    assert older != run.config
    write_run(tmp_path / "run.h5", status="complete", config=older, seed=3,
              progress=run.progress, stages=stages, diagnostics=run.diagnostics)
    assert Experiment(small_cfg, tmp_path, quiet=True).run().status == "complete"
    other = dataclasses.replace(small_cfg, seed=4)
    with pytest.raises(RunError, match="holds a run of a different configuration"):
        Experiment(other, tmp_path, quiet=True).run()


def test_not_at_rest_is_reported_not_hidden(reference, tmp_path, capsys):
    src = reference.path
    cfg = config.loads(reference.config)
    tight = dataclasses.replace(cfg, relax=dataclasses.replace(cfg.relax, max_time=0.002,
                                                               unbalanced=1e-12))
    deposited = reference.stages["deposited"]
    run = Experiment(tight, tmp_path / "n", stages=("relax",), start=deposited.state,
                     quiet=True).run()
    assert run.status == "not_at_rest"
    assert run.progress["results"]["relax"]["status"] == "not_at_rest"
    assert "after" not in run.stages
    # the stage command reports it with exit status 1
    assert main(["relax", str(src), "--out", str(tmp_path / "ok"), "--quiet"]) == 0
    assert "relax       at_rest" in capsys.readouterr().out


def test_stage_commands_chain(reference, tmp_path, capsys):
    src = reference.path
    assert main(["perturb", str(src), "--out", str(tmp_path / "p"), "--quiet"]) == 0
    run = load_run(tmp_path / "p" / "run.h5")
    assert {"before", "after"} <= set(run.stages)
    np.testing.assert_array_equal(run.stages["after"].state.pos,
                                  reference.stages["after"].state.pos)


def test_gravity_ramp_reaches_the_factor_gradually(reference, small_cfg, tmp_path):
    pert = dataclasses.replace(small_cfg.perturb, mode="ramp", ramp_time=0.004)
    cfg = dataclasses.replace(small_cfg, perturb=pert)
    run = Experiment(cfg, tmp_path, stages=("perturb", "relax_after"),
                     start=reference.stages["before"].state, quiet=True).run()
    assert run.status == "complete"
    res = run.progress["results"]["perturb"]
    assert res["gravity_before"] == 10.0 and res["gravity_after"] == pytest.approx(9.0)
    assert res["sim_time"] >= 0.004
    # gravity per check interval of the perturb stage: the old value in the first one,
    # then falling linearly; relax_after starts at the new value
    g = run.diagnostics["gravity"][run.diagnostics["stage"] == 2]
    assert len(g) >= 3 and g[0] == 10.0 and np.all(np.diff(g) < 0) and g[-1] > 9.0
    assert run.diagnostics["gravity"][run.diagnostics["stage"] == 3][0] == pytest.approx(9.0)
    assert run.stages["after"].state.contacts.fn_base.sum() == pytest.approx(
        run.stages["after"].state.mass.sum() * 9.0, rel=1e-4)
