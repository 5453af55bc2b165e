"""No one steers a run without its secret: from sessions on the same machine that do not know
it (none, or a wrong one), every forgery the protocol page allows (control queries of every
op, `policy_set` and `policy_get` to each agent, forged `tick`s and `stop`s on the agents' tick
keys, a `join`) gets no answer and changes nothing: `igrl run` ends with the parameters of
`igrl train` undisturbed.  A session with the secret file's secret is answered."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from protocol import messages as m
from protocol import secret as run_secret
from protocol.keys import Keys
from protocol.session import ANY_LOOPBACK_PORT, ask, free_loopback_endpoint, open_session

IGRL = str(Path(sys.executable).with_name("igrl"))
CURRICULUM = ("[[experiment]]\nticks=6\ntries=40\nmap='''\n......\n.YybB.\n......\n'''\n"
              "[[experiment]]\nticks=100\ntries=150\nrandom={width=8,height=8}\n")
JOB = ["--seed", "9", "--batch", "2", "--quiet"]


def forge(endpoint: str, secret: str | None, keys: Keys, stop: threading.Event, answered: list) -> None:
    """Every forgery, again and again until `stop`; what was answered goes to `answered`."""
    control = [m.Control("shutdown"), m.Control("remove", {"agent": 0}), m.Control("try", {"ticks": 5}),
               m.Control("configure", {"width": 5, "height": 5, "cubes": [0, 1]}), m.Control("flush"),
               m.Control("status"), m.Control("expect", {"label": "forged"}), m.Control("view")]
    zeros = np.zeros((1, 256, 4))
    with open_session([ANY_LOOPBACK_PORT], [endpoint], secret=secret) as session:
        while not stop.is_set():
            for request in control:
                if ask(session, keys.control, m.encode(request), 0.2) is not None:
                    answered.append(request.op)
            for agent in (0, 1):
                setting = m.PolicySet([1, 256, 4], m.policy_bytes(zeros), {"forged": True})
                for request in (setting, m.PolicyGet()):
                    if ask(session, keys.policy(agent), m.encode(request), 0.2) is not None:
                        answered.append(type(request).__name__)
                session.put(keys.tick(agent), m.encode(m.Ticks(10**6, None, bytes(16), True)))
                session.put(keys.tick(agent), m.encode(m.Stop("forged")))
            if ask(session, keys.join, m.encode(m.JoinRequest(0, "olpomdp", "forged", 0)), 0.2) is not None:
                answered.append("join")


def trained_then_running(tmp_path: Path, run_id: str, *extra: str) -> tuple[subprocess.Popen, str, Path]:
    """`igrl train` of the job into train.npz, then `igrl run` of it (with `extra` options) into
    run.npz on a free loopback port: the run, its endpoint, and its secret file once written."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(CURRICULUM)
    subprocess.run([IGRL, "train", "--curriculum", str(curriculum), *JOB, "--out", str(tmp_path / "train.npz")],
                   check=True)
    endpoint = free_loopback_endpoint()
    run = subprocess.Popen([IGRL, "run", "--curriculum", str(curriculum), *JOB, "--out", str(tmp_path / "run.npz"),
                            "--run-id", run_id, "--listen", endpoint, *extra], stderr=subprocess.PIPE, text=True)
    secret_file = tmp_path / "run.npz.run" / "secret"
    deadline = time.monotonic() + 60
    while not secret_file.exists() and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.02)
    if not secret_file.exists():
        run.kill()
        raise AssertionError(f"igrl run wrote no secret: {run.communicate()[1]}")
    return run, endpoint, secret_file


@pytest.mark.slow  # held fast by tests/protocol/test_secret.py::test_only_a_session_with_the_secret_is_reached
def test_without_the_secret_nothing_reaches_a_run(tmp_path):
    run, endpoint, _ = trained_then_running(tmp_path, "sealed")
    out = tmp_path / "run.npz"
    stop, answered = threading.Event(), []
    forgers = [threading.Thread(target=forge, args=(endpoint, secret, Keys("sealed"), stop, answered))
               for secret in (None, run_secret.new_secret())]
    try:
        for forger in forgers:
            forger.start()
        with open_session([ANY_LOOPBACK_PORT], [endpoint],
                          secret=run_secret.read_file(tmp_path / "run.npz.run" / "secret")) as insider:
            status = ask(insider, Keys("sealed").control, m.encode(m.Control("status")), 10.0)
        assert status is not None and m.decode(status, m.Done).result["batch"] == 2  # the secret opens the run
        assert run.wait(240) == 0, run.stderr.read()
    finally:
        stop.set()
        for forger in forgers:
            if forger.is_alive():
                forger.join(30)
        if run.poll() is None:
            run.kill()
            run.wait()
        run.stderr.close()
    assert answered == []
    assert np.array_equal(params.load(out).theta, params.load(tmp_path / "train.npz").theta)


def insider(endpoint: str, secret: str, keys: Keys, stop: threading.Event, sent: list) -> None:
    """A process of the run (it holds the secret) that sees every real tick: it puts each back
    verbatim (a replay, its MAC valid but its number taken), a copy with every reward 1 signed with
    a key of its own and a number far ahead, and an unsigned stop."""
    import zenoh

    seen: list = []
    with open_session([ANY_LOOPBACK_PORT], [endpoint], secret=secret) as session:
        subscriber = session.declare_subscriber(f"{keys.root}/agent/*/tick", seen.append,  # noqa: F841 (kept)
                                                allowed_origin=zenoh.Locality.REMOTE)
        own_key = bytes(32)
        while not stop.is_set():
            while seen:
                sample = seen.pop(0)
                payload, key = sample.payload.to_bytes(), str(sample.key_expr)
                if not payload:
                    continue  # a worker's own wake-up
                message = m.decode(payload, m.Ticks, m.Stop)
                session.put(key, payload)
                if isinstance(message, m.Ticks):
                    ones = np.ones(len(message.reward) // 8).tobytes()
                    session.put(key, m.encode_signed(m.Ticks(message.tick, message.obs, ones, message.new_try),
                                                     own_key, 10**9 + len(sent)))
                session.put(key, m.encode(m.Stop("forged")))
                sent.append(key)
            time.sleep(0.001)


@pytest.mark.slow  # its fast twin: test_a_worker_refuses_replayed_altered_and_unsigned_ticks_and_stops
def test_a_process_of_the_run_cannot_tick_or_stop_a_worker(tmp_path):
    """Ticks and stops carry the world's MAC for that agent, with a rising number (docs/protocol.md,
    section 6): a process that has the run's secret, sees the real ticks and replays, alters and
    forges them, changes nothing, and the workers say they refused them.  (Over zenoh: on the
    local link, the default, no other process sees the ticks at all.)"""
    run, endpoint, secret_file = trained_then_running(tmp_path, "inside", "--no-local-link")
    out = tmp_path / "run.npz"
    stop, sent = threading.Event(), []
    forger = threading.Thread(target=insider, args=(endpoint, run_secret.read_file(secret_file), Keys("inside"),
                                                    stop, sent))
    try:
        forger.start()
        assert run.wait(240) == 0, run.stderr.read()
    finally:
        stop.set()
        forger.join(30)
        if run.poll() is None:
            run.kill()
            run.wait()
        run.stderr.close()
    assert len(sent) > 100  # it saw and answered many real ticks
    logs = "".join(p.read_text() for p in (tmp_path / "run.npz.run").rglob("*.log"))
    assert "refused on its tick key" in logs and " mac" in logs
    assert np.array_equal(params.load(out).theta, params.load(tmp_path / "train.npz").theta)


def test_a_worker_refuses_replayed_altered_and_unsigned_ticks_and_stops(procs, session, endpoint):
    """The fast twin of the test above: a standalone world and one real worker, and this test as a
    peer that sees the worker's real ticks and puts each back verbatim, altered and signed with
    another key, and a stop without a MAC; the worker plays on and says what it refused."""
    import zenoh

    from tests.runtime.conftest import Watcher, start_worker, start_world

    start_world(procs, "forged", endpoint, "--batch", "2", "--free-run", "50", "--no-local-link")
    watcher = Watcher(session, "forged")
    watcher.wait_world()
    worker = start_worker(procs, "forged", endpoint, "yellow", "y")
    key = watcher.keys.tick(watcher.event("attached").agent)
    ticks = session.declare_subscriber(key, allowed_origin=zenoh.Locality.REMOTE)  # the world's, not ours
    for forged in range(20):
        payload = ticks.recv().payload.to_bytes()
        message = m.decode(payload, m.Ticks)
        session.put(key, payload)
        session.put(key, m.encode_signed(m.Ticks(message.tick, message.obs, np.ones(2).tobytes(), message.new_try),
                                         bytes(32), 10**9 + forged))
        session.put(key, m.encode(m.Stop("forged")))
    assert [a["attached"] for a in watcher.control("status")["agents"]] == [True]  # no forged stop took it out
    worker.process.terminate()
    assert worker.process.wait(20) == 0
    log = (procs.log_dir / "y.log").read_text()
    assert "refused on its tick key" in log and " mac" in log and "stopped by a signal" in log
