"""Real processes and real zenoh sessions on 127.0.0.1 (multicast scouting off), always
cleaned up: every process a test starts is stopped when it ends, failed or not, and a test
that leaves a child process behind fails."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.launch import Processes
from protocol import messages as m
from protocol.keys import Keys
from protocol.session import ANY_LOOPBACK_PORT, free_loopback_endpoint, open_session, token_present


def children(parent: int | None = None, module: str | None = None) -> list[int]:
    """Pids of the live children (zombies excluded) of `parent` (default: this process), those
    running `python -m module` only when a module is given."""
    parent = os.getpid() if parent is None else parent
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            command = (entry / "cmdline").read_bytes().split(b"\0") if module else []
        except OSError:
            continue
        if int(fields[1]) == parent and fields[0] != "Z" and (module is None or module.encode() in command):
            found.append(int(entry.name))
    return sorted(found)


def _resource_tracker(pid: int) -> bool:
    """multiprocessing's resource tracker, which a spawn pool (igrl experiment --jobs) starts once
    per interpreter and which exits with it: not a process left behind."""
    try:
        return b"multiprocessing.resource_tracker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


@pytest.fixture(autouse=True)
def no_process_left_behind():
    before = set(children())
    yield
    left = [pid for pid in children() if pid not in before and not _resource_tracker(pid)]
    for pid in left:
        try:
            os.killpg(pid, signal.SIGKILL)
        except OSError:
            pass
    assert not left, f"the test left processes behind: {left}"


@pytest.fixture
def endpoint() -> str:
    return free_loopback_endpoint()


@pytest.fixture
def procs(tmp_path):
    processes = Processes(tmp_path / "logs")
    yield processes
    processes.close(grace=3.0)


@pytest.fixture
def session(endpoint):
    s = open_session([ANY_LOOPBACK_PORT], [endpoint])
    yield s
    s.close()


class Watcher:
    """Events and metrics of a run, collected by a subscriber."""

    def __init__(self, session, run: str) -> None:
        self.keys = Keys(run)
        self.session = session
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self._sub = session.declare_subscriber(self.keys.events, self.events.put)

    def event(self, kind: str, timeout: float = 20.0, agent: int | None = None) -> m.Event:
        due = time.monotonic() + timeout
        while time.monotonic() < due:
            try:
                sample = self.events.get(timeout=max(0.0, due - time.monotonic()))
            except queue.Empty:
                break
            event = m.decode(sample.payload.to_bytes(), m.Event)
            if event.kind == kind and (agent is None or event.agent == agent):
                return event
        raise AssertionError(f"no {kind!r} event within {timeout} s")

    def control(self, op: str, timeout: float = 30.0, **args) -> dict:
        for reply in self.session.get(self.keys.control, payload=m.encode(m.Control(op, args)), timeout=timeout):
            if reply.ok is not None:
                answer = m.decode(reply.ok.payload.to_bytes(), m.Done, m.Failed)
                assert isinstance(answer, m.Done), answer
                return answer.result
        raise AssertionError(f"no answer to control {op!r}")

    def wait_world(self, timeout: float = 20.0) -> None:
        assert token_present(self.session, self.keys.world_alive, timeout), "the world service did not come up"


def start_world(procs, run: str, endpoint: str, *extra: str):
    return procs.start("world", "world_service", ["--run", run, "--listen", endpoint, "--log-level", "info", *extra])


def start_worker(procs, run: str, endpoint: str, colour: str, name: str, *extra: str, env=None):
    return procs.start(name, "agent_worker", ["--run", run, "--connect", endpoint, "--colour", colour,
                                              "--label", name, *extra], env)


def run_with_an_attach(run_args: list[str], run_id: str, out: Path, attach_args: list[str],
                       timeout: float = 240) -> tuple[str, subprocess.CompletedProcess]:
    """`igrl run ... --out OUT --run-id RUN` on a free loopback port, and, once its world is up,
    `igrl attach RUN` into it with the run's secret and `attach_args`; waits for both to end
    (the run with status 0) and returns the run's stderr and the attach's result."""
    igrl = str(Path(sys.executable).with_name("igrl"))
    endpoint = free_loopback_endpoint()
    run = subprocess.Popen([igrl, "run", *run_args, "--out", str(out), "--run-id", run_id, "--listen", endpoint],
                           stderr=subprocess.PIPE, text=True)
    try:
        for line in run.stderr:
            if "attach more agents" in line:
                break
        attach = subprocess.run([igrl, "attach", run_id, "--connect", endpoint, "--secret-file",
                                 f"{out}.run/secret", *attach_args], capture_output=True, text=True, timeout=timeout)
        rest = run.stderr.read()
        assert run.wait(timeout) == 0, rest
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
        run.stderr.close()
    return rest, attach
