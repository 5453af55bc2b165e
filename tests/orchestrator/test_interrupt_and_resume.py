"""A run interrupted keeps its work: SIGINT or SIGTERM during igrl train ends in a checkpoint,
status 130 and one line saying where; the same command with --resume ends with the very
parameters and curve of the uninterrupted run.  Also: a checkpoint is not overwritten by a
run that does not resume it, nor resumed by another run; a disk that fills up costs no run."""

from __future__ import annotations

import errno
import json
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from agent_worker.params import PolicyTables, load
from agent_worker.registry import LearnerSpec
from orchestrator import cli
from orchestrator.curriculum import load_curriculum
from orchestrator.inprocess import InProcessRuntime
from orchestrator.launch import Child
from orchestrator.supervision import supervise
from orchestrator.training import RunConfig, train
from orchestrator.zenoh_runtime import ProcessDied
from protocol.seeds import world_seeds
from tests.orchestrator.igrl_process import IGRL, igrl

# A map experiment, then growth to four agents with random placement: an interruption in
# either, and a resume across the growth, must give the uninterrupted run's numbers.
CURRICULUM = """
[[experiment]]
ticks = 6
tries = 40
map = '''
......
.YybB.
......
'''
[[experiment]]
ticks = 20
tries = 40
random = { width = 6, height = 6 }
agents = 4
"""
TOTAL = 6 * 40 + 20 * 40


def command(tmp: Path, out: str, *more) -> list[str]:
    return [str(IGRL), "train", "--curriculum", str(tmp / "c.toml"), "--batch", "2", "--window", "100",
            "--checkpoint-every", "30", "--seed", "11", "--quiet", "--out", str(tmp / out),
            "--curve-out", str(tmp / f"{out}.json"), *more]


def interrupt_once_checkpointed(cmd: list[str], out: Path, signum: int) -> subprocess.CompletedProcess:
    """Start the command, wait for its first (new) checkpoint, then send the signal."""
    stamp = out.stat().st_mtime_ns if out.exists() else None
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    due = time.monotonic() + 60
    while (not out.exists() or out.stat().st_mtime_ns == stamp) and proc.poll() is None:
        assert time.monotonic() < due, "no checkpoint within 60 s"
        time.sleep(0.01)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=60)
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


def assert_interrupted(proc: subprocess.CompletedProcess, out: Path, name: str) -> int:
    assert proc.returncode == 130, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    # A notice when the signal comes (the try is being finished), then the one-line outcome.
    assert len(lines) == 2 and lines[0].startswith(f"{name}: finishing the current try"), lines
    assert lines[1].startswith("igrl train: interrupted at tick ") and f"the checkpoint is in {out}" in lines[1]
    assert lines[1].endswith(f"--resume {out}")
    tick = int(lines[1].split("at tick ")[1].split()[0])
    checkpoint = load(out)
    assert checkpoint.meta["complete"] is False and checkpoint.meta["ticks"] == tick and 0 < tick < TOTAL
    curve = json.loads(Path(f"{out}.json").read_text())
    assert curve["complete"] is False and curve["ticks"] == tick
    return tick


def test_interrupted_twice_then_resumed_equals_the_uninterrupted_run(tmp_path):
    (tmp_path / "c.toml").write_text(CURRICULUM)
    reference = subprocess.Popen(command(tmp_path, "whole.npz", "--json"), stdout=subprocess.PIPE, text=True)
    out = tmp_path / "cut.npz"

    first = assert_interrupted(interrupt_once_checkpointed(command(tmp_path, "cut.npz"), out, signal.SIGINT),
                               out, "SIGINT")

    # Forgetting --resume would start again and overwrite the checkpoint: refused.
    again = igrl(*command(tmp_path, "cut.npz")[1:], check=False)
    assert again.returncode == 2 and "holds the checkpoint of an unfinished run" in again.stderr
    assert load(out).meta["ticks"] == first
    # Another run cannot continue it.
    other = igrl(*command(tmp_path, "cut.npz", "--resume", out, "--seed", "12")[1:], check=False)
    assert other.returncode == 2 and "written by another run: its seed differ" in other.stderr

    resumed = command(tmp_path, "cut.npz", "--resume", str(out))
    second = assert_interrupted(interrupt_once_checkpointed(resumed, out, signal.SIGTERM), out, "SIGTERM")
    assert second > first
    finished = subprocess.run([*resumed, "--json"], capture_output=True, text=True, timeout=120)
    assert finished.returncode == 0, finished.stderr

    whole_stdout, _ = reference.communicate(timeout=120)
    assert reference.returncode == 0
    whole, cut = load(tmp_path / "whole.npz"), load(out)
    assert np.array_equal(whole.theta, cut.theta) and whole.colours.tolist() == cut.colours.tolist()
    assert whole.meta == cut.meta and cut.meta["complete"] is True and cut.meta["ticks"] == TOTAL
    summaries = [json.loads(whole_stdout), json.loads(finished.stdout)]
    for s in summaries:
        s.pop("seconds"), s.pop("params")
    assert summaries[0] == summaries[1]
    assert summaries[0]["curve"]["ticks"] == list(range(100, TOTAL + 1, 100))


def test_resuming_needs_a_checkpoint_of_this_run(tmp_path):
    tiny = ["train", "--ticks", "40", "--try-ticks", "20", "--size", "5", "--quiet"]
    done = tmp_path / "done.npz"
    igrl(*tiny, "--out", done)
    proc = igrl(*tiny, "--out", tmp_path / "next.npz", "--resume", done, check=False)
    assert proc.returncode == 2 and f"--resume {done}: not the checkpoint of an unfinished run" in proc.stderr
    assert not (tmp_path / "next.npz").exists()
    # A complete parameter file is an ordinary output: a new run replaces it.
    assert igrl(*tiny, "--out", done).returncode == 0


def test_a_full_disk_costs_no_run(tmp_path, monkeypatch, capsys):
    """Checkpoints that cannot be written: the run goes on; final parameters that cannot be
    written to --out go to the temporary directory, and the message says where."""
    monkeypatch.setenv("TMPDIR", str(tmp_path / "elsewhere"))
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.setattr("tempfile.tempdir", None)
    out = tmp_path / "runs" / "p.npz"
    real_save = params.save

    def full_disk(path, tables):
        if Path(path) == out:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real_save(path, tables)

    monkeypatch.setattr(params, "save", full_disk)
    status = cli.main(["train", "--ticks", "400", "--try-ticks", "20", "--size", "5", "--checkpoint-every", "100",
                       "--batch", "2", "--window", "100", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 1 and "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[0].startswith(f"igrl train: warning: cannot write the checkpoint {out}: No space left on device")
    assert f"igrl train: error: --out {out}: cannot write the parameters: No space left on device" in lines
    saved = [line for line in lines if "were saved to" in line]
    assert len(saved) == 1 and len(lines) == 3
    fallback = Path(saved[0].split("saved to ")[1].split(" instead")[0])
    assert fallback.parent == tmp_path / "elsewhere"
    assert load(fallback).meta["complete"] is True and load(fallback).meta["ticks"] == 400
    assert not out.exists()


def test_an_interrupt_with_a_full_disk_saves_elsewhere(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr("tempfile.tempdir", None)
    out = tmp_path / "p.npz"
    real_save = params.save

    def full_disk(path, tables):
        if Path(path) == out:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real_save(path, tables)

    from orchestrator import training

    real_run = training.run_curriculum

    def stop_after_the_first_try(config, runtime, stop=None, **options):
        def progress(tick, curve):
            stop.set()
        return real_run(config, runtime, stop=stop, **{**options, "on_progress": progress})

    monkeypatch.setattr(params, "save", full_disk)
    monkeypatch.setattr("orchestrator.supervision.run_curriculum", stop_after_the_first_try)
    status = cli.main(["train", "--ticks", "400", "--try-ticks", "20", "--size", "5", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("igrl train: interrupted at tick 20 of 400; the checkpoint is in ")
    fallback = Path(last.split("the checkpoint is in ")[1].split(";")[0])
    assert fallback.parent == tmp_path and load(fallback).meta["complete"] is False


def test_a_curve_file_that_cannot_be_written_at_the_end_costs_neither_params_nor_summary(tmp_path, monkeypatch,
                                                                                       capsys):
    out, curve = tmp_path / "p.npz", tmp_path / "curve.json"
    real_write = params.write_atomically

    def full_disk(path, content):
        if Path(path) == curve:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real_write(path, content)

    monkeypatch.setattr("orchestrator.jobs.write_atomically", full_disk)
    status = cli.main(["train", "--ticks", "200", "--try-ticks", "20", "--size", "5", "--window", "100", "--quiet",
                       "--out", str(out), "--curve-out", str(curve), "--json"])
    captured = capsys.readouterr()
    assert status == 1
    assert captured.err.strip() == (f"igrl train: error: --curve-out {curve}: cannot be written: No space left on "
                                    f"device; the parameters are in {out}")
    assert json.loads(captured.out)["ticks"] == 200 and load(out).meta["complete"] is True
    assert not curve.exists()


def test_run_curriculum_resumes_only_a_checkpoint_of_its_own_run():
    """The training loop itself refuses another run's checkpoint, naming what differs (the command
    line checks before it too)."""
    import threading
    from dataclasses import replace

    from orchestrator.curriculum import random_placement
    from orchestrator.training import Interrupted, RunConfig, train_in_process

    config = RunConfig(random_placement(5, 5, 2, 2, 50, 4), seed=3, batch=2, window=50)
    stop = threading.Event()
    stop.set()
    with pytest.raises(Interrupted) as interrupted:
        train_in_process(config, stop=stop)
    checkpoint = interrupted.value.result.tables
    assert train_in_process(config, resume=checkpoint).complete
    for other, differ in ((replace(config, seed=4), "seed"), (replace(config, window=100), "window")):
        with pytest.raises(ValueError, match=f"its {differ} differ"):
            train_in_process(other, resume=checkpoint)


def test_a_resume_recreates_the_gap_an_agent_that_left_leaves_in_the_ids(tmp_path):
    """Agent 1 of three (blue) leaves at a try's start, as an agent attached by hand may; a
    checkpoint after it holds agents 0 and 2. Resumed from it, the run gives up id 1 again (the
    slot used and freed, as the world service gives up an id) and ends with the uninterrupted
    run's parameters and curve."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks = 20\ntries = 30\nrandom = { width = 6, height = 6 }\n"
                          "agents = 3\ncubes = 2\n")
    config = RunConfig(load_curriculum(curriculum), seed=3, batch=2, window=100, checkpoint=tmp_path / "c.npz",
                       checkpoint_every=100)

    class Leaving(InProcessRuntime):
        def run_try(self, ticks, start, place=True):
            if self.tick == 200 and 1 in self.steps:
                self.remove_agent(1)
            return super().run_try(ticks, start, place)

    checkpoints: list[PolicyTables] = []
    whole = train(config, lambda *a: Leaving(world_seeds(a[0], a[1], a[2]), a[3]),
                  on_checkpoint=checkpoints.append)
    after = next(c for c in checkpoints if c.meta["ticks"] > 200)
    assert [a["id"] for a in after.meta["agents"]] == [0, 2]
    resumed = train(config, resume=after)
    assert [a["id"] for a in resumed.tables.meta["agents"]] == [0, 2]
    assert np.array_equal(resumed.tables.theta, whole.tables.theta)
    assert resumed.curve.efficiency == whole.curve.efficiency


def test_a_resume_gives_an_agent_attached_by_hand_its_own_learner_back(tmp_path):
    """An agent the world took in by hand with a learner of its own (Q-learning here, the run's
    OLPOMDP) is checkpointed with it and resumed with it: the resumed run ends as the whole one."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks = 20\ntries = 30\nrandom = { width = 6, height = 6 }\n"
                          "agents = 2\ncubes = 2\n")
    config = RunConfig(load_curriculum(curriculum), seed=3, batch=2, window=100, checkpoint=tmp_path / "c.npz",
                       checkpoint_every=100)
    own = LearnerSpec("qlearning", {"alpha": 0.5})

    class Joining(InProcessRuntime):
        def run_try(self, ticks, start, place=True):
            if self.tick == 200 and 2 not in self.steps:
                self.add_agent(1, own, None, {"attached_by": "hand"})
            return super().run_try(ticks, start, place)

    checkpoints: list[PolicyTables] = []
    whole = train(config, lambda *a: Joining(world_seeds(a[0], a[1], a[2]), a[3]), on_checkpoint=checkpoints.append)
    after = next(c for c in checkpoints if c.meta["ticks"] > 200)
    assert after.meta["agents"][2]["learner"] == own.as_dict()
    resumed = train(config, resume=after)
    assert [a["learner"] for a in resumed.tables.meta["agents"]] == [config.learner.as_dict()] * 2 + [own.as_dict()]
    assert np.array_equal(resumed.tables.theta, whole.tables.theta)


def test_a_checkpoint_is_taken_at_the_end_of_the_try_that_reaches_every_checkpoint_every_ticks(tmp_path):
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks = 20\ntries = 23\nrandom = { width = 6, height = 6 }\n"
                          "agents = 2\ncubes = 2\n[[experiment]]\nticks = 30\ntries = 4\n"
                          "random = { width = 6, height = 6 }\n")
    taken: list[int] = []
    train(RunConfig(load_curriculum(curriculum), seed=3, batch=2, checkpoint=tmp_path / "c.npz", checkpoint_every=100),
          on_checkpoint=lambda tables: taken.append(tables.meta["ticks"]))
    assert taken == [100, 200, 300, 400, 520]  # 460 + 30 = 490 < 400 + 100 <= 520


class DiesOnce(InProcessRuntime):
    """In-process worlds whose `run_try` fails once, at the first try starting at or after
    `at`, as a multi-process runtime does when one of its processes dies."""

    def __init__(self, seeds, rules, at: int, died: list) -> None:
        super().__init__(seeds, rules)
        self.at, self.died = at, died

    def run_try(self, ticks, start, place=True):
        if not self.died and self.tick >= self.at:
            self.died.append(self.tick)
            raise ProcessDied(Child("agent-x-0", None, Path("/nonexistent.log")), -9)
        return super().run_try(ticks, start, place)


def test_a_rewound_run_ends_with_the_undisturbed_runs_curve_and_tables(tmp_path):
    """orchestrator/supervision.py: a death rewinds to the last checkpoint taken, held in memory;
    the windows of the curve played between it and the death are not counted twice."""
    config = RunConfig(load_curriculum("paper"), seed=3, batch=2, window=100, checkpoint=tmp_path / "c.npz",
                       checkpoint_every=1000)
    undisturbed = train(config)
    taken: list[int] = []
    died: list[int] = []
    rewound = supervise(config, lambda previous: DiesOnce(config.world_seeds(), config.rules, 2500, died),
                        max_restarts=1, on_checkpoint=lambda tables: taken.append(tables.meta["ticks"]))
    last = max(t for t in taken if t < died[0])
    assert died[0] - last >= 2 * config.window  # windows were played between the checkpoint and the death
    assert rewound.curve.ticks == undisturbed.curve.ticks
    assert rewound.curve.efficiency == undisturbed.curve.efficiency
    assert np.array_equal(rewound.tables.theta, undisturbed.tables.theta)
