"""Documented rules of the world service (docs/protocol.md, sections 6 and 8) held against a real
world service, by agents this test plays itself over zenoh: deadlines missed exactly
--max-misses times and one fewer, and rewards and actions routed by agent id once a leave
has left a gap in the ids."""

from __future__ import annotations

import time

import numpy as np
import pytest

from protocol import messages as m
from tests.runtime.conftest import Watcher, start_world

ONE_PUSH = "......\n.YybB.\n......\n"


class HandAgent:
    """One agent played by the test: joined, made ready, its ticks read when the test says."""

    def __init__(self, session, watcher: Watcher, colour: int) -> None:
        self.session, self.keys = session, watcher.keys
        reply = next(iter(session.get(self.keys.join, payload=m.encode(m.JoinRequest(colour, "hand", "hand")),
                                      timeout=5)))
        self.welcome = m.decode(reply.ok.payload.to_bytes(), m.Welcome)
        self.id = self.welcome.agent
        self.ticks = session.declare_subscriber(self.keys.tick(self.id))
        self.out = session.declare_publisher(self.keys.action(self.id))
        self.token = session.liveliness().declare_token(self.keys.alive(self.id))
        watcher.event("attached", agent=self.id)

    def next(self, timeout: float = 10.0):
        due = time.monotonic() + timeout
        while time.monotonic() < due:
            sample = self.ticks.try_recv()
            if sample is not None:
                return m.decode(sample.payload.to_bytes(), m.Tick, m.Stop)
            time.sleep(0.001)
        raise AssertionError(f"agent {self.id}: no tick within {timeout} s")

    def answer(self, tick: m.Tick, action: int | None) -> None:
        self.out.put(m.encode(m.Action(self.id, tick.tick, self.welcome.token, action)))

    def leave(self) -> None:
        self.out.put(m.encode(m.Leave(self.id, self.welcome.token)))


@pytest.mark.parametrize("misses", [2, 3])
def test_an_agent_is_detached_after_exactly_max_misses_deadlines_in_a_row(procs, session, endpoint, misses):
    run = f"misses{misses}"
    start_world(procs, run, endpoint, "--deadline", "0.2", "--max-misses", "3", "--free-run", "1000")
    watcher = Watcher(session, run)
    watcher.wait_world()
    agent = HandAgent(session, watcher, 0)
    for _ in range(3):  # a few ticks answered
        agent.answer(agent.next(), 1)
    for _ in range(2):  # two misses, then an answer: the count starts again
        agent.next()
    agent.answer(agent.next(), 1)
    for _ in range(misses):
        agent.next()
    last = agent.next()
    if misses == 3:
        assert isinstance(last, m.Stop) and "missed 3 deadlines in a row" in last.reason
    else:  # still attached: it plays on, until it stops answering for good
        for _ in range(5):
            assert isinstance(last, m.Tick)
            agent.answer(last, 1)
            last = agent.next()
    event = watcher.event("detached", agent=agent.id)
    assert event.reason == "missed 3 deadlines in a row"
    # Status waits for the try's end (it goes on without agents): every miss was counted.
    assert watcher.control("status")["missed"] == 2 + misses + (3 if misses == 2 else 0)


def test_rewards_and_actions_go_by_agent_id_when_a_leave_left_a_gap(procs, session, endpoint):
    run = "gap"
    start_world(procs, run, endpoint)
    watcher = Watcher(session, run)
    watcher.wait_world()
    agents = [HandAgent(session, watcher, colour) for colour in (0, 0, 1)]  # ids 0, 1 yellow; 2 blue
    agents[1].leave()
    watcher.event("left", agent=agents[1].id)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    # The map's yellow agent is agent 0, its blue one agent 2: pushing toward each other they fuse.
    played = session.get(watcher.keys.control, payload=m.encode(m.Control("try", {"ticks": 3, "map": ONE_PUSH})),
                         timeout=30)
    rewards = {}
    for _ in range(3):
        for agent, action in ((agents[0], 1), (agents[2], 3)):
            tick = agent.next()
            rewards.setdefault(agent.id, []).append(tick.reward)
            agent.answer(tick, action)
    result = m.decode(next(iter(played)).ok.payload.to_bytes(), m.Done).result
    fusions = np.frombuffer(result["fusions"], "<u4").tolist()
    assert fusions[0] == 1 and rewards[0] == rewards[2] == [0.0] + [5.0 * f for f in fusions[:2]]
