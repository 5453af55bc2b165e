"""Every kind of rejection of docs/protocol.md section 8, counted exactly by a real world service
(one world and three): each message below is rejected and counted once under its kind, never
acted on; empty payloads and plain puts on a queryable's key are not counted at all."""

from __future__ import annotations

from collections import Counter

import msgpack
import numpy as np
import pytest

from protocol import messages as m
from tests.runtime.conftest import Watcher, start_world
from tests.runtime.hand_agent import EAST, NORTH, ONE_PUSH, WEST, HandAgent, asked, rejections

V = m.PROTOCOL_VERSION


def world(procs, session, endpoint, run: str, batch: int, *options: str) -> Watcher:
    start_world(procs, run, endpoint, "--batch", str(batch), *options)
    watcher = Watcher(session, run)
    watcher.wait_world()
    return watcher


def other_form(agent: HandAgent, tick: int) -> dict:
    """A well-formed answer of the form the world does not take: `actions` on a world of one,
    `action` on a batch."""
    body = agent.message(tick, [EAST] * agent.batch)
    if agent.batch == 1:
        return {**body, "type": "actions", "actions": bytes([EAST]), "action": None}
    return {**body, "type": "action", "action": EAST}


def without(message: dict, name: str) -> dict:
    return {k: v for k, v in message.items() if k != name}


def idle_junk(agent: HandAgent) -> list[tuple[bytes | dict, str | None, str | None]]:
    """(payload, key (None: the agent's action key), kind (None: not counted)) while no tick is played."""
    keys, good = agent.keys, agent.message(0, [EAST] * agent.batch)
    form = "action" if agent.batch == 1 else "actions"
    return [
        (b"", None, None),  # a wake-up, no message
        (b"\xc1\xc1", None, "garbage"), (msgpack.packb([1, 2, 3]), None, "garbage"),
        (b"\x81\xc1", None, "garbage"), (msgpack.packb({1: 2}), None, "garbage"),
        (msgpack.packb("hi"), None, "garbage"), (b"\x80" + bytes(m.MAX_MESSAGE_BYTES), None, "oversized"),
        ({**good, "v": 1}, None, "version"), ({**good, "v": 2.0}, None, "version"),
        ({**good, "v": True}, None, "version"), (without(good, "v"), None, "version"),
        ({**good, "type": "bogus"}, None, "type"), ({**good, "type": "tick"}, None, "type"),
        (without(good, "type"), None, "type"), (other_form(agent, 0), None, "type"),
        (without(good, "token"), None, "field"), ({**good, form: "east"}, None, "field"),
        ({**good, "tick": -1}, None, "field"), ({**good, "agent": True}, None, "field"),
        ({**good, "agent": agent.id + 5}, None, "agent"),  # another id on this agent's key
        (good, f"{keys.root}/agent/x/action", "agent"),  # a key whose id chunk is not a number
        ({**good, "agent": 7}, keys.action(7), "agent"),  # no such attached agent
        ({**good, "token": "f" * 16}, None, "token"),
        ({"v": V, "type": "leave", "agent": agent.id, "token": "f" * 16}, None, "token"),
        (good, None, "stale"), ({**good, "tick": 10**6}, None, "stale"),  # no tick is awaited
        (good, keys.join, None), (good, keys.control, None),  # plain puts on queryables reach no one
    ]


def query(session, key: str, payload: bytes) -> m.Message:
    reply = next(iter(session.get(key, payload=payload, timeout=10)))
    return m.decode(reply.ok.payload.to_bytes(), m.Welcome, m.Refused, m.Done, m.Failed)


@pytest.mark.parametrize("batch", [1, 3])
def test_each_kind_of_junk_is_counted_once_under_its_kind(procs, session, endpoint, batch):
    watcher = world(procs, session, endpoint, f"counted{batch}", batch)
    agent = HandAgent(session, watcher, 0, batch=batch)
    sent = idle_junk(agent)
    for payload, key, _ in sent:
        agent.send(payload, key)
    keys, join = watcher.keys, {"v": V, "type": "join", "colour": 0, "learner": "x", "label": "", "batch": batch}
    replies = [(query(session, keys.join, msgpack.packb({**join, "colour": 7})), "field"),
               (query(session, keys.join, msgpack.packb({**join, "v": 1})), "version"),
               (query(session, keys.join, b"\xc1"), "garbage"),
               (query(session, keys.join, msgpack.packb({**join, "batch": batch + 1})), None),  # refused, not counted
               (query(session, keys.control, m.encode(m.Control("explode"))), "field"),
               (query(session, keys.control, b"\xc1"), "garbage"),
               (query(session, keys.control, m.encode(m.Control("remove", {"agent": 99}))), "agent")]
    for reply, kind in replies:
        assert isinstance(reply, m.Refused if kind is None else m.Failed), (reply, kind)
        assert kind is None or reply.reason.startswith(kind), (reply, kind)
    assert "version 1" in replies[1][0].reason and str(V) in replies[1][0].reason
    expected = Counter(kind for _, _, kind in sent + [(None, None, kind) for _, kind in replies] if kind)
    assert rejections(watcher, sum(expected.values())) == dict(expected)
    status = watcher.control("status")
    assert status["tick"] == 0 and [(a["agent"], a["attached"]) for a in status["agents"]] == [(agent.id, True)]


@pytest.mark.parametrize("batch", [1, 3])
def test_answers_out_of_turn_during_a_tick_are_counted_and_never_acted_on(procs, session, endpoint, batch):
    """While tick 0 is awaited: yellow's answer for tick 1 (north), a nil answer, its real answer
    (east), a second answer (north); blue's answers with yellow's token, yellow's id, on yellow's
    key, in the other form, with packed arrays of another length or an action over 3, then its
    real answer (west). Only the two real answers act: the agents fuse in every world."""
    watcher = world(procs, session, endpoint, f"turn{batch}", batch, "--deadline", "30")
    yellow, blue = HandAgent(session, watcher, 0, batch=batch), HandAgent(session, watcher, 1, batch=batch)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)
    mine, its = yellow.next(), blue.next()
    yellow.send(yellow.message(mine.tick + 1, [NORTH] * batch))
    yellow.send(yellow.message(mine.tick, None))
    yellow.answer(mine, EAST)
    yellow.answer(mine, NORTH)
    west = [WEST] * batch
    blue.send(blue.message(its.tick, west, token=yellow.token))
    blue.send(blue.message(its.tick, west, agent=yellow.id))
    blue.send(blue.message(its.tick, west), key=yellow.keys.action(yellow.id))
    blue.send(other_form(blue, its.tick))
    malformed = [{**blue.message(its.tick, west), "action": 4}] if batch == 1 else [
        blue.message(its.tick, west[1:]), blue.message(its.tick, west + [WEST]), blue.message(its.tick, [WEST, 7, 3])]
    for message in malformed:
        blue.send(message)
    blue.answer(its, WEST)
    assert np.frombuffer(played()["fusions"], "<u4").tolist() == [1] * batch
    expected = {"stale": 2, "field": 1 + len(malformed), "token": 1, "agent": 2, "type": 1}
    assert rejections(watcher, sum(expected.values())) == expected


def test_a_welcomed_agent_not_yet_attached_is_not_heard(procs, session, endpoint):
    """An agent welcomed but not attached (its liveliness token not declared yet) is no attached
    agent: its answer and its leave, with its own token on its own key, are `agent` rejections,
    neither a `stale` answer nor a leave taken."""
    watcher = world(procs, session, endpoint, "pending", 1)
    pending = HandAgent(session, watcher, 0, ready=False)
    pending.send(pending.message(0, [EAST]))
    pending.leave()
    assert rejections(watcher, 2) == {"agent": 2}
