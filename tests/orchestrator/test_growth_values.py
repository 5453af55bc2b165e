"""Growth by cloning and `--start`, checked on the tables themselves in the in-process
runtime: the values a new agent starts from against the documented rule (docs/curriculum.md,
"Growing the group"; docs/cli.md and docs/results.md for `--start`), not only against the
other runtime, which shares orchestrator/training.py and so any mistake in it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from agent_worker import params
from orchestrator.inprocess import InProcessRuntime
from orchestrator.replay import Change, ReplayRuntime
from orchestrator.training import RunConfig, run_curriculum, train_in_process
from protocol.seeds import world_seeds
from tests.orchestrator import growth_watch as gw
from world_service.rules import alternating_colours

IGRL = Path(sys.executable).with_name("igrl")


def test_in_process_a_grown_agent_starts_from_its_sources_table_at_the_growth() -> None:
    """docs/curriculum.md, "Growing the group": the j-th agent of colour c copies the
    (j mod n_c)-th agent of colour c present before the growth, as learned at that tick, in
    every world (two growths, 4 -> 7 -> 10, three worlds); the first four start from a params
    file of one table per agent and world, by colour (RunConfig.start, `--start`)."""
    start = gw.distinct_start([0, 1, 0, 1], replicas=3)
    config = RunConfig(gw.growing(), seed=21, batch=3, start=start, window=60)
    watched = gw.Watched(InProcessRuntime(world_seeds(config.seed, config.batch)))
    result = run_curriculum(config, watched)
    gw.assert_started_from(watched, result, start)
    gw.assert_grown_by_the_rule(watched, result, growths=2)
    assert all(gw.learned_since_start(watched, agent) for agent in range(4))  # the tick of the copy matters
    assert np.array_equal(result.tables.theta, train_in_process(config).tables.theta)  # watching changed nothing


def test_an_agent_the_world_took_in_by_itself_is_saved_as_attached_by_hand() -> None:
    """docs/runtime.md: the run's tables hold every agent present at the end, with its lineage;
    one the orchestrator did not add (attached by hand; here taken in at tick 0, ahead of the
    run's first agent) has the lineage `{"attached_by": "hand"}`, the others where theirs came from."""
    config = RunConfig(gw.growing(tenth=False), seed=3, batch=2, window=60)
    hand = Change(0, 1, 0, config.learner, np.full((2, 256, 4), 0.5))
    result = run_curriculum(config, ReplayRuntime(world_seeds(config.seed, config.batch), config.rules, [hand]))
    agents = result.tables.meta["agents"]
    assert (agents[0]["id"], agents[0]["colour"], agents[0]["lineage"]) == (0, 1, {"attached_by": "hand"})
    assert all(a["lineage"] != {"attached_by": "hand"} for a in agents[1:]) and len(agents) > 4


def test_in_process_start_gives_each_agent_its_colours_table_by_rank() -> None:
    """RunConfig.start / `--start`: agent i of colour c takes the (j mod n_c)-th table of colour
    c in the file (j its rank among the agents of c), world b the file's replica b mod R; with
    more worlds than replicas and more agents of a colour than the file has."""
    start = gw.distinct_start([1, 0, 0], replicas=2, seed=8)  # one blue, then two yellow
    curriculum = gw.growing(tenth=False)
    config = RunConfig(curriculum, seed=4, batch=3, start=start, window=60)
    watched = gw.Watched(InProcessRuntime(world_seeds(config.seed, config.batch)))
    result = run_curriculum(config, watched)
    gw.assert_started_from(watched, result, start)
    expected = gw.expected_from_start(start, alternating_colours(4), 3)
    assert not np.array_equal(expected[0, 0], expected[0, 2]) and np.array_equal(expected[0, 1], expected[0, 3])


def test_igrl_train_start_and_growth_with_frozen_learners_write_the_documented_tables(tmp_path: Path) -> None:
    """`igrl train --start P --learner frozen` over a curriculum that grows 4 -> 7: the file it
    writes holds, for every world, each first agent's colour table from P by rank, and each
    grown agent its source's (docs/curriculum.md; frozen learners keep the tables they start
    from, so the end shows the start)."""
    start = gw.distinct_start([1, 0, 0, 1], replicas=2, seed=13, source=str(tmp_path / "start.npz"))
    params.save(start.source, start)
    (tmp_path / "c.toml").write_text(gw.GROWING_TOML)
    out = tmp_path / "out.npz"
    proc = subprocess.run([str(IGRL), "train", "--curriculum", str(tmp_path / "c.toml"), "--start", start.source,
                           "--learner", "frozen", "--batch", "3", "--seed", "2", "--out", str(out), "--json",
                           "--quiet"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["ticks"] == 30
    written = params.load(out)
    initial = gw.expected_from_start(start, alternating_colours(4), 3)
    expected = gw.expected_grown(initial, alternating_colours(4), alternating_colours(7))
    assert written.theta.shape == expected.shape
    for agent in range(7):
        assert np.array_equal(written.theta[:, agent], expected[:, agent]), f"agent {agent}"
    lineage = [a["lineage"] for a in written.meta["agents"]]
    assert lineage[:4] == [{"started_from": start.source}] * 4
    assert [x["cloned_from"] for x in lineage[4:]] == [0, 1, 2] and {x["at_tick"] for x in lineage[4:]} == {20}
