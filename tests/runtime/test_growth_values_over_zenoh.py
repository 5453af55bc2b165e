"""Growth by cloning, `--start` and policy set/get over real processes, checked on the tables
themselves against the documented rules (docs/curriculum.md "Growing the group", docs/runtime.md,
docs/protocol.md "Policies"), not only against the in-process run, which shares
orchestrator/training.py and so any mistake in it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from agent_worker import params
from orchestrator.training import RunConfig, run_curriculum
from orchestrator.zenoh_runtime import ZenohRuntime
from protocol import messages as m
from protocol.keys import Keys
from protocol.session import ask, free_loopback_endpoint
from tests.orchestrator import growth_watch as gw
from tests.runtime.conftest import Watcher, start_worker, start_world
from world_service.rules import alternating_colours

IGRL = Path(sys.executable).with_name("igrl")


def test_over_zenoh_a_grown_agent_starts_from_its_sources_table_at_the_growth(tmp_path: Path) -> None:
    """docs/curriculum.md, "Growing the group", with one worker process per agent: each new
    worker's tables, asked of it right after it joined (policy_get), are those of the (j mod
    n_c)-th agent of its colour, as asked of that agent's worker at the growth, world by world;
    the first four started from a params file by colour (`igrl run --start`); two growths, 4 -> 7 -> 10,
    in two worlds."""
    start = gw.distinct_start([0, 1, 0, 1], replicas=2)
    config = RunConfig(gw.growing(), seed=22, batch=2, start=start, window=60)
    runtime = ZenohRuntime("grow", config.seed, config.rules, tmp_path, free_loopback_endpoint(), batch=config.batch)
    try:
        watched = gw.Watched(runtime)
        result = run_curriculum(config, watched)
    finally:
        runtime.close()
    gw.assert_started_from(watched, result, start)
    gw.assert_grown_by_the_rule(watched, result, growths=2)
    assert all(gw.learned_since_start(watched, agent) for agent in range(4))  # the tick of the copy matters
    for new in watched.added[4:]:  # what the orchestrator handed each clone's worker (docs/runtime.md, starts/),
        # in a file named by the worker's label, RUN-<n> for the n-th started here (= the agent id in this run)
        handed = params.load(tmp_path / "starts" / f"grow-{new.agent}.npz")
        assert np.array_equal(handed.theta[:, 0], new.table) and handed.meta["lineage"] == new.lineage


def test_igrl_run_start_and_growth_with_frozen_learners_write_the_documented_tables(tmp_path: Path) -> None:
    """`igrl run --start P --learner frozen` over a curriculum that grows 4 -> 7: the params
    file and every worker's checkpoint hold each first agent's colour table from P by rank
    (world b: replica b mod R), and each grown agent its source's (docs/curriculum.md)."""
    start = gw.distinct_start([1, 0, 0, 1], replicas=2, seed=13, source=str(tmp_path / "start.npz"))
    params.save(start.source, start)
    (tmp_path / "c.toml").write_text(gw.GROWING_TOML)
    out = tmp_path / "out.npz"
    proc = subprocess.run([str(IGRL), "run", "--curriculum", str(tmp_path / "c.toml"), "--start", start.source,
                           "--learner", "frozen", "--batch", "3", "--seed", "2", "--out", str(out), "--quiet",
                           "--run-id", "frozen", "--listen", free_loopback_endpoint()],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    expected = gw.expected_grown(gw.expected_from_start(start, alternating_colours(4), 3), alternating_colours(4),
                              alternating_colours(7))
    written = params.load(out)
    for agent in range(7):
        assert np.array_equal(written.theta[:, agent], expected[:, agent]), f"agent {agent}"
        worker = params.load(tmp_path / "out.npz.run" / "agents" / f"agent-{agent}.npz")
        assert np.array_equal(worker.theta[:, 0], expected[:, agent]), f"worker of agent {agent}"
    lineage = [a["lineage"] for a in written.meta["agents"]]
    assert lineage[:4] == [{"started_from": start.source}] * 4
    assert [x["cloned_from"] for x in lineage[4:]] == [0, 1, 2]


def test_policy_set_then_policy_get_returns_exactly_what_was_set(procs, session, endpoint, tmp_path) -> None:
    """docs/protocol.md, "Policies": `policy_set` of B tables replaces one per world, of one
    table with a `world` that world's only, of one table without `world` every world's; a
    `policy_get` then returns exactly those tables (float64, bit for bit) and the lineage set;
    a k that is neither 1 nor B, or several tables for one world, is refused and changes nothing;
    the checkpoint holds the last; `origin` still returns the tables the agent joined with."""
    run, batch = "setget", 3
    start_world(procs, run, endpoint, "--batch", str(batch))
    watcher = Watcher(session, run)
    watcher.wait_world()
    joined_with = np.random.default_rng(3).normal(size=(batch, 256, 4))
    params.save(tmp_path / "start.npz", params.PolicyTables(joined_with[:, None], [1]))
    worker = start_worker(procs, run, endpoint, "blue", "w", "--checkpoint", str(tmp_path / "w.npz"),
                          "--params", str(tmp_path / "start.npz"))
    agent = watcher.event("attached").agent
    key = Keys(run).policy(agent)

    def request(message: m.Message) -> m.Message:
        answer = ask(session, key, m.encode(message), 10.0)
        assert answer is not None, "the worker did not answer"
        return m.decode(answer, m.Policy, m.Done, m.Failed)

    def get(world: int | None = None) -> m.Policy:
        reply = request(m.PolicyGet(world))
        assert isinstance(reply, m.Policy) and reply.agent == agent and reply.world == world, reply
        return reply

    rng = np.random.default_rng(17)
    tables = rng.normal(size=(batch, 256, 4)) * 10.0 ** rng.integers(-300, 300, size=(batch, 256, 4))
    done = request(m.PolicySet([batch, 256, 4], m.policy_bytes(tables), {"cloned_from": 9, "note": "one per world"}))
    assert isinstance(done, m.Done) and done.op == "policy_set" and done.result == {"agent": agent}, done
    got = get()
    assert got.shape == [batch, 256, 4] and np.array_equal(got.tables(), tables)
    assert got.tables().tobytes() == tables.astype("<f8").tobytes()
    assert got.lineage == {"cloned_from": 9, "note": "one per world"}

    one = rng.normal(size=(1, 256, 4))
    assert isinstance(request(m.PolicySet([1, 256, 4], m.policy_bytes(one), {"world": 1}, 1)), m.Done)
    tables[1] = one[0]
    assert np.array_equal(get().tables(), tables)
    for world in range(batch):
        assert get(world).shape == [1, 256, 4] and np.array_equal(get(world).tables()[0], tables[world])
    for message in (m.PolicyGet(batch), m.PolicySet([1, 256, 4], m.policy_bytes(one), {}, batch)):
        assert isinstance(request(message), m.Failed)  # worlds are 0..batch - 1

    refused = request(m.PolicySet([2, 256, 4], m.policy_bytes(rng.normal(size=(2, 256, 4))), {}))
    assert isinstance(refused, m.Failed) and np.array_equal(get().tables(), tables)
    several = request(m.PolicySet([batch, 256, 4], m.policy_bytes(rng.normal(size=(batch, 256, 4))), {}, 1))
    assert isinstance(several, m.Failed) and "one table for world 1" in several.reason
    assert np.array_equal(get().tables(), tables)
    origin = request(m.PolicyGet(None, origin=True))
    assert isinstance(origin, m.Policy) and np.array_equal(origin.tables(), joined_with)

    every = rng.normal(size=(1, 256, 4))
    assert isinstance(request(m.PolicySet([1, 256, 4], m.policy_bytes(every), {"all": True})), m.Done)
    assert np.array_equal(get().tables(), np.repeat(every, batch, axis=0)) and get().lineage == {"all": True}

    watcher.control("shutdown")
    assert worker.process.wait(15) == 0
    saved = params.load(tmp_path / "w.npz")
    assert np.array_equal(saved.theta[:, 0], np.repeat(every, batch, axis=0))
    assert saved.meta["agents"][0]["lineage"] == {"all": True}
