"""`igrl run` under kill -9, as a user meets it: a worker or the world killed while the run is
under way (also while the group grows by cloning, and while checkpoints flush and read every
agent's tables) is restarted with the world, the other workers rejoin the new world in their
own processes, the run rewinds to its last checkpoint and ends with exactly the parameters of
the undisturbed run; more deaths than --max-restarts
end the run with one line, status 1, and a checkpoint that --resume finishes exactly."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from orchestrator.journal import Journal
from protocol.session import free_loopback_endpoint
from tests.runtime.conftest import children

IGRL = str(Path(sys.executable).with_name("igrl"))
GROWING = ("[[experiment]]\nticks=6\ntries=100\nmap='''\n......\n.YybB.\n......\n'''\n"
           "[[experiment]]\nticks=50\ntries=20\nrandom={width=8,height=8}\n"
           "[[experiment]]\nticks=50\ntries=30\nrandom={width=8,height=8}\nagents=4\ncubes=2\n")


def job(tmp_path: Path, every: int = 200) -> list[str]:
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(GROWING)
    return ["--curriculum", str(curriculum), "--seed", "4", "--batch", "2", "--checkpoint-every", str(every)]


def oracle(tmp_path: Path, options: list[str]) -> np.ndarray:
    """The undisturbed run's parameters (and its curve in train.curve.json), in-process."""
    out = tmp_path / "train.npz"
    subprocess.run([IGRL, "train", *options, "--out", str(out), "--curve-out", str(tmp_path / "train.curve.json"),
                    "--quiet"], check=True)
    return params.load(out).theta


def curve(path: Path) -> dict:
    return json.loads(path.read_text())["curve"]


def wait_for(condition, timeout: float = 60.0, process=None) -> None:
    due = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < due, "the condition never came"
        assert process is None or process.poll() is None, "the run ended first"
        time.sleep(0.02)


def worker_logs(out: Path) -> dict[str, str]:
    """Each worker process's log, by process name: one log a process, whatever it played."""
    return {log.stem: log.read_text() for log in sorted((out.parent / f"{out.name}.run" / "logs").glob("agent-*.log"))}


def stop(*processes: subprocess.Popen | None) -> None:
    """Kill what is still running of these `igrl` processes, their worlds and workers first."""
    for process in processes:
        if process is not None and process.poll() is None:
            for pid in children(process.pid, "_service") + children(process.pid, "agent_worker"):
                os.killpg(pid, signal.SIGKILL)
            process.kill()
            process.wait()


class Run:
    """`igrl run` as a subprocess, always stopped at the end."""

    def __init__(self, tmp_path: Path, options: list[str], out: Path, *more: str) -> None:
        self.out = out
        self.process = subprocess.Popen([IGRL, "run", *options, "--out", str(out), "--run-id", "killed",
                                         "--listen", free_loopback_endpoint(), "--quiet", *more],
                                        stderr=subprocess.PIPE, text=True)

    def kill(self, module: str, which: int = 0) -> None:
        os.kill(children(self.process.pid, module)[which], signal.SIGKILL)
        self.killed_at = time.time()

    def noticed_within(self, journal: Path) -> float:
        """Seconds from the kill to the orchestrator's noticing it (the journal's `died`)."""
        died = [e for e in Journal(journal).read() if e["event"] == "died"]
        return died[0]["time"] - self.killed_at

    def finish(self, timeout: float = 180.0) -> tuple[int, str]:
        try:
            _, err = self.process.communicate(timeout=timeout)
        finally:
            if self.process.poll() is None:  # a failed test: its world and workers go too
                stop(self.process)
                self.process.communicate()
        return self.process.returncode, err


def test_a_worker_killed_mid_run_is_restarted_and_the_run_ends_as_undisturbed(tmp_path):
    options = job(tmp_path)
    run = Run(tmp_path, options, tmp_path / "run.npz", "--max-restarts", "1",  # one death: within the bound
              "--curve-out", str(tmp_path / "run.curve.json"))
    try:
        wait_for(lambda: (tmp_path / "run.npz").exists(), process=run.process)  # a first checkpoint
        run.kill("agent_worker", 1)
    finally:
        status, err = run.finish()
    assert status == 0, err
    assert "agent-killed-1 was killed by signal 9" in err and "rewinds to its last checkpoint (tick" in err
    assert "Traceback" not in err
    assert np.array_equal(params.load(tmp_path / "run.npz").theta, oracle(tmp_path, options))
    assert curve(tmp_path / "run.curve.json") == curve(tmp_path / "train.curve.json")  # no window twice
    journal = Journal(tmp_path / "run.npz.run" / "journal.jsonl").read()
    died = [e for e in journal if e["event"] == "died"]
    assert len(died) == 1 and died[0]["process"] == "agent-killed-1" and died[0]["rewound_to"] > 0
    assert [e["event"] for e in journal].count("start") == 2
    assert run.noticed_within(tmp_path / "run.npz.run" / "journal.jsonl") < 2.5
    # the survivor rejoined in its own process (as label killed-2), a new one replaced the dead
    # (killed-3), then two for the growth: labels never come twice in a run
    logs = worker_logs(tmp_path / "run.npz")
    assert sorted(logs) == ["agent-killed-0", "agent-killed-1", "agent-killed-3", "agent-killed-4",
                            "agent-killed-5"]
    assert [name for name, log in logs.items() if "standing by as" in log] == ["agent-killed-0"]


def test_the_world_killed_mid_run_is_restarted_and_the_run_ends_as_undisturbed(tmp_path):
    options = job(tmp_path)
    run = Run(tmp_path, options, tmp_path / "run.npz", "--curve-out", str(tmp_path / "run.curve.json"))
    try:
        wait_for(lambda: (tmp_path / "run.npz").exists(), process=run.process)
        run.kill("world_service")
    finally:
        status, err = run.finish()
    assert status == 0, err
    assert "world was killed by signal 9" in err and "Traceback" not in err
    assert run.noticed_within(tmp_path / "run.npz.run" / "journal.jsonl") < 2.5
    assert np.array_equal(params.load(tmp_path / "run.npz").theta, oracle(tmp_path, options))
    assert curve(tmp_path / "run.curve.json") == curve(tmp_path / "train.curve.json")
    logs = worker_logs(tmp_path / "run.npz")  # both workers rejoined: no process started for them
    assert sorted(logs) == ["agent-killed-0", "agent-killed-1", "agent-killed-4", "agent-killed-5"]
    assert all(logs[f"agent-killed-{i}"].count("standing by as") == 1 for i in (0, 1))


@pytest.mark.slow  # held fast by test_a_worker_killed_mid_run_is_restarted_and_the_run_ends_as_undisturbed
def test_a_worker_killed_while_the_group_grows_and_checkpoints_flush(tmp_path):
    """Checkpoints every 50 ticks (each a flush and a policy read of every agent); the kill
    comes as the third worker, the first clone, starts."""
    options = job(tmp_path, every=50)
    run = Run(tmp_path, options, tmp_path / "run.npz")
    try:
        wait_for(lambda: len(children(run.process.pid, "agent_worker")) >= 3, timeout=120, process=run.process)
        run.kill("agent_worker", 0)
    finally:
        status, err = run.finish()
    assert status == 0, err
    assert "was killed by signal 9" in err and "Traceback" not in err
    final = params.load(tmp_path / "run.npz")
    assert final.theta.shape == (2, 4, 256, 4)
    assert np.array_equal(final.theta, oracle(tmp_path, options))


def test_more_deaths_than_allowed_end_in_one_line_and_resume_finishes_the_run(tmp_path):
    options = job(tmp_path)
    out = tmp_path / "run.npz"
    run = Run(tmp_path, options, out, "--max-restarts", "0")
    try:
        wait_for(lambda: out.exists(), process=run.process)
        run.kill("agent_worker", 0)
    finally:
        status, err = run.finish()
    assert status == 1, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "agent-killed-0 was killed by signal 9" in lines[0] and "--max-restarts 0" in lines[0]
    assert f"--resume {out}" in lines[0]
    checkpoint = params.load(out)
    assert checkpoint.meta["complete"] is False and checkpoint.meta["ticks"] > 0
    resumed = subprocess.run([IGRL, "run", *options, "--out", str(out), "--run-id", "resumed", "--quiet",
                              "--listen", free_loopback_endpoint(), "--resume", str(out)],
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    assert np.array_equal(params.load(out).theta, oracle(tmp_path, options))


def test_igrl_run_killed_takes_its_world_and_workers_with_it(tmp_path):
    """No orphans: the world sees the orchestrator's liveliness token go, stops every worker
    (each saves its checkpoint) and exits."""
    options = job(tmp_path)
    run = Run(tmp_path, options, tmp_path / "run.npz")
    left: list[int] = []
    try:
        wait_for(lambda: (tmp_path / "run.npz").exists(), process=run.process)
        left = children(run.process.pid, "world_service") + children(run.process.pid, "agent_worker")
        assert len(left) == 3
        run.process.kill()
        run.finish()
        wait_for(lambda: not any(Path(f"/proc/{pid}").exists() and "Z" not in
                                 Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
                                 for pid in left), timeout=20)
    finally:
        for pid in left:
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                pass
    saved = sorted((tmp_path / "run.npz.run" / "agents").iterdir())
    assert [p.name for p in saved] == ["agent-0.npz", "agent-1.npz"]
    assert "the orchestrator is gone" in (tmp_path / "run.npz.run" / "logs" / "world.log").read_text()


def test_a_worker_attached_by_hand_exits_when_the_world_restarts_and_its_agent_comes_back(tmp_path):
    """The hand worker is the user's process: it sees its world gone and exits with status 1; the
    rewound run brings its agent back from the checkpoint, in a worker of the run's own."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=50\ntries=150\nrandom={width=8,height=8}\n")  # 7,500 ticks
    out, endpoint = tmp_path / "run.npz", free_loopback_endpoint()
    run = subprocess.Popen([IGRL, "run", "--curriculum", str(curriculum), "--seed", "6", "--batch", "1",
                            "--checkpoint-every", "200", "--out", str(out), "--run-id", "byhand", "--listen", endpoint],
                           stderr=subprocess.PIPE, text=True)
    attach = None
    try:
        for line in run.stderr:
            if "attach more agents" in line:
                break
        attach = subprocess.Popen([IGRL, "attach", "byhand", "--connect", endpoint, "--secret-file",
                                   f"{out}.run/secret", "--colour", "blue"], stderr=subprocess.PIPE, text=True)
        wait_for(lambda: out.exists() and len(params.load(out).meta["agents"]) == 3, process=run)
        os.kill(children(run.pid, "world_service")[0], signal.SIGKILL)
        assert attach.wait(30) == 1
        rest = run.stderr.read()
        assert run.wait(180) == 0, rest
    finally:
        stop(attach, run)
        run.stderr.close()
    assert "the world service is gone" in attach.stderr.read()
    attach.stderr.close()
    assert "world was killed by signal 9" in rest
    final = params.load(out)
    assert final.meta["complete"] and [a["id"] for a in final.meta["agents"]] == [0, 1, 2]
    journal = Journal(tmp_path / "run.npz.run" / "journal.jsonl").read()
    died = [e["event"] for e in journal].index("died")
    (hand,) = [e["agent"] for e in journal[:died] if e["event"] == "attached" and e["by"] == "hand"]
    assert final.meta["agents"][hand]["lineage"] == {"attached_by": "hand"}
    back = [e for e in journal[died:] if e["event"] == "attached"]  # the hand agent in a worker of the run's
    assert sorted((e["agent"], e["by"]) for e in back) == [(0, "orchestrator"), (1, "orchestrator"),
                                                           (2, "orchestrator")]
    assert {e["tick"] for e in back} == {journal[died]["rewound_to"]} and journal[died]["rewound_to"] > 0


@pytest.mark.slow  # held fast by tests/orchestrator/test_interrupt_and_resume.py (the gap recreated in-process)
def test_a_run_a_hand_agent_left_resumes_over_processes_as_in_process(tmp_path):
    """The agent attached by hand is killed (a leave) and the group then grows: its id is a gap in
    the roster. A death past --max-restarts leaves a checkpoint with that gap; `igrl run --resume`
    gives the id up again over processes and ends with the parameters of `igrl train --resume`."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=50\ntries=100\nrandom={width=8,height=8}\n"
                          "[[experiment]]\nticks=50\ntries=60\nrandom={width=8,height=8}\nagents=4\ncubes=2\n")
    options = ["--curriculum", str(curriculum), "--seed", "8", "--batch", "1", "--checkpoint-every", "200"]
    out, endpoint = tmp_path / "run.npz", free_loopback_endpoint()
    run = subprocess.Popen([IGRL, "run", *options, "--out", str(out), "--run-id", "gap", "--listen", endpoint,
                            "--max-restarts", "0"], stderr=subprocess.PIPE, text=True)
    attach = None

    def ids() -> list[int]:
        return [a["id"] for a in params.load(out).meta["agents"]] if out.exists() else []

    try:
        for line in run.stderr:
            if "attach more agents" in line:
                break
        attach = subprocess.Popen([IGRL, "attach", "gap", "--connect", endpoint, "--secret-file",
                                   f"{out}.run/secret", "--colour", "blue"], stderr=subprocess.DEVNULL)
        wait_for(lambda: len(ids()) == 3, process=run)
        attach.kill()
        wait_for(lambda: len(ids()) == 4 and ids() != list(range(4)), process=run)
        os.kill(children(run.pid, "agent_worker")[0], signal.SIGKILL)
        assert run.wait(60) == 1
    finally:
        stop(attach, run)
        run.stderr.close()
    gap = ids()
    journal = Journal(tmp_path / "run.npz.run" / "journal.jsonl").read()
    (hand,) = [e["agent"] for e in journal if e["event"] == "attached" and e["by"] == "hand"]
    assert gap == [a for a in range(5) if a != hand]  # the hand agent left before the group grew
    copy = tmp_path / "copy.npz"
    copy.write_bytes(out.read_bytes())
    resumed = subprocess.run([IGRL, "run", *options, "--out", str(out), "--run-id", "resumed", "--quiet",
                              "--listen", free_loopback_endpoint(), "--resume", str(out)],
                             capture_output=True, text=True, timeout=180)
    assert resumed.returncode == 0, resumed.stderr
    trained = subprocess.run([IGRL, "train", *options, "--out", str(copy), "--quiet", "--resume", str(copy)],
                             capture_output=True, text=True, timeout=180)
    assert trained.returncode == 0, trained.stderr
    assert ids() == gap and np.array_equal(params.load(out).theta, params.load(copy).theta)
