"""Agents the test plays itself over a real zenoh session, message by message, to hold the
world service to docs/protocol.md sections 6 and 8: joined, made ready when the test says,
their ticks read and answered (or not, late, twice, with the wrong token, on the wrong key)
when the test says."""

from __future__ import annotations

import time

import msgpack

from protocol import messages as m
from protocol.session import RELIABLE
from tests.runtime.conftest import Watcher

NORTH, EAST, SOUTH, WEST = 0, 1, 2, 3
ONE_PUSH = "......\n.YybB.\n......\n"
"""Agent 0 (yellow) and agent 1 (blue) either side of two cubes: east and west, they fuse."""


def barrier(session, watcher: Watcher, batch: int = 1) -> None:
    """Return once the world has taken everything queued before this call (joins, controls,
    liveliness tokens): a join for another number of worlds, refused (not a rejection), is
    answered in its turn, also while a tick is played."""
    reply = next(iter(session.get(watcher.keys.join, payload=m.encode(m.JoinRequest(0, "barrier", "", batch + 1)),
                                  timeout=30)))
    assert isinstance(m.decode(reply.ok.payload.to_bytes(), m.Refused), m.Refused)


def join(session, watcher: Watcher, colour: int = 0, label: str = "hand", batch: int = 1) -> m.Message:
    """The world's reply to a join: Welcome, Refused or Failed."""
    reply = next(iter(session.get(watcher.keys.join, payload=m.encode(m.JoinRequest(colour, "hand", label, batch)),
                                  timeout=30)))
    return m.decode(reply.ok.payload.to_bytes(), m.Welcome, m.Refused, m.Failed)


class HandAgent:
    """One agent: joined at once; made ready (its liveliness token) now unless `ready` is false,
    and then, unless `attached` is false, waited for until the world says it is attached."""

    def __init__(self, session, watcher: Watcher, colour: int, label: str = "hand", batch: int = 1,
                 ready: bool = True, attached: bool = True) -> None:
        self.session, self.watcher, self.keys, self.batch = session, watcher, watcher.keys, batch
        self.welcome = join(session, watcher, colour, label, batch)
        assert isinstance(self.welcome, m.Welcome), self.welcome
        self.id, self.token = self.welcome.agent, self.welcome.token
        self.ticks = session.declare_subscriber(self.keys.tick(self.id))
        self.out = session.declare_publisher(self.keys.action(self.id), congestion_control=RELIABLE)
        self.alive = None
        if ready:
            self.ready(attached)

    def ready(self, attached: bool = True) -> None:
        self.alive = self.session.liveliness().declare_token(self.keys.alive(self.id))
        if attached:
            self.watcher.event("attached", agent=self.id)

    def next(self, timeout: float = 20.0) -> m.Tick | m.Ticks | m.Stop:
        due = time.monotonic() + timeout
        while time.monotonic() < due:
            sample = self.ticks.try_recv()
            if sample is not None:
                return m.decode(sample.payload.to_bytes(), m.Tick if self.batch == 1 else m.Ticks, m.Stop)
            time.sleep(0.002)
        raise AssertionError(f"agent {self.id}: nothing on its tick key within {timeout} s")

    def answer(self, tick: m.Tick | m.Ticks, action: int | None, token: str | None = None,
               agent: int | None = None) -> None:
        """Answer `tick` with `action` in every world (None: an acknowledgement), in this
        world's form; with another token or agent id when given."""
        actions = None if action is None else [action] * self.batch
        self.send(self.message(tick.tick, actions, token, agent))

    def message(self, tick: int, actions: list[int] | bytes | None, token: str | None = None,
                agent: int | None = None) -> dict:
        """An answer as the plain map it is on the wire, to spoil before `send`."""
        body = {"v": m.PROTOCOL_VERSION, "agent": self.id if agent is None else agent, "tick": tick,
                "token": self.token if token is None else token}
        if self.batch == 1:
            return {**body, "type": "action", "action": None if actions is None else actions[0]}
        return {**body, "type": "actions", "actions": None if actions is None else bytes(actions)}

    def send(self, message: dict | bytes, key: str | None = None) -> None:
        """A map (packed here) or raw bytes on this agent's action key, or on `key`; never dropped
        (zenoh's default for puts drops when its queue is full, as in a burst on a busy machine)."""
        payload = message if isinstance(message, bytes) else msgpack.packb(message)
        if key is None:
            self.out.put(payload)
        else:
            self.session.put(key, payload, congestion_control=RELIABLE)

    def leave(self) -> None:
        self.out.put(m.encode(m.Leave(self.id, self.token)))

    def gone(self) -> None:
        """Its worker is gone: the liveliness token vanishes."""
        self.alive.undeclare()


def asked(session, watcher: Watcher, op: str, timeout: float = 60.0, **args):
    """Send a control request now and return a function that waits for its result: the test
    plays the agents' part of a `try` or a `flush` meanwhile."""
    replies = session.get(watcher.keys.control, payload=m.encode(m.Control(op, args)), timeout=timeout)

    def result() -> dict:
        for reply in replies:
            if reply.ok is not None:
                return m.decode(reply.ok.payload.to_bytes(), m.Done).result
        raise AssertionError(f"no answer to control {op!r} within {timeout} s")

    return result


def rejections(watcher: Watcher, total: int, timeout: float = 30.0) -> dict:
    """The world's rejections by kind, once it has counted at least `total` (the world takes
    its queries before the agents' messages, so the count may trail what was sent)."""
    due = time.monotonic() + timeout
    while sum((counted := watcher.control("status")["rejections"]).values()) < total and time.monotonic() < due:
        time.sleep(0.05)
    return counted
