"""Documented rules of the world service's ticks (docs/protocol.md, section 6) held against a real
world service, by agents this test plays itself over zenoh: deadlines missed exactly
--max-misses times and one fewer, a late agent that does not act, rewards and actions routed by
agent id once a leave has left a gap in the ids, a leave during a tick, tick numbers, new tries,
reward-only ticks and flush, remove and shutdown."""

from __future__ import annotations

import time

import numpy as np
import pytest

from protocol import messages as m
from protocol.session import token_present
from tests.runtime.conftest import Watcher, start_world
from tests.runtime.hand_agent import EAST, NORTH, ONE_PUSH, WEST, HandAgent, asked, barrier, rejections


def world(procs, session, endpoint, run: str, *options: str) -> Watcher:
    start_world(procs, run, endpoint, *options)
    watcher = Watcher(session, run)
    watcher.wait_world()
    return watcher


def fusions_of(result: dict) -> list[int]:
    return np.frombuffer(result["fusions"], "<u4").tolist()


@pytest.mark.parametrize("misses", [2, 3])
def test_an_agent_is_detached_after_exactly_max_misses_deadlines_in_a_row(procs, session, endpoint, misses):
    watcher = world(procs, session, endpoint, f"misses{misses}", "--deadline", "0.2", "--max-misses", "3",
                    "--free-run", "1000")
    agent = HandAgent(session, watcher, 0)
    for _ in range(3):  # a few ticks answered
        agent.answer(agent.next(), 1)
    for _ in range(2):  # two misses, then an answer: the count starts again
        agent.next()
    agent.answer(agent.next(), 1)
    missed = [agent.next() for _ in range(misses)]
    last = agent.next()
    if misses == 3:
        assert isinstance(last, m.Stop) and "missed 3 deadlines in a row" in last.reason
        late = missed[-1]
    else:  # still attached: it plays on, until it stops answering for good
        for _ in range(5):
            assert isinstance(last, m.Tick)
            agent.answer(last, 1)
            last = agent.next()
        late = last
    event = watcher.event("detached", agent=agent.id)
    assert event.reason == "missed 3 deadlines in a row"
    # Status waits for the try's end (it goes on without agents): every miss was counted.
    assert watcher.control("status")["missed"] == 2 + misses + (3 if misses == 2 else 0)
    agent.answer(late, 1)  # from an agent already detached: no such attached agent
    assert rejections(watcher, 1) == {"agent": 1}


@pytest.mark.parametrize("leaver", [0, 1])
def test_rewards_and_actions_go_by_agent_id_when_a_leave_left_a_gap(procs, session, endpoint, leaver):
    watcher = world(procs, session, endpoint, f"gap{leaver}")
    agents = [HandAgent(session, watcher, colour) for colour in (0, 0, 1)]  # ids 0, 1 yellow; 2 blue
    agents[leaver].leave()
    watcher.event("left", agent=leaver)
    yellow, blue = agents[1 - leaver], agents[2]
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    # The map's yellow agent is the yellow one left, its blue one agent 2: pushing toward each other they fuse.
    played = asked(session, watcher, "try", ticks=3, map=ONE_PUSH)
    rewards, new_tries = {}, {}
    for _ in range(3):
        for agent, action in ((yellow, EAST), (blue, WEST)):
            tick = agent.next()
            rewards.setdefault(agent.id, []).append(tick.reward)
            new_tries.setdefault(agent.id, []).append(tick.new_try)
            agent.answer(tick, action)
    fusions = fusions_of(played())
    assert fusions[0] == 1 and rewards[yellow.id] == rewards[2] == [0.0] + [5.0 * f for f in fusions[:2]]
    assert new_tries[yellow.id] == new_tries[2] == [True, False, False]
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)  # they fuse in its one tick
    for agent, action in ((yellow, EAST), (blue, WEST)):
        agent.answer(agent.next(), action)
    assert fusions_of(played()) == [1]
    flushed = asked(session, watcher, "flush")  # each agent's reward-only tick carries its own reward
    ends = yellow.next(), blue.next()
    for agent, tick in zip((yellow, blue), ends):
        agent.answer(tick, None)
    assert flushed()["acked"] == 2 and [(t.obs, t.reward) for t in ends] == [(None, 5.0)] * 2


def test_a_late_agent_does_not_act_and_its_late_answer_is_stale(procs, session, endpoint):
    """Blue misses tick 0's deadline: it stays where it is (yellow pushes it onto the border) and
    its answer, sent once tick 1 has come, is rejected as stale, not taken for tick 1."""
    watcher = world(procs, session, endpoint, "late", "--deadline", "0.5")
    yellow, blue = HandAgent(session, watcher, 0), HandAgent(session, watcher, 1)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    watcher.control("view", on=True)
    views = session.declare_subscriber(watcher.keys.view)
    played = asked(session, watcher, "try", ticks=2, map=ONE_PUSH)
    first = blue.next()
    yellow.answer(yellow.next(), EAST)  # blue says nothing: late
    second = yellow.next(), blue.next()  # tick 1 comes once tick 0's deadline has passed
    blue.answer(first, WEST)  # late: had it been taken for tick 1, the two would fuse there
    yellow.answer(second[0], EAST)
    blue.answer(second[1], NORTH)
    result = played()
    assert fusions_of(result) == [0, 0] and result["missed"] == 1
    assert [t.reward for t in second] == [0.0, 0.0]
    after_tick_0 = m.decode(views.recv().payload.to_bytes(), m.View)
    assert after_tick_0.tick == 1 and after_tick_0.map == "......\n..YybB\n......\n"
    again = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)  # both on time: they fuse, nothing missed
    yellow.answer(yellow.next(), EAST)
    blue.answer(blue.next(), WEST)
    result = again()
    assert fusions_of(result) == [1] and result["missed"] == 0
    status = watcher.control("status")
    assert status["rejections"] == {"stale": 1} and status["missed"] == 1
    assert [a["attached"] for a in status["agents"]] == [True, True]  # one miss is not three


@pytest.mark.parametrize("how", ["leave", "token gone"])
def test_an_agent_leaving_during_a_tick_is_not_waited_for_and_its_cell_is_freed(procs, session, endpoint, how):
    """The deadline (120 s) is far longer than the test waits for the try: the world stops
    waiting for the leaver at once, without a miss; its cell is free from the next tick on."""
    watcher = world(procs, session, endpoint, f"leave{how[0]}", "--deadline", "120")
    yellow, blue = HandAgent(session, watcher, 0), HandAgent(session, watcher, 1)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    watcher.control("view", on=True)
    views = session.declare_subscriber(watcher.keys.view)
    played = asked(session, watcher, "try", timeout=60, ticks=2, map=ONE_PUSH)
    first = blue.next()
    blue.leave() if how == "leave" else blue.gone()
    yellow.answer(yellow.next(), NORTH)
    assert watcher.event("left", agent=blue.id).reason == \
        ("it asked to leave" if how == "leave" else "its worker is gone")
    yellow.answer(yellow.next(), NORTH)
    result = played()
    assert result["missed"] == 0 and result["agents"] == [yellow.id] and fusions_of(result) == [0, 0]
    maps = [m.decode(views.recv().payload.to_bytes(), m.View) for _ in range(2)]
    assert [v.tick for v in maps] == [1, 2]
    assert "B" in maps[0].map and "B" not in maps[1].map  # freed at the next tick boundary
    blue.answer(first, WEST)  # out now: no such attached agent
    assert rejections(watcher, 1) == {"agent": 1}


def test_the_deadline_is_the_one_given(procs, session, endpoint):
    """With --deadline 1, blue's answer 1.5 s after its tick is late: not acted on (no fusion), a
    miss, and rejected as stale; with a deadline twice as long it would have been in time."""
    watcher = world(procs, session, endpoint, "deadline", "--deadline", "1")
    yellow, blue = HandAgent(session, watcher, 0), HandAgent(session, watcher, 1)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)
    tick = blue.next()
    yellow.answer(yellow.next(), EAST)
    time.sleep(1.5)
    blue.answer(tick, WEST)  # the push that would fuse, had it been in time
    result = played()
    assert fusions_of(result) == [0] and result["missed"] == 1
    assert rejections(watcher, 1) == {"stale": 1}


def test_tick_numbers_new_tries_reward_only_ticks_and_flush(procs, session, endpoint):
    """A fusion's reward comes in the next tick, here a flush's reward-only tick (nil `obs`, the
    number of the coming tick); the real tick after it has the same number and reward 0. Blue
    answers the reward-only tick with an action (a `field` rejection) and never acknowledges it."""
    watcher = world(procs, session, endpoint, "flush", "--deadline", "1")
    yellow, blue = HandAgent(session, watcher, 0), HandAgent(session, watcher, 1)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)
    ticks = yellow.next(), blue.next()
    assert [(t.tick, t.reward, t.new_try) for t in ticks] == [(0, 0.0, True)] * 2
    yellow.answer(ticks[0], EAST)
    blue.answer(ticks[1], WEST)
    result = played()
    assert fusions_of(result) == [1] and result["tick"] == 1
    flushed = asked(session, watcher, "flush")
    flushing = yellow.next(), blue.next()
    assert [(t.tick, t.obs, t.reward, t.new_try) for t in flushing] == [(1, None, 5.0, False)] * 2
    yellow.answer(flushing[0], None)
    blue.answer(flushing[1], NORTH)
    assert flushed() == {"acked": 1, "tick": 1}
    played = asked(session, watcher, "try", ticks=2, map=ONE_PUSH)
    for tick, new_try in ((1, True), (2, False)):
        real = yellow.next(), blue.next()
        assert [(t.tick, t.reward, t.new_try) for t in real] == [(tick, 0.0, new_try)] * 2
        assert all(t.obs is not None for t in real)
        for agent, t in zip((yellow, blue), real):
            agent.answer(t, NORTH)
    assert played()["tick"] == 3
    assert watcher.control("status")["rejections"] == {"field": 1}


def test_an_agent_attached_during_a_try_begins_a_try_of_its_own(procs, session, endpoint):
    watcher = world(procs, session, endpoint, "midtry", "--deadline", "30")
    yellow = HandAgent(session, watcher, 0)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=3, map=ONE_PUSH)  # the map's blue agent is left out
    first = yellow.next()
    late = HandAgent(session, watcher, 1, ready=False)
    late.ready(attached=False)
    barrier(session, watcher)  # the world has seen it ready: it comes in at the next tick boundary
    yellow.answer(first, NORTH)
    assert watcher.event("attached", agent=late.id).tick == 1
    for tick in (1, 2):
        mine, its = yellow.next(), late.next()
        assert (mine.tick, mine.new_try) == (tick, False) and (its.tick, its.new_try) == (tick, tick == 1)
        yellow.answer(mine, NORTH)
        late.answer(its, NORTH)
    assert played()["agents"] == [yellow.id, late.id]


def test_remove_and_shutdown_stop_agents_with_the_reason(procs, session, endpoint):
    service = start_world(procs, "removed", endpoint)
    watcher = Watcher(session, "removed")
    watcher.wait_world()
    yellow, blue, other = (HandAgent(session, watcher, c) for c in (0, 1, 0))
    assert watcher.control("remove", agent=blue.id) == {}
    assert blue.next() == m.Stop("removed by the orchestrator")
    assert watcher.event("detached", agent=blue.id).reason == "removed by the orchestrator"
    watcher.control("remove", agent=other.id, reason="enough for today")
    assert other.next() == m.Stop("enough for today")
    assert watcher.event("detached", agent=other.id).reason == "enough for today"
    blue.send(blue.message(0, [EAST]))  # out: no such attached agent
    for reply in session.get(watcher.keys.control, payload=m.encode(m.Control("remove", {"agent": blue.id})),
                             timeout=10):
        assert m.decode(reply.ok.payload.to_bytes(), m.Failed).reason.startswith("agent")
    assert rejections(watcher, 2) == {"agent": 2}
    assert [a["agent"] for a in watcher.control("status")["agents"]] == [yellow.id]
    watcher.control("shutdown")
    assert yellow.next() == m.Stop("the world shuts down")
    yellow.gone()  # it goes, as a worker would: the world need not wait for it
    assert service.process.wait(20) == 0
    assert not token_present(session, watcher.keys.world_alive, 1.0)


def test_metrics_count_efficiency_per_world(procs, session, endpoint):
    """docs/protocol.md, `metrics`: `fusions` counts every world's, `efficiency` is fusions per
    1000 ticks *and world*: over two worlds, one push that fuses in both is 2 fusions, and an
    efficiency of 1000 * 2 / 2 ticks / 2 worlds = 500."""
    watcher = world(procs, session, endpoint, "metrics", "--batch", "2")
    metrics = session.declare_subscriber(watcher.keys.metrics)
    yellow, blue = HandAgent(session, watcher, 0, batch=2), HandAgent(session, watcher, 1, batch=2)
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=2, map=ONE_PUSH)
    for push in (True, False):  # the push, then a tick of moves away
        y, b = yellow.next(), blue.next()
        yellow.answer(y, EAST if push else NORTH)
        blue.answer(b, WEST if push else NORTH)
    assert np.frombuffer(played()["fusions"], "<u4").tolist() == [1, 1, 0, 0]
    due = time.monotonic() + 10
    while time.monotonic() < due:
        sample = metrics.try_recv()
        published = None if sample is None else m.decode(sample.payload.to_bytes(), m.Metrics)
        if published is not None and published.tick == 2:
            assert (published.fusions, published.efficiency) == (2, 500.0)
            return
        time.sleep(0.02)
    raise AssertionError("no metrics after the try")


def test_configure_sets_the_clock_and_view_goes_on_unless_told_off(procs, session, endpoint):
    """docs/protocol.md, control: `configure`'s `tick` sets the world's clock (a resumed run goes
    on from its checkpoint's tick: draws are keyed by tick), and the coming tick is numbered by
    it; `view` with no `on` switches the view on."""
    watcher = world(procs, session, endpoint, "clock")
    views = session.declare_subscriber(watcher.keys.view)
    yellow, blue = HandAgent(session, watcher, 0), HandAgent(session, watcher, 1)
    assert watcher.control("configure", width=6, height=3, cubes=[0, 1], tick=500) == {"tick": 500}
    assert watcher.control("view") == {"on": True}
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH)
    y, b = yellow.next(), blue.next()
    assert (y.tick, b.tick) == (500, 500)
    yellow.answer(y, EAST)
    blue.answer(b, WEST)
    assert played()["tick"] == 501
    due = time.monotonic() + 10
    while (sample := views.try_recv()) is None:
        assert time.monotonic() < due, "no view while the view is on"
        time.sleep(0.02)
    assert m.decode(sample.payload.to_bytes(), m.View).tick == 501
    assert watcher.control("view", on=False) == {"on": False}


@pytest.mark.parametrize("option, both", [((), True), (("--any-colour-fusion",), False)])
def test_a_fusion_needs_both_agent_colours_unless_told_otherwise(procs, session, endpoint, option, both):
    """docs/cli.md, `igrl world`: by default a fusion needs a yellow and a blue agent pushing;
    `--any-colour-fusion` lets two agents of one colour fuse a pair. Two yellow agents push
    the pair together: a fusion only with the option; the welcome says the rule."""
    watcher = world(procs, session, endpoint, "colours", *option)
    first, second = HandAgent(session, watcher, 0), HandAgent(session, watcher, 0)
    assert first.welcome.rules["fusion_needs_both_agent_colours"] is both
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    played = asked(session, watcher, "try", ticks=1, map=ONE_PUSH.replace("B", "Y"))
    first.answer(first.next(), EAST)
    second.answer(second.next(), WEST)
    assert fusions_of(played()) == [0 if both else 1]
