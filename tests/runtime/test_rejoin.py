"""A worker of `igrl run` (`--stand-by NAME`) whose world is gone stands by on
worker/NAME/rejoin: an order it cannot follow gets the reason and it waits on; an order it can
follow makes it join the next world with the order's arguments, in the same process; with no
orchestrator for ORPHANED_AFTER seconds it stops waiting and exits (docs/protocol.md)."""

from __future__ import annotations

import time

from agent_worker.registry import LearnerSpec
from agent_worker.worker import ORPHANED_AFTER
from orchestrator.launch import kill
from orchestrator.zenoh_runtime import RuntimeFailure, ZenohRuntime
from protocol import messages as m
from protocol.keys import Keys
from protocol.session import ask, free_loopback_endpoint
from tests.runtime.conftest import Watcher, start_world
from world_service.rules import Rules

RUN = "rejoin"


def order(session, name: str, args: list[str]) -> m.Message:
    answer = ask(session, Keys(RUN).rejoin(name), m.encode(m.Rejoin(args)), 10.0)
    assert answer is not None, "the worker did not answer its order"
    return m.decode(answer, m.Done, m.Failed)


def test_a_worker_whose_world_is_gone_rejoins_the_next_one_as_ordered(procs, endpoint, session, tmp_path):
    watcher = Watcher(session, RUN)
    token = session.liveliness().declare_token(Keys(RUN).orchestrator_alive)
    world = start_world(procs, RUN, endpoint)
    watcher.wait_world()
    worker = procs.start("w", "agent_worker", ["--run", RUN, "--connect", endpoint, "--colour", "yellow",
                                               "--label", "first", "--stand-by", "w"])
    assert watcher.event("attached").label == "first"
    kill(world)
    world = start_world(procs, RUN, endpoint)  # the orders go through it (the peers' links are the world's)
    watcher.wait_world()

    refused = order(session, "w", ["--run", RUN, "--colour", "purple"])
    assert isinstance(refused, m.Failed) and "purple" in refused.reason
    other_run = order(session, "w", ["--run", "another", "--colour", "blue"])
    assert isinstance(other_run, m.Failed) and "'another'" in other_run.reason
    time.sleep(0.5)
    assert worker.process.poll() is None  # it waits on, and has not joined the new world by itself
    assert watcher.events.empty()
    assert isinstance(order(session, "w", ["--run", RUN, "--colour", "blue", "--label", "second"]), m.Done)
    attached = watcher.event("attached")
    assert (attached.label, attached.colour, attached.agent) == ("second", 1, 0)
    assert worker.process.poll() is None

    kill(world)  # and again: a rejoined worker stands by when its world goes
    start_world(procs, RUN, endpoint)
    watcher.wait_world()
    time.sleep(ORPHANED_AFTER + 1)  # with its orchestrator there, a worker waits longer than ORPHANED_AFTER
    assert worker.process.poll() is None
    assert isinstance(order(session, "w", ["--run", RUN, "--colour", "yellow", "--label", "third"]), m.Done)
    assert watcher.event("attached").label == "third"

    token.undeclare()  # no orchestrator any more: once the world goes, the worker does not wait long
    watcher.control("shutdown")
    assert worker.process.wait(10) == 0  # stopped by its world: not a world gone
    log = worker.log.read_text()
    assert "standing by as w" in log and "stopped by the world" in log


def test_a_worker_standing_by_with_no_orchestrator_exits(procs, endpoint, session):
    watcher = Watcher(session, RUN)
    world = start_world(procs, RUN, endpoint)
    watcher.wait_world()
    worker = procs.start("w", "agent_worker", ["--run", RUN, "--connect", endpoint, "--colour", "yellow",
                                               "--stand-by", "w"])
    watcher.event("attached")
    kill(world)
    gone = time.monotonic()
    assert worker.process.wait(ORPHANED_AFTER + 10) == 1
    assert ORPHANED_AFTER <= time.monotonic() - gone
    assert "no order to rejoin came" in worker.log.read_text()


def runtime_on(endpoint: str, run_dir, **options) -> ZenohRuntime:
    """A runtime of the run on `endpoint`, retried while the world before it still holds the port."""
    for attempt in range(5):
        try:
            return ZenohRuntime("handover", 1, Rules(), run_dir, endpoint, **options)
        except RuntimeFailure:
            if attempt == 4:
                raise
            time.sleep(1.0)


def test_a_worker_handed_over_and_not_yet_given_an_agent_is_handed_over_again_by_a_second_death(tmp_path):
    """A death while the restarted runtime is still giving the survivors their agents: those not
    told yet stand by on, and the next runtime gives them their agents (no new process)."""
    endpoint = free_loopback_endpoint()
    first = runtime_on(endpoint, tmp_path)
    first.configure(6, 6, [0, 1])
    first.add_agent(0, LearnerSpec("olpomdp"))
    spare = first.stand_down()
    assert len(spare) == 1 and spare[0].process.poll() is None
    second = runtime_on(endpoint, tmp_path, secret=first.secret, standing_by=spare, labels_from=first.launched)
    again = second.stand_down()  # died before it told the worker anything
    assert again == spare and spare[0].process.poll() is None
    third = runtime_on(endpoint, tmp_path, secret=first.secret, standing_by=again, labels_from=second.launched)
    try:
        third.configure(6, 6, [0, 1])
        assert third.add_agent(0, LearnerSpec("olpomdp")) == 0
        assert sorted(c.name for c in third.processes.children) == ["agent-handover-0", "world"]  # no new worker
        assert third.run_try(20, None).shape == (1, 20)
    finally:
        third.close()
    assert spare[0].process.wait(10) == 0
    assert spare[0].log.read_text().count("standing by as") == 1  # through both deaths, then it played
