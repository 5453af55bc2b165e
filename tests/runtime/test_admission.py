"""How agents come into a real world service and go (docs/protocol.md, section 6, "Join" and
"Leave, loss, stop"), played by the test over zenoh: ids in join order and never reused,
attachment in id order, an id given up by an agent that never got ready, an orchestrated
world that attaches at a try's start or with an expected worker, the cap on agents waiting,
an orchestrator that vanishes, and a worker killed by hand."""

from __future__ import annotations

import time

import numpy as np

from protocol import messages as m
from tests.runtime.conftest import Watcher, start_worker, start_world
from tests.runtime.hand_agent import NORTH, HandAgent, asked, barrier, join
from world_service.admission import READY_TIMEOUT

ORCHESTRATED = ("--orchestrated", "--deadline", "30")


def world(procs, session, endpoint, run: str, *options: str) -> Watcher:
    start_world(procs, run, endpoint, *options)
    watcher = Watcher(session, run)
    watcher.wait_world()
    return watcher


def attached(watcher: Watcher) -> dict[int, bool]:
    return {a["agent"]: a["attached"] for a in watcher.control("status")["agents"]}


def test_ids_follow_the_joins_attach_in_their_order_and_are_never_reused(procs, session, endpoint):
    watcher = world(procs, session, endpoint, "ids")
    first = HandAgent(session, watcher, 0, "first", ready=False)
    second = HandAgent(session, watcher, 1, "second", ready=False)
    assert (first.id, second.id) == (0, 1)
    second.ready(attached=False)
    barrier(session, watcher)
    assert attached(watcher) == {0: False, 1: False}  # ready, but behind agent 0
    first.ready(attached=False)
    assert [watcher.event("attached").agent for _ in range(2)] == [0, 1]
    never = HandAgent(session, watcher, 0, "never", ready=False)
    expired = watcher.event("expired", agent=never.id)
    assert (expired.agent, expired.label) == (2, "never")
    last = HandAgent(session, watcher, 1, "last")
    assert last.id == 3  # id 2 was given up, not handed out again
    last.leave()
    assert watcher.event("left", agent=3).reason == "it asked to leave"
    second.gone()
    assert watcher.event("left", agent=1).reason == "its worker is gone"
    welcome = join(session, watcher)
    assert isinstance(welcome, m.Welcome) and welcome.agent == 4  # past every id handed out, left ones too
    assert attached(watcher) == {0: True, 4: False}



def test_an_id_given_up_leaves_nothing_in_the_worlds(procs, session, endpoint):
    """The slot of an id given up is used and freed: no agent of it stays on the grid, in any world."""
    watcher = world(procs, session, endpoint, "given-up", "--width", "3", "--height", "3", "--cubes", "0",
                    "--batch", "2")
    never = HandAgent(session, watcher, 0, "never", batch=2, ready=False)
    assert watcher.event("expired", agent=never.id).agent == 0
    watcher.control("view", on=True)
    views = session.declare_subscriber(watcher.keys.view)
    asked(session, watcher, "try", ticks=1)()
    assert m.decode(views.recv().payload.to_bytes(), m.View).map == "...\n...\n...\n"



def test_an_id_whose_worker_went_before_its_turn_is_not_handed_out_again(procs, session, endpoint):
    """Agent 1 is ready behind agent 0 (never made ready) and its worker goes: id 1 is not given
    to the next join, and once agent 0's id is given up, agent 1's slot is too, in its turn, and
    the next agent attaches behind them."""
    watcher = world(procs, session, endpoint, "gone-early")
    HandAgent(session, watcher, 0, "never", ready=False)
    early = HandAgent(session, watcher, 1, "early", attached=False)
    barrier(session, watcher)
    early.gone()
    assert watcher.event("left", agent=1).reason == "its worker is gone"
    late = HandAgent(session, watcher, 0, "late")  # waits for the attach, after id 0 expired
    assert late.id == 2
    assert attached(watcher) == {2: True}

def test_a_ready_agent_waiting_for_its_turn_keeps_its_id(procs, session, endpoint):
    """Only an agent that never got ready gives up its id: one ready and waiting for an orchestrated
    world's next try keeps it past the ready timeout, and is attached at that try's start."""
    watcher = world(procs, session, endpoint, "waiting", *ORCHESTRATED)
    waiting = HandAgent(session, watcher, 0, "waiting", attached=False)
    barrier(session, watcher)
    time.sleep(READY_TIMEOUT + 0.5)
    assert attached(watcher) == {0: False}
    played = asked(session, watcher, "try", ticks=1)
    waiting.answer(waiting.next(), NORTH)
    played()
    assert attached(watcher) == {0: True}

def test_an_orchestrated_world_attaches_at_a_try_start_or_with_an_expected_worker(procs, session, endpoint):
    watcher = world(procs, session, endpoint, "orch", *ORCHESTRATED)
    early = HandAgent(session, watcher, 0, "early", attached=False)
    barrier(session, watcher)
    assert attached(watcher) == {0: False}  # ready, waiting for a try
    played = asked(session, watcher, "try", ticks=1)
    tick = early.next()
    assert (tick.tick, tick.new_try) == (0, True)
    assert watcher.event("attached", agent=0).tick == 0
    early.answer(tick, NORTH)
    played()
    hand, expected = (HandAgent(session, watcher, c, label, attached=False) for c, label in ((1, "hand"), (0, "ours")))
    barrier(session, watcher)
    assert attached(watcher) == {0: True, 1: False, 2: False}
    assert watcher.control("expect", label="ours") == {}  # the one expected, with the one ahead of it, comes in now
    assert [watcher.event("attached").agent for _ in range(2)] == [1, 2]
    behind = HandAgent(session, watcher, 1, "behind", attached=False)
    barrier(session, watcher)
    assert attached(watcher) == {0: True, 1: True, 2: True, 3: False}  # behind the expected one: waits
    played = asked(session, watcher, "try", ticks=1)
    for agent in (early, hand, expected, behind):
        agent.answer(agent.next(), NORTH)
    assert played()["agents"] == [0, 1, 2, 3]


def test_at_most_64_welcomed_agents_wait_to_be_attached(procs, session, endpoint):
    """64 wait besides the agents attached already (an attached one is not waiting)."""
    watcher = world(procs, session, endpoint, "queue", *ORCHESTRATED, "--width", "20", "--height", "20")
    first = HandAgent(session, watcher, 0, "first", attached=False)
    barrier(session, watcher)
    played = asked(session, watcher, "try", ticks=1)
    first.answer(first.next(), NORTH)
    played()
    waiting = [HandAgent(session, watcher, i % 2, f"w{i}", attached=False) for i in range(64)]
    barrier(session, watcher)
    refused = join(session, watcher)
    assert isinstance(refused, m.Refused) and "try again in a moment" in refused.reason
    assert attached(watcher) == {0: True} | {i: False for i in range(1, 65)}  # ready, waiting for a try; none expired
    assert [a.id for a in waiting] == list(range(1, 65))


def test_the_world_of_an_orchestrator_that_vanishes_shuts_down(procs, session, endpoint):
    service = start_world(procs, "orphan", endpoint, *ORCHESTRATED)
    watcher = Watcher(session, "orphan")
    watcher.wait_world()
    watcher.control("expect", label="ours")
    agent = HandAgent(session, watcher, 0, "ours")
    token = session.liveliness().declare_token(watcher.keys.orchestrator_alive)
    barrier(session, watcher)  # the world has seen the orchestrator
    token.undeclare()
    assert agent.next() == m.Stop("the world shuts down")
    agent.gone()
    assert service.process.wait(20) == 0


def test_a_worker_killed_by_hand_is_a_leave_and_the_world_goes_on(procs, session, endpoint):
    watcher = world(procs, session, endpoint, "killed")
    worker = start_worker(procs, "killed", endpoint, "yellow", "y")
    watcher.event("attached")
    other = HandAgent(session, watcher, 1)
    worker.process.kill()
    left = watcher.event("left", agent=0)
    assert left.reason == "its worker is gone" and left.acted is None  # it never acted
    assert attached(watcher) == {other.id: True}
    played = asked(session, watcher, "try", ticks=2)
    ticks = []
    for _ in range(2):
        ticks.append(other.next())
        other.answer(ticks[-1], NORTH)
    result = played()
    assert result["agents"] == [other.id] and len(np.frombuffer(result["fusions"], "<u4")) == 2
    other.leave()  # a leave carries the last tick whose action the world took: where a replay takes it out
    asked(session, watcher, "try", ticks=1)()
    assert watcher.event("left", agent=other.id).acted == ticks[-1].tick
