"""Reliability under real faults: SIGKILL at seeded moments (deposition, relaxation,
checkpoint writing) with bit-identical resumption; writes that fail for real (a file-size
limit: EFBIG; a small tmpfs: full, then read-only; a read-only folder) with one-line
errors and the last good files kept; every file written through a temporary and a
rename; the same run file with 1 and 2 threads; the physical guards (not at rest with its
residuals, response not elastic) in the files and on the command line."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numba
import numpy as np
import pytest

import diskpile
from diskpile import config
from diskpile.cli.main import main
from diskpile.runfile import load_run, write_run
from diskpile.protocol import STAGES, Experiment
from diskpile.relax import RestCriteria

from conftest import SMALL, assert_same_run, run_cli

#: checkpoints every 10,000 steps (27 in a run of the 60-disk pile), so kills find them
CHECKPOINT_EVERY = 10_000
#: seconds of wall time a child gets, at most, after its last checkpoint before the kill
KILL_WINDOW = 0.08


@pytest.fixture(scope="module")
def often(small_cfg, tmp_path_factory):
    """(config file, uninterrupted run file) of the 60-disk pile checkpointed often."""
    cfg = dataclasses.replace(small_cfg, output=config.OutputConfig(CHECKPOINT_EVERY))
    folder = tmp_path_factory.mktemp("often")
    toml = folder / "often.toml"
    toml.write_text(config.dumps(cfg))
    run = Experiment(config.load(toml), folder / "ref", quiet=True).run()
    assert run.status == "complete"
    return toml, run.path


def _stamp(path: Path):
    try:
        st = path.stat()
        return st.st_ino, st.st_mtime_ns
    except FileNotFoundError:
        return None


def _stage(run_file: Path) -> str | None:
    """The protocol stage of a run file's last write (None: finished)."""
    with h5py.File(run_file, "r") as f:
        return json.loads(f.attrs["progress"])["stage"]


def kill_once(toml, out, target: str, mode: str, delay: float):
    """Start ``diskpile run`` in ``out``, let it write checkpoints until one is at stage
    ``target`` or later, then SIGKILL it: mode "step" ``delay`` s later (stepping, or in
    the next write), mode "write" as soon as its temporary run file appears (inside a
    checkpoint write). Mode "start" kills it ``delay`` s after its start instead
    (imports, reading the checkpoint).

    Returns:
        (killed, the temporary file was still there after the kill); killed is False
        when the run ended first (it must have ended well).
    """
    run_file = out / "run.h5"
    order = (*STAGES, None)
    stamp = _stamp(run_file)
    proc = subprocess.Popen([sys.executable, "-m", "diskpile.cli.main", "run", str(toml),
                             "--out", str(out), "--quiet"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    tmp = out / f".run.h5.tmp{proc.pid}"
    deadline = time.monotonic() + 60
    reached = mode == "start"
    try:
        if mode == "start":
            time.sleep(delay)
        while proc.poll() is None and time.monotonic() < deadline:
            if not reached and _stamp(run_file) != stamp:
                stamp = _stamp(run_file)
                reached = order.index(_stage(run_file)) >= order.index(target)
            if reached and mode == "write" and tmp.exists():
                break
            if reached and mode != "write":
                time.sleep(delay if mode == "step" else 0.0)
                break
            time.sleep(0.0005 if reached else 0.002)
        if proc.poll() is not None:
            err = proc.stderr.read()
            assert proc.returncode == 0, err
            return False, False
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    return True, tmp.exists()


def test_sigkill_at_seeded_moments_then_resume_is_bit_identical(often, tmp_path):
    """Kill ``diskpile run`` 22 times at seeded moments across deposition, relaxation and
    checkpoint writes; after every kill the run file is a complete one (or absent), and
    the resumed run ends bit for bit as the uninterrupted one, no temporary file left."""
    toml, want = often
    rng = np.random.default_rng(2026)
    plan = [("deposit", "start")] * 2 + [("deposit", None)] * 7 + [("relax", None)] * 7 \
        + [("relax_after", None)] * 6
    kills = []   # (mode, stage of the run file after the kill, killed inside a write)
    out = tmp_path / "chain0"
    for target, mode in plan:
        run_file = out / "run.h5"
        if run_file.exists() and load_run(run_file).status == "complete":
            assert_same_run(run_file, want)    # a chain done: go on in a fresh folder
            out = tmp_path / f"chain{len(kills)}"
            run_file = out / "run.h5"
        mode = mode or str(rng.choice(["step", "write"], p=[0.6, 0.4]))
        delay = rng.uniform(0.0, KILL_WINDOW) if mode == "step" else rng.uniform(0.2, 0.9)
        killed, mid_write = kill_once(toml, out, target, mode, delay)
        if killed:
            stage = "none yet"
            if run_file.exists():
                run = load_run(run_file)    # a complete file: never torn
                assert run.status in ("running", "complete")
                stage = run.progress["stage"]
            kills.append((mode, stage, mid_write))
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    assert not list(out.glob(".run.h5.tmp*"))
    assert_same_run(out / "run.h5", want)
    stages = [s for _, s, _ in kills]
    assert len(kills) >= 18, kills     # a run may end before its seeded moment
    assert stages.count("deposit") >= 3, kills
    assert sum(s in ("relax", "relax_after") for s in stages) >= 6, kills
    assert sum(w for _, _, w in kills) >= 3, kills


def _run_until_signalled(toml, out, signum) -> subprocess.CompletedProcess:
    """Start ``diskpile run``, send ``signum`` once its deposition is under way, wait."""
    proc = subprocess.Popen([sys.executable, "-m", "diskpile.cli.main", "run", str(toml),
                             "--out", str(out)], stderr=subprocess.PIPE)
    seen = b""
    while b"deposit:" not in seen and proc.poll() is None:
        seen += proc.stderr.read1(4096)
    time.sleep(0.2)
    proc.send_signal(signum)
    err = seen + proc.stderr.read()
    proc.wait(timeout=60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, b"", err)


def test_sigterm_and_sigint_checkpoint_then_resume_is_bit_identical(small_cfg, tmp_path):
    """With no regular checkpoint due, SIGTERM and then SIGINT each stop the run at the next
    check after writing its state (exit 143, 130, one line); the resumed run ends bit for
    bit as an uninterrupted one."""
    # dt 1e-6 s: ~1.3 s of deposition, so both signals land in a running protocol
    cfg = dataclasses.replace(small_cfg, output=config.OutputConfig(10**9),
                              integration=dataclasses.replace(small_cfg.integration, dt=1e-6))
    toml = tmp_path / "never.toml"
    toml.write_text(config.dumps(cfg))
    want = Experiment(config.load(toml), tmp_path / "ref", quiet=True).run().path
    out = tmp_path / "out"
    steps = []
    for signum, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        done = _run_until_signalled(toml, out, signum)
        assert done.returncode == code, done.stderr[-500:]
        line = done.stderr.decode().strip().splitlines()[-1]
        assert line.startswith(f"diskpile: stopped by {signal.Signals(signum).name} at step")
        run = load_run(out / "run.h5")
        assert run.status == "running" and f"at step {run.current.step};" in line
        steps.append(run.current.step)
    assert 0 < steps[0] < steps[1]
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    assert_same_run(out / "run.h5", want)


#: every direct write in the package: the atomic helpers themselves, the figures rendered
#: into a buffer (written by runfile.atomic_write_bytes) and the run folder's lock (no content)
DIRECT_WRITES = re.compile(r"\.write_text\(|\.write_bytes\(|savefig\(|to_csv\(|np\.save|"
                           r"\b(open|h5py\.File)\([^)]*[\"'](?:[wax]|rb?\+)[b+]*[\"']")
ALLOWED_WRITES = {("runfile.py", "open(tmp, "), ("runfile.py", "backing_store=False"),
                  ("report/figures.py", "fig.savefig(buf, "),
                  ("runctl.py", "self.fh = open(self.path, ")}


def test_every_file_is_written_through_a_temporary_and_a_rename():
    package = Path(diskpile.__file__).parent
    found = set()
    for src in sorted(package.rglob("*.py")):
        rel = src.relative_to(package).as_posix()
        for line in src.read_text().splitlines():
            if DIRECT_WRITES.search(line):
                match = [a for f, a in ALLOWED_WRITES if f == rel and a in line]
                assert match, f"{rel}: a direct write: {line.strip()}"
                found.add((rel, match[0]))
    assert found == ALLOWED_WRITES


def limited_cli(max_bytes: int, *args):
    """``diskpile ARGS`` in a fresh interpreter whose files cannot grow past ``max_bytes``
    (RLIMIT_FSIZE, SIGXFSZ ignored: a write past the limit fails with EFBIG, as on a full
    disk)."""
    code = ("import resource, runpy, signal, sys; "
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN); "
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({max_bytes}, {max_bytes})); "
            "runpy.run_module('diskpile.cli.main', run_name='__main__')")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, check=False)


def test_write_failure_stops_the_run_and_keeps_the_last_checkpoint(often, tmp_path):
    toml, want = often
    out = tmp_path / "full"
    size = os.path.getsize(want)
    result = limited_cli(size // 2, "run", str(toml), "--out", str(out), "--quiet")
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"diskpile: error: {out / 'run.h5'}: cannot write: File too large; the previous "
        "file is kept"]
    assert not list(out.glob(".run.h5.tmp*"))
    last = load_run(out / "run.h5")
    assert last.status == "running" and os.path.getsize(out / "run.h5") <= size // 2
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    assert_same_run(out / "run.h5", want)


@pytest.fixture
def tmpfs(tmp_path):
    """A mount point for small tmpfs file systems; ``mount(options)`` (re)mounts it.
    Skips where mounting is not allowed."""
    point = tmp_path / "fs"
    point.mkdir()
    mounted = []

    def mount(options: str):
        cmd = ["mount", "-o", f"remount,{options}", str(point)] if mounted else \
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs: {done.stderr.strip() or done.returncode}")
        mounted.append(options)

    yield point, mount
    if mounted:
        subprocess.run(["umount", str(point)], check=True)


def test_full_then_read_only_disk_keep_the_checkpoint(often, tmpfs):
    """A real small file system: full (ENOSPC), then read-only (EROFS), then with room
    again the run resumes from its last checkpoint to the uninterrupted result."""
    toml, want = often
    point, mount = tmpfs
    mount("size=128k")
    out = point / "run"
    result = run_cli("run", str(toml), "--out", str(out), "--quiet")
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"diskpile: error: {out / 'run.h5'}: cannot write: No space left on device; the "
        "previous file is kept"]
    assert load_run(out / "run.h5").status == "running"
    mount("ro")
    result = run_cli("run", str(toml), "--out", str(out), "--quiet")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert len(result.stderr.splitlines()) == 1 and "Read-only file system" in result.stderr
    mount("rw,size=1m")
    assert main(["run", str(toml), "--out", str(out), "--quiet"]) == 0
    assert_same_run(out / "run.h5", want)


def test_analysis_write_failure_keeps_the_previous_files(reference, tmp_path):
    old = {name: f"previous {name}\n" for name in ("analysis.json", "slices.csv")}
    for name, text in old.items():
        (tmp_path / name).write_text(text)
    result = limited_cli(2000, "analyse", str(reference.path), "--out", str(tmp_path),
                         "--slice-dmax", "0.75")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.splitlines() == [
        f"diskpile: error: {tmp_path / 'analysis.json'}: cannot write: File too large; the "
        "previous file is kept"]
    assert {name: (tmp_path / name).read_text() for name in old} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(old)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_is_refused_in_one_line(small_cfg, tmp_path, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        assert main(["run", str(SMALL), "--out", str(out), "--quiet"]) == 2
    finally:
        out.chmod(0o755)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "Permission denied" in err[0] and str(out) in err[0]


# -- determinism across thread counts --------------------------------------------------------

@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                    reason="numba has one thread here, so threads = 2 runs the serial loop")
def test_two_threads_write_the_same_run_file_as_one(reference, small_cfg, tmp_path):
    """The whole protocol from the same config and seed with 2 threads (the threaded loop
    engages for any threads > 1: two disk chunks, even on 60 disks) writes the file the
    serial reference run wrote, bit for bit but for the thread setting and wall times."""
    cfg = dataclasses.replace(small_cfg, integration=dataclasses.replace(
        small_cfg.integration, threads=2))
    run = Experiment(cfg, tmp_path / "2", quiet=True).run()
    assert config.loads(run.config).integration.threads == 2
    assert config.loads(load_run(reference.path).config).integration.threads == 1
    assert_same_run(run.path, reference.path, skip=("config",))


# -- physical guards on the files and the command line ---------------------------------------

def _source(reference, cfg, path, stages):
    """A run file holding ``stages`` of the reference run under the configuration ``cfg``."""
    return write_run(path, status="complete", config=config.dumps(cfg), seed=cfg.seed,
                     progress={}, diagnostics={},
                     stages={k: (reference.stages[k].state, reference.stages[k].attrs)
                             for k in stages})


def test_not_at_rest_exits_1_with_the_residuals(reference, small_cfg, tmp_path, capsys):
    rule = dataclasses.replace(small_cfg.relax, max_time=0.003, unbalanced=1e-9)
    tight = dataclasses.replace(small_cfg, relax=rule)
    src = _source(reference, tight, tmp_path / "src.h5", ["deposited"])
    assert main(["relax", str(src), "--out", str(tmp_path / "r"), "--quiet"]) == 1
    out = capsys.readouterr().out
    run = load_run(tmp_path / "r" / "run.h5")
    res = run.stages["before"].attrs
    assert run.status == "not_at_rest" and res["status"] == "not_at_rest"
    assert res["sim_time"] > rule.max_time
    crit = RestCriteria(**{f.name: res[f.name] for f in dataclasses.fields(RestCriteria)})
    assert not crit.satisfied(rule) and res["unbalanced"] > rule.unbalanced
    assert (f"relax       not_at_rest sim {res['sim_time']:.4f} s" in out
            and f"unbalanced {res['unbalanced']:.2e}, max speed {res['max_speed']:.2e}" in out)
    relax_rows = run.diagnostics["stage"] == 1    # the history up to the end, kept
    assert relax_rows.sum() >= 2
    assert run.diagnostics["step"][relax_rows][-1] == run.stages["before"].state.step


def test_a_large_gravity_change_is_flagged_not_elastic(reference, small_cfg, tmp_path,
                                                       capsys):
    """Gravity down to 30 % opens contacts: analysis.json and the command line say the
    response is not elastic (the paper's 10 % stays elastic: test_analysis)."""
    big = dataclasses.replace(small_cfg, perturb=dataclasses.replace(small_cfg.perturb,
                                                                     factor=0.3))
    src = _source(reference, big, tmp_path / "src.h5", ["deposited", "before"])
    out = tmp_path / "p"
    assert main(["perturb", str(src), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["analyse", str(out / "run.h5"), "--slice-dmax", "0.75"]) == 0
    printed = capsys.readouterr().out
    data = json.loads((out / "analysis.json").read_text())
    changed = data["opened"] + data["closed"] + data["sliding_after"]
    assert changed > 0.02 * data["contacts_before"] and data["elastic_response"] is False
    assert data["warnings"][0] == (
        f"response not elastic: {data['opened']} contacts opened, {data['closed']} closed, "
        f"{data['sliding_after']} slid (of {data['contacts_before']}); the elastic "
        "constants are fitted to a partly plastic response")
    # a 70 % reduction can also drive a mechanism of a frozen network: said, one line each
    assert all(w.endswith("its predictions are NaN") for w in data["warnings"][1:])
    assert f"warning: {data['warnings'][0]}" in printed.splitlines()
