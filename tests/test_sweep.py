"""diskpile sweep: overrides, the grid, resumable points, sweep.csv, sweep-plot, and piles
whose worker dies (local pool and Dask) ending as in an undisturbed sweep."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import SMALL
from diskpile.analysis import Options
from diskpile.cli.main import main
from diskpile.config import ConfigError, load
from diskpile.runfile import load_run
from diskpile.sweep import parse_set, points, run_sweep

OPTS = Options(0.75, 0.75, 0.75)
#: results keys that differ between identical piles (wall-clock times, run-file hashes)
VOLATILE = ("wall_time_s",)


def test_overrides_parse_as_toml_values():
    assert parse_set("contact.mu=0.1,0.8") == ("contact.mu", [0.1, 0.8])
    assert parse_set("particles.n=60") == ("particles.n", [60])
    assert parse_set("contact.damping=eta,restitution") == ("contact.damping",
                                                            ["eta", "restitution"])
    assert parse_set("particles.diameters=[0.0076, 0.008],[0.008, 0.008]") == (
        "particles.diameters", [[0.0076, 0.008], [0.008, 0.008]])
    for bad in ("mu=0.1", "contact.mu", "contact.mu=", "a.b.c=1", "contact.mu=[1"):
        with pytest.raises(ConfigError, match="--set"):
            parse_set(bad)


def test_points_are_the_grid_or_the_zipped_lists():
    cfg = load(SMALL)
    sets = [parse_set("contact.mu=0.1,0.8"), parse_set("contact.kt=1000,2000,3000")]
    grid = points(cfg, sets)
    assert [p.name for p, _ in grid][:2] == ["contact.mu=0.1,contact.kt=1000",
                                             "contact.mu=0.1,contact.kt=2000"]
    assert len(grid) == 6 and grid[5][1].contact.mu == 0.8 and grid[5][1].contact.kt == 3000
    with pytest.raises(ConfigError, match="differ in length"):
        points(cfg, sets, zip_=True)
    zipped = points(cfg, [parse_set("contact.mu=0.1,0.8"), parse_set("contact.kt=1e3,2e3")],
                    zip_=True)
    assert [(c.contact.mu, c.contact.kt) for _, c in zipped] == [(0.1, 1e3), (0.8, 2e3)]


@pytest.mark.parametrize("args, message", [
    (["--set", "contact.mu=abc"], "contact.mu = 'abc'"),
    (["--set", "contact.foo=1"], "unknown key 'contact.foo'"),
    (["--set", "foo.mu=1"], "unknown section [foo]"),
    (["--set", "contact.mu=0.1,-1"], "contact.mu = -1.0: must be >= 0"),
    (["--set", "contact.mu=0.1", "--set", "contact.mu=0.2"], "swept twice"),
    ([], "--set KEY=V1,V2,... is needed"),
    (["--set", "contact.mu=0.1", "--workers", "0"], "--workers must be >= 1"),
])
def test_a_bad_override_is_one_line_and_nothing_runs(tmp_path, capsys, args, message):
    out = tmp_path / "sweep"
    assert main(["sweep", str(SMALL), *args, "--seeds", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def _rows(path) -> list[dict]:
    with open(path) as f:
        return [{k: v for k, v in r.items() if not k.startswith(VOLATILE)}
                for r in csv.DictReader(f)]


def test_a_sweep_writes_its_table_reuses_its_piles_and_plots(tmp_path, capsys):
    """Two points of one pile: sweep.csv has a row per point with mean, sem and n of every
    results key (the ladder's included); a rerun reuses the run files and analyses;
    sweep-plot draws any key against the swept one."""
    out = tmp_path / "sweep"
    args = ["sweep", str(SMALL), "--set", "contact.mu=0.1,0.8", "--seeds", "1", "--out",
            str(out), "--slice-dmax", "0.75", "--quiet"]
    assert main(args) == 0
    rows = _rows(out / "sweep.csv")
    assert [r["contact.mu"] for r in rows] == ["0.1", "0.8"]
    for key in ("contacts_per_disk", "youngs_modulus", "youngs_modulus_voigt",
                "youngs_modulus_particle_fluctuation", "youngs_modulus_pair_fluctuation",
                "youngs_modulus_frozen_network"):
        assert all(r[f"{key}_n"] == "1" and float(r[f"{key}_mean"]) == float(r[f"{key}_mean"])
                   for r in rows), key
    doc = json.loads((out / "sweep.json").read_text())
    for p in doc["points"]:
        pile = json.loads((out / p["folder"] / "seed_3" / "analysis" / "results.json")
                          .read_text())
        assert pile["config"]["contact"]["mu"] == p["overrides"]["contact.mu"]
        assert p["summary"]["youngs_modulus"]["mean"] == pile["youngs_modulus"]
    stamps = {f: f.stat().st_mtime_ns for f in out.glob("*/seed_*/*/results.json")}
    stamps |= {f: f.stat().st_mtime_ns for f in out.glob("*/seed_*/run.h5")}
    assert len(stamps) == 4
    assert main(args) == 0
    assert stamps == {f: f.stat().st_mtime_ns for f in stamps}
    assert _rows(out / "sweep.csv") == rows
    capsys.readouterr()
    assert main(["sweep-plot", str(out), "--x", "contact.mu", "--y",
                 "youngs_modulus_voigt,youngs_modulus_particle_fluctuation"]) == 0
    png = out / "figures" / "sweep_youngs_modulus_voigt+youngs_modulus_particle_fluctuation" \
        "_vs_contact.mu.png"
    assert png.stat().st_size > 10_000
    assert main(["sweep-plot", str(out), "--x", "contact.kt", "--y", "youngs_modulus"]) == 2
    assert "not a swept key" in capsys.readouterr().err
    assert main(["sweep-plot", str(out), "--x", "contact.mu", "--y", "nonsense"]) == 2
    assert main(["sweep-plot", str(tmp_path), "--x", "contact.mu", "--y", "nonsense"]) == 2


# -- dying workers -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def slow_pile(tmp_path_factory):
    """A 160-disk pile (~5 s a run, checkpoints every 20000 steps) and the undisturbed
    sweep of two of its seeds in this process."""
    folder = tmp_path_factory.mktemp("slow")
    toml = folder / "slow.toml"
    toml.write_text(SMALL.read_text().replace("n = 60", "n = 160"))
    run_sweep(load(toml), folder / "ref", [parse_set("contact.mu=0.4")], [3, 4], options=OPTS)
    return toml, _rows(folder / "ref" / "sweep.csv")


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        for c in (task / "children").read_text().split():
            out += [int(c), *_children(int(c))]
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _when_a_pile_is_under_way(out: Path, timeout: float = 60.0) -> Path:
    """Wait until a pile's run file exists and is still running; its path."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        for f in out.glob("*/seed_*/run.h5"):
            try:
                if load_run(f).status == "running":
                    return f
            except Exception:      # being written: look again
                pass
        time.sleep(0.05)
    raise AssertionError("no pile got under way")


def test_a_killed_local_worker_is_retried_and_the_results_are_undisturbed(slow_pile, tmp_path):
    toml, want = slow_pile
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "diskpile.cli.main", "sweep", str(toml),
                             "--set", "contact.mu=0.4", "--seeds", "2", "--workers", "2",
                             "--out", str(out), "--slice-dmax", "0.75", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _when_a_pile_is_under_way(out)
        workers = [p for p in _children(proc.pid) if "spawn_main" in _cmdline(p)]
        assert workers, "no worker process found"
        os.kill(workers[0], signal.SIGKILL)
        stdout, stderr = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 0, stderr
    assert _rows(out / "sweep.csv") == want


def test_a_dask_cluster_runs_the_sweep_and_reschedules_a_killed_worker(slow_pile, tmp_path):
    """The Dask path on a local cluster started here; one worker process is killed while
    its pile runs: the scheduler reschedules the pile, which resumes from its checkpoint."""
    distributed = pytest.importorskip("distributed")
    toml, want = slow_pile
    out = tmp_path / "sweep"
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        result: dict = {}

        def sweep():
            try:
                result["doc"] = run_sweep(load(toml), out, [parse_set("contact.mu=0.4")],
                                          [3, 4], scheduler=cluster.scheduler_address,
                                          options=OPTS)
            except BaseException as e:       # handed to the test's thread
                result["error"] = e

        th = threading.Thread(target=sweep)
        th.start()
        _when_a_pile_is_under_way(out)
        busy = [w for w, tasks in client.processing().items() if tasks]
        os.kill(pids[busy[0]], signal.SIGKILL)
        th.join(timeout=300)
    assert "error" not in result, result.get("error")
    assert result["doc"]["scheduler"].startswith("tcp://")
    assert _rows(out / "sweep.csv") == want
