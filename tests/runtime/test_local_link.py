"""The local link (docs/protocol.md, section 6, "The local link"): a worker on the world's
machine gets its ticks and sends its actions over the world's Unix socket, which only the
world's user may open; a link is taken only with the token of a welcomed agent not yet
attached, and junk on it is refused, counted and closes it, while the world plays on."""

from __future__ import annotations

import os
import signal
import socket
import stat
import struct
import time
from pathlib import Path

import numpy as np
import zenoh

from agent_worker.worker import LINK_CLOSED_GRACE
from protocol import link_frames, local_link
from protocol import messages as m
from protocol.keys import Keys
from protocol.session import ask, open_session, token_present
from tests.runtime.conftest import Watcher, start_worker, start_world


def linked(path: str, first_frame: bytes) -> tuple[socket.socket, bytes | None]:
    """A connection to the world's link that sent `first_frame`, and the world's answer (None:
    it closed the link without one)."""
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(10)
    sock.connect(path)
    sock.sendall(first_frame)
    header = sock.recv(4, socket.MSG_WAITALL)
    if len(header) < 4:
        return sock, None
    return sock, sock.recv(struct.unpack("<I", header)[0], socket.MSG_WAITALL)


def frame(payload: bytes) -> bytes:
    return struct.pack("<I", len(payload)) + payload


def closed(sock: socket.socket) -> bool:
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True


def test_a_worker_on_the_worlds_machine_plays_over_the_link_in_a_directory_of_its_users(procs, session, endpoint):
    start_world(procs, "linked", endpoint, "--batch", "2", "--free-run", "50")
    watcher = Watcher(session, "linked")
    watcher.wait_world()
    worker = start_worker(procs, "linked", endpoint, "yellow", "y")
    agent = watcher.event("attached").agent
    status = watcher.control("status")
    assert [(a["agent"], a["attached"], a["linked"]) for a in status["agents"]] == [(agent, True, True)]
    path = Path(status["link"])
    assert stat.S_ISSOCK(path.stat().st_mode) and stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    seen = []  # a peer on the agent's tick key sees none of its ticks: they go over the link alone
    tap = session.declare_subscriber(watcher.keys.tick(agent), seen.append, allowed_origin=zenoh.Locality.REMOTE)
    ticked = watcher.control("status")["tick"]
    deadline = time.monotonic() + 20
    while watcher.control("status")["tick"] < ticked + 100 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert watcher.control("status")["tick"] >= ticked + 100  # it plays on, over the link
    tap.undeclare()
    assert [s for s in seen if len(s.payload)] == []
    # bare frames are taken from the link alone: over zenoh, a bare tick is unsigned and a bare
    # answer is not msgpack
    tick = watcher.control("status")["tick"]
    session.put(watcher.keys.tick(agent), link_frames.ticks_frame(tick, np.zeros(2), np.ones(2), False))
    session.put(watcher.keys.action(agent), link_frames.actions_frame(tick, np.zeros(2)))
    deadline = time.monotonic() + 20
    while watcher.control("status")["rejections"] != {"garbage": 1} and time.monotonic() < deadline:
        time.sleep(0.05)
    assert watcher.control("status")["rejections"] == {"garbage": 1}
    worker.process.terminate()
    assert worker.process.wait(20) == 0
    log = (procs.log_dir / "y.log").read_text()
    assert "over the local link, stopped by a signal" in log and "refused on its tick key" in log and " mac" in log


def test_without_the_link_a_worker_plays_over_zenoh(procs, session, endpoint):
    start_world(procs, "unlinked", endpoint, "--free-run", "50", "--no-local-link")
    watcher = Watcher(session, "unlinked")
    watcher.wait_world()
    worker = start_worker(procs, "unlinked", endpoint, "blue", "b")
    watcher.event("attached")
    status = watcher.control("status")
    assert status["link"] == "" and [a["linked"] for a in status["agents"]] == [False]
    worker.process.terminate()
    assert worker.process.wait(20) == 0
    assert "over zenoh, stopped by a signal" in (procs.log_dir / "b.log").read_text()


def test_a_link_is_taken_only_with_a_waiting_agents_token_and_junk_on_it_is_counted(procs, session, endpoint):
    start_world(procs, "links", endpoint, "--batch", "2", "--free-run", "50")
    watcher = Watcher(session, "links")
    watcher.wait_world()
    start_worker(procs, "links", endpoint, "yellow", "y")
    real = watcher.event("attached").agent
    path = watcher.control("status")["link"]
    # this test joins as an agent too: welcomed (a token), never ready (no liveliness token)
    answer = ask(session, watcher.keys.join, m.encode(m.JoinRequest(1, "mine", "forger", m.ANY_BATCH)), 10.0)
    welcome = m.decode(answer, m.Welcome)
    assert welcome.link == path

    def refused(first_frame: bytes) -> str | None:
        sock, answer = linked(path, first_frame)
        try:
            assert closed(sock)
            return None if answer is None else m.decode(answer, m.Failed).reason
        finally:
            sock.close()

    assert "wrong token" in refused(frame(m.encode(m.LinkRequest(welcome.agent, "0" * 16))))
    assert "not waiting to be attached" in refused(frame(m.encode(m.LinkRequest(real, welcome.token))))
    assert "not waiting to be attached" in refused(frame(m.encode(m.LinkRequest(999, welcome.token))))
    assert refused(frame(b"\x01junk")) is not None
    assert refused(struct.pack("<I", m.MAX_MESSAGE_BYTES + 1)) is None  # its length alone closes it
    # its own link, with a frame sent before the answer (not taken), then an action for the real
    # agent on it: not that agent's key
    own, answer = linked(path, frame(m.encode(m.LinkRequest(welcome.agent, welcome.token))) + frame(b"early"))
    try:
        assert m.decode(answer, m.Done).result == {"agent": welcome.agent}
        own.sendall(frame(m.encode(m.Actions(real, 0, welcome.token, bytes(2)))))
        own.sendall(frame(link_frames.actions_frame(0, np.zeros(2))))  # bare, for itself: not attached
        deadline = time.monotonic() + 20
        while welcome.agent in [a["agent"] for a in watcher.control("status")["agents"]] \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        assert closed(own)  # never ready: its id is given up, and its link closed
    finally:
        own.close()
    status = watcher.control("status")
    assert status["rejections"] == {"token": 1, "agent": 5, "garbage": 1, "oversized": 1}
    assert [(a["agent"], a["attached"], a["linked"]) for a in status["agents"]] == [(real, True, True)]
    ticked = status["tick"]
    time.sleep(0.5)
    assert watcher.control("status")["tick"] > ticked  # the world plays on with the real worker
    assert os.path.exists(path)


def test_a_hand_made_linked_agent_gets_bare_ticks_that_begin_its_tries_and_a_late_answer_is_stale(procs, session,
                                                                                                     endpoint):
    """An agent written from protocol.md, section 6: joined, linked and made ready by hand, it reads
    bare ticks off the socket (the first of each try of the free run, 50 ticks, says so) and
    answers them, one of them with the tick before: refused as stale, that tick missed."""
    start_world(procs, "bare", endpoint, "--batch", "2", "--free-run", "50")
    watcher = Watcher(session, "bare")
    watcher.wait_world()
    answer = ask(session, watcher.keys.join, m.encode(m.JoinRequest(0, "mine", "by-hand", m.ANY_BATCH)), 10.0)
    welcome = m.decode(answer, m.Welcome)
    sock, reply = linked(welcome.link, frame(m.encode(m.LinkRequest(welcome.agent, welcome.token))))
    token = session.liveliness().declare_token(watcher.keys.alive(welcome.agent))
    try:
        assert m.decode(reply, m.Done).result == {"agent": welcome.agent}
        ticks = []
        while len(ticks) < 120:
            payload = sock.recv(struct.unpack("<I", sock.recv(4, socket.MSG_WAITALL))[0], socket.MSG_WAITALL)
            tick, obs, reward, new_try = link_frames.read_ticks(payload, 2)
            ticks.append((tick, new_try))
            late = len(ticks) == 60
            sock.sendall(frame(link_frames.actions_frame(tick - 1 if late else tick, np.zeros(2))))
        first = ticks[0][0]
        assert [t for t, new_try in ticks if new_try] == [t for t, _ in ticks if (t - first) % 50 == 0]
        assert [t for t, _ in ticks] == list(range(first, first + 120))
        status = watcher.control("status")
        assert status["rejections"] == {"stale": 1} and status["missed"] >= 1  # (and those since it stopped)
    finally:
        token.undeclare()
        sock.close()


def test_a_linked_worker_whose_world_is_killed_says_the_world_is_gone(procs, session, endpoint):
    """The link closes at once; the world's token goes a moment later: the worker waits for it
    and ends as a worker whose world is gone (status 1: `igrl run` then has it stand by), not as
    one the world closed the link on."""
    world = start_world(procs, "killed", endpoint, "--free-run", "50")
    watcher = Watcher(session, "killed")
    watcher.wait_world()
    worker = start_worker(procs, "killed", endpoint, "yellow", "y")
    watcher.event("attached")
    assert [a["linked"] for a in watcher.control("status")["agents"]] == [True]
    os.kill(world.process.pid, signal.SIGKILL)
    assert worker.process.wait(20) == 1
    assert "over the local link, the world service is gone" in (procs.log_dir / "y.log").read_text()


def test_a_worker_whose_link_is_refused_plays_over_zenoh(procs, endpoint):
    """This test is the world: it welcomes the worker with a link, answers its `link` with an
    `error` and closes the socket.  The worker goes on over zenoh, as protocol.md says; it does
    not take the closed link for its world's end."""
    listener, path = local_link.listen()
    keys = Keys("refusing")
    hello: list[bytes] = []

    def welcome(query) -> None:
        with query:
            query.reply(keys.join, m.encode(m.Welcome(0, 0, "ab" * 8, "refusing", [5], 0, {}, bytes(32), path)))

    try:
        with open_session([endpoint], [], secret=None) as world:
            world.declare_queryable(keys.join, welcome)
            world_token = world.liveliness().declare_token(keys.world_alive)  # noqa: F841 (kept)
            worker = start_worker(procs, "refusing", endpoint, "yellow", "y")
            listener.settimeout(20)
            sock, _ = listener.accept()
            link = local_link.Link(sock, send_timeout=5)
            while not (frames := link.received()):
                assert frames is not None, "the worker closed the link without a word"
            hello += frames
            link.put(m.encode(m.Failed("no link for you")))
            link.undeclare()
            assert token_present(world, keys.alive(0), 20)  # it declared its token: it plays
            time.sleep(LINK_CLOSED_GRACE + 1.0)
            assert worker.process.poll() is None  # still there, waiting for ticks over zenoh
            worker.process.terminate()
            assert worker.process.wait(20) == 0
    finally:
        listener.close()
        local_link.remove(path)
    assert m.decode(hello[0], m.LinkRequest) == m.LinkRequest(0, "ab" * 8)
    log = (procs.log_dir / "y.log").read_text()
    assert "refused it (no link for you): playing over zenoh" in log and "over zenoh, stopped by a signal" in log
