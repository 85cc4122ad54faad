"""The protocol's loop seen by observers: the order of their calls, the typed progress
record they read, and the checkpoints as one of them."""

from __future__ import annotations

import dataclasses

import pytest

from diskpile import config
from diskpile.protocol import Checkpoints, Experiment, Observer, Progress
from diskpile.runfile import load_run
from diskpile.stages import PROTOCOL, STAGES


class Recorder(Observer):
    """Every call, with the stage the progress record names at that moment."""

    def __init__(self):
        self.calls = []

    def begin(self, exp, stage):
        self.calls.append(("begin", stage, exp.progress.stage))

    def check(self, exp, stage, d):
        self.calls.append(("check", stage, exp.progress.stage, d.step))

    def end(self, exp, stage):
        self.calls.append(("end", stage, exp.progress.stage))

    def close(self):
        self.calls.append(("close",))


@pytest.fixture(scope="module")
def observed(small_cfg, tmp_path_factory):
    rec = Recorder()
    exp = Experiment(small_cfg, tmp_path_factory.mktemp("observed"), quiet=True)
    run = exp.attach(rec).run()
    return rec, exp, run


def test_observers_see_every_stage_in_order(observed, small_cfg):
    rec, exp, run = observed
    assert run.status == "complete"
    begins = [c[1] for c in rec.calls if c[0] == "begin"]
    ends = [c[1] for c in rec.calls if c[0] == "end"]
    assert begins == ends == list(STAGES)
    assert rec.calls[-1] == ("close",) and sum(c[0] == "close" for c in rec.calls) == 1
    checks = [c for c in rec.calls if c[0] == "check"]
    steps = [c[3] for c in checks]
    assert steps == sorted(steps) and all(s % small_cfg.relax.check_every == 0 for s in steps)
    # a check of the last stage's final step already sees the protocol ended
    assert checks[-1][2] is None and all(c[2] == c[1] for c in rec.calls if c[0] == "begin")
    for stage in STAGES:      # each stage checked at least once, its checks contiguous
        idx = [k for k, c in enumerate(checks) if c[1] == stage]
        assert idx and idx == list(range(idx[0], idx[-1] + 1))
    assert len(checks) == len(run.diagnostics["step"])


def test_progress_record_round_trips_through_the_run_file(observed):
    _, exp, run = observed
    back = Progress.from_dict(run.progress)
    assert back == exp.progress and back.stage is None
    assert set(back.results) == set(STAGES)
    assert "gx" not in run.progress and "point" not in run.progress   # loads only when set
    assert dataclasses.asdict(back) | {"gx": None, "point": None} == dataclasses.asdict(back)


def test_stage_objects_name_the_stored_states():
    assert [s.stored for s in PROTOCOL] == ["deposited", "before", None, "after"]
    assert [s.unit for s in PROTOCOL] == ["layer", "check", "check", "check"]


def test_checkpoints_are_an_observer(small_cfg, tmp_path):
    """Without its Checkpoints observer a run writes no checkpoint on the way; with one
    due every check, the file holds status "running" after the first check."""
    cfg = config.override(small_cfg, {"output.checkpoint_every": small_cfg.relax.check_every})
    seen = []

    class StopAfterFirstCheck(Observer):
        def check(self, exp, stage, d):
            seen.append(load_run(exp.path).status if exp.path.exists() else None)
            raise KeyboardInterrupt

    exp = Experiment(cfg, tmp_path / "with", quiet=True).attach(StopAfterFirstCheck())
    assert isinstance(exp.observers[0], Checkpoints)
    with pytest.raises(KeyboardInterrupt):
        exp.run()
    assert seen == ["running"]
    bare = Experiment(cfg, tmp_path / "without", quiet=True).attach(StopAfterFirstCheck())
    bare.observers = bare.observers[1:]
    with pytest.raises(KeyboardInterrupt):
        bare.run()
    assert seen == ["running", None]


class SignalAfterCheckpoints(Observer):
    """Sends the process a SIGTERM from inside its first check, after the checkpoint
    observer has run: the signal of a race that once stopped a run without its
    checkpoint."""

    def __init__(self):
        self.sent_at = None

    def check(self, exp, stage, d):
        import os
        import signal

        if self.sent_at is None:
            self.sent_at = d.step
            os.kill(os.getpid(), signal.SIGTERM)


def test_a_signal_during_the_observers_stops_at_the_next_check_with_its_checkpoint(
        small_cfg, tmp_path):
    """A stop signal that arrives while a check's observers run (after Checkpoints) counts
    at the next check: the run stops there, and only after writing that checkpoint."""
    from diskpile.errors import Interrupted

    cfg = dataclasses.replace(small_cfg, output=config.OutputConfig(10**9))
    obs = SignalAfterCheckpoints()
    exp = Experiment(cfg, tmp_path, quiet=True).attach(obs)
    with pytest.raises(Interrupted) as err:
        exp.run()
    run = load_run(exp.path)
    assert run.status == "running" and run.current.step > obs.sent_at
    assert f"at step {run.current.step};" in str(err.value)
