"""The world service over B worlds with real processes: third-party clients of the documented
protocol (one world and B worlds), clear refusals for clients of another batch or version,
junk on the batched keys, and an agent attached by hand into a batched `igrl run`."""

from __future__ import annotations

import time

import numpy as np
import pytest

from agent_worker import params
from protocol import messages as m
from tests.runtime.conftest import Watcher, run_with_an_attach, start_world


def raw_client(procs, name: str, run: str, endpoint: str, *args: int):
    return procs.start(name, "tests.runtime.raw_client", [run, endpoint, *map(str, args)])


def outcome(procs, child, timeout: float = 60.0) -> str:
    child.process.wait(timeout)
    return (procs.log_dir / f"{child.name}.log").read_text().strip().splitlines()[-1]


@pytest.mark.parametrize("batch", [1, 4])
def test_a_client_written_from_the_protocol_page_plays(procs, session, endpoint, batch):
    run = f"raw{batch}"
    start_world(procs, run, endpoint, "--batch", str(batch), "--free-run", "20")
    Watcher(session, run).wait_world()
    client = raw_client(procs, "raw", run, endpoint, 50, batch)
    assert outcome(procs, client) == "played 50"


@pytest.mark.parametrize("batch", [1, 4])
def test_an_answer_sent_twice_is_stale_and_the_world_plays_on(procs, session, endpoint, batch):
    """The copies of an answer already taken, while the world still waits for another agent's,
    are rejected as `stale` (section 8); they once crashed the world of a batch, comparing the
    answer's array with the awaited marker."""
    run = f"twice{batch}"
    start_world(procs, run, endpoint, "--batch", str(batch), "--free-run", "20")
    watcher = Watcher(session, run)
    watcher.wait_world()
    slow = raw_client(procs, "slow", run, endpoint, 20, batch, 2, 1, 30)  # answers 30 ms after each tick
    watcher.event("attached")
    twice = raw_client(procs, "twice", run, endpoint, 100, batch, 2, 3)  # its first ticks wait for the slow one
    assert outcome(procs, twice) == "played 100" and outcome(procs, slow) == "played 20"
    rejected = watcher.control("status")["rejections"]
    assert rejected.get("stale", 0) + rejected.get("agent", 0) >= 200  # 2 copies of 100 answers (or more), stale
    # or, once the client has left, from no attached agent
    watcher.control("shutdown")


def test_clients_of_another_batch_or_version_are_refused_with_the_reason(procs, session, endpoint):
    run = "refusals"
    start_world(procs, run, endpoint, "--batch", "4")
    Watcher(session, run).wait_world()
    one = outcome(procs, raw_client(procs, "one", run, endpoint, 10, 1))
    assert one.startswith("refused") and "plays 4 worlds" in one and "batch = 4" in one
    old = outcome(procs, raw_client(procs, "old", run, endpoint, 10, 4, 1))
    assert old.startswith("error") and "version 1" in old and "2" in old


def test_junk_on_a_batched_world_is_rejected_and_counted(procs, session, endpoint):
    run = "junkb"
    start_world(procs, run, endpoint, "--batch", "3", "--free-run", "30")
    watcher = Watcher(session, run)
    watcher.wait_world()
    client = raw_client(procs, "raw", run, endpoint, 200, 3)
    watcher.event("attached")
    sprayer = procs.start("junk", "tests.runtime.junk", [run, endpoint, "1.0"])
    sprayer.process.wait(30)
    assert outcome(procs, client) == "played 200"  # the real agent played on through the junk
    rejected = watcher.control("status")["rejections"]
    assert sum(rejected.values()) > 1000 and rejected.get("type", 0) > 0  # scalar actions on a batched world
    watcher.control("shutdown")


@pytest.mark.slow  # held fast by test_services (igrl attach --copy-from) and test_growth_values_over_zenoh (a
# clone's table in every world of a batch)
def test_igrl_attach_into_a_batched_run_plays_every_world_with_the_sources_tables(tmp_path):
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=50\ntries=400\nrandom={width=8,height=8}\n")
    out = tmp_path / "run.npz"
    _, attach = run_with_an_attach(["--curriculum", str(curriculum), "--seed", "3", "--batch", "4"], "attachb", out,
                                   ["--colour", "blue", "--copy-from", "1",
                                    "--checkpoint", str(tmp_path / "extra.npz")],
                                   timeout=120)
    assert attach.returncode == 0 and "stopped by the world" in attach.stderr, attach.stderr
    extra = params.load(tmp_path / "extra.npz")
    assert extra.theta.shape == (4, 1, 256, 4) and extra.meta["ticks_acted"] > 0
    assert extra.meta["agents"][0]["lineage"]["cloned_from"] == 1
    final = params.load(out)
    assert final.theta.shape[:2] == (4, 3) and sorted(final.colours.tolist()) == [0, 1, 1]
    assert not np.array_equal(extra.theta[0], extra.theta[1])  # one table per world, each learning on its own


@pytest.mark.parametrize("op, args", [
    ("configure", {"width": True, "height": 5, "cubes": [0, 1]}), ("configure", {"width": 2, "height": 5, "cubes": []}),
    ("configure", {"width": 5, "height": 5, "cubes": [2]}), ("configure", {"width": 5, "height": 5, "cubes": [],
                                                                           "tick": -5}),
    ("configure", {"width": 3, "height": 3, "cubes": [0, 1, 0, 1]}), ("try", {"ticks": True}), ("try", {"ticks": 0}),
    ("try", {"ticks": 5, "map": "Yb\n"}), ("try", {"ticks": 5, "place": 1}), ("view", {"on": 1}),
    ("try", {"ticks": 5, "map": "......\n.yb...\n......\n"}),  # a map of another size than the world's 8x8
    ("try", {"ticks": 5, "map": "........\n.yy.....\n" + "........\n" * 6}),  # 2 yellow cubes, the world 1
    ("try", {"ticks": 5, "map": "........\n.y......\n" + "........\n" * 6}),  # no blue cube, the world 1
    ("remove", {"agent": "0"}),
])
def test_control_arguments_are_checked_strictly_and_counted(procs, session, endpoint, op, args):
    run = "strict"
    start_world(procs, run, endpoint)
    watcher = Watcher(session, run)
    watcher.wait_world()
    for reply in session.get(watcher.keys.control, payload=m.encode(m.Control(op, args)), timeout=10):
        answer = m.decode(reply.ok.payload.to_bytes(), m.Done, m.Failed)
    assert isinstance(answer, m.Failed) and answer.reason.startswith("field"), answer
    status = watcher.control("status")
    assert status["rejections"] == {"field": 1} and status["tick"] == 0


def test_at_most_64_workers_are_expected_and_a_try_is_as_long_as_its_reply_can_carry(procs, session, endpoint):
    """docs/protocol.md, control: `expect` at most 64 at once; a `try`'s reply carries its B x
    ticks fusion counts (4 bytes each) in at most 2**26 bytes, so at B = 16 it is at most 2**20
    ticks long."""
    run = "limits"
    start_world(procs, run, endpoint, "--batch", "16")
    watcher = Watcher(session, run)
    watcher.wait_world()

    def refused(op: str, **args) -> str:
        (reply,) = session.get(watcher.keys.control, payload=m.encode(m.Control(op, args)), timeout=10)
        answer = m.decode(reply.ok.payload.to_bytes(), m.Done, m.Failed)
        assert isinstance(answer, m.Failed), (op, args, answer)
        return answer.reason

    for i in range(64):
        watcher.control("expect", label=f"coming-{i}")
    assert "64 workers are expected already" in refused("expect", label="one-too-many")
    assert "ticks" in refused("try", ticks=2**20 + 1)
    status = watcher.control("status")
    assert status["rejections"] == {"field": 2} and status["tick"] == 0


def test_a_join_never_made_ready_gives_its_cell_back_within_two_seconds(procs, session, endpoint):
    run = "pending"
    start_world(procs, run, endpoint, "--width", "3", "--height", "3", "--cubes", "0")
    watcher = Watcher(session, run)
    watcher.wait_world()

    def join():
        reply = next(iter(session.get(watcher.keys.join, payload=m.encode(m.JoinRequest(0, "x")), timeout=5)))
        return m.decode(reply.ok.payload.to_bytes(), m.Welcome, m.Refused)

    assert all(isinstance(join(), m.Welcome) for _ in range(9))  # nine cells, nine welcomes never made ready
    assert isinstance(join(), m.Refused)
    time.sleep(2.0)
    assert isinstance(join(), m.Welcome)  # the cells came back
