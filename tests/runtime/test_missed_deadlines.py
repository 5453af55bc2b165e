"""A real worker that misses its deadlines (docs/runtime.md, "Other failures"): stopped with
SIGSTOP, it is detached after --max-misses misses in a row; let go again, it reads its `stop`,
saves and exits.  Under the multi-process runtime that exit is a death like any other."""

from __future__ import annotations

import os
import signal

import pytest

from agent_worker import params
from agent_worker.registry import LearnerSpec
from orchestrator.zenoh_runtime import ProcessDied, ZenohRuntime
from protocol.session import free_loopback_endpoint
from tests.runtime.conftest import Watcher, start_worker, start_world
from world_service.rules import Rules


def test_a_worker_that_misses_its_deadlines_is_detached_saves_and_exits(procs, session, endpoint, tmp_path):
    start_world(procs, "paused", endpoint, "--free-run", "20", "--deadline", "0.3", "--max-misses", "2")
    watcher = Watcher(session, "paused")
    watcher.wait_world()
    worker = start_worker(procs, "paused", endpoint, "yellow", "y", "--checkpoint", str(tmp_path / "y.npz"))
    watcher.event("attached")
    os.kill(worker.process.pid, signal.SIGSTOP)
    try:
        assert watcher.event("detached", agent=0).reason == "missed 2 deadlines in a row"
    finally:
        os.kill(worker.process.pid, signal.SIGCONT)
    assert worker.process.wait(20) == 0
    assert "stopped by the world: missed 2 deadlines in a row" in (procs.log_dir / "y.log").read_text()
    assert params.load(tmp_path / "y.npz").meta["agents"][0]["id"] == 0


def test_under_the_runtime_a_worker_detached_for_missed_deadlines_is_a_death(tmp_path):
    runtime = ZenohRuntime("missing", 3, Rules(), tmp_path, free_loopback_endpoint(), deadline=0.3, max_misses=2)
    try:
        runtime.configure(8, 8, [0, 1])
        agents = [runtime.add_agent(c, LearnerSpec("olpomdp")) for c in (0, 1)]
        runtime.run_try(20, None)
        paused = runtime._workers[agents[1]]
        os.kill(paused.process.pid, signal.SIGSTOP)
        try:
            runtime.run_try(5, None)  # it misses two deadlines and is detached; the try goes on
        finally:
            os.kill(paused.process.pid, signal.SIGCONT)
        assert paused.process.wait(20) == 0  # its stop read, it saved and exited
        with pytest.raises(ProcessDied, match="agent-missing-1 exited with status 0") as died:
            runtime.run_try(5, None)
        assert died.value.child is paused
    finally:
        runtime.close()
