"""What `igrl replay` takes from a run's journal (orchestrator.replay.hand_changes): agents
attached by hand with the tables they joined with and ids given up, in order; those that came
in after the checkpoint a death rewound to are left out, as the rewound run lost them; an agent
attached by hand that left carries when (and its last tick acted), unless a rewind lost the
leave; a journal that does not say its last tick acted is refused."""

from __future__ import annotations

import numpy as np
import pytest

from agent_worker import params
from agent_worker.params import PolicyTables
from agent_worker.registry import LearnerSpec
from orchestrator.journal import Journal
from orchestrator.replay import Change, ReplayError, ReplayRuntime, hand_changes
from world_service.rules import Rules

LEARNER = {"name": "olpomdp", "config": {"alpha": 0.1, "beta": 0.9}}


def attached(journal: Journal, run_dir, agent: int, tick: int, by: str = "hand") -> None:
    tables = f"attached/agent-{agent}.npz"
    (run_dir / "attached").mkdir(exist_ok=True)
    params.save(run_dir / tables, PolicyTables(np.full((2, 1, 256, 4), float(agent)), [1], {}))
    journal.write("attached", agent=agent, colour=1, tick=tick, by=by, label=f"l{agent}", learner=LEARNER,
                  lineage={"cloned_from": 0}, tables=tables)


def test_changes_in_order_and_those_lost_to_a_rewind_left_out(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    journal.write("start", run="r", seed=1, batch=2)
    journal.write("attached", agent=0, colour=0, tick=0, by="orchestrator", label="r-0", lineage={})
    attached(journal, tmp_path, 1, 100)
    journal.write("expired", agent=2, colour=0, tick=150, by="hand", label="never")
    attached(journal, tmp_path, 3, 200)  # at the try start after the checkpoint the run rewinds to: lost
    attached(journal, tmp_path, 4, 300)
    journal.write("died", process="world", how="was killed by signal 9", rewound_to=200)
    journal.write("start", run="r", seed=1, batch=2)
    attached(journal, tmp_path, 3, 250)  # after the rewind, another agent took id 3
    changes = hand_changes(tmp_path)
    assert [(c.agent, c.tick, c.tables is None) for c in changes] == [(1, 100, False), (2, 150, True), (3, 250, False)]
    assert changes[0].learner.as_dict() == LEARNER and (changes[0].tables == 1.0).all()
    assert changes[0].tables.shape == (2, 256, 4)


def test_an_agent_attached_by_hand_that_left_carries_when(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    attached(journal, tmp_path, 1, 100)
    attached(journal, tmp_path, 2, 100)
    journal.write("left", agent=1, colour=1, tick=400, by="hand", label="l1", reason="its worker is gone", acted=398)
    journal.write("detached", agent=2, colour=1, tick=500, by="hand", label="l2", reason="missed 3 deadlines in a row",
                  acted=496)
    one, two = hand_changes(tmp_path)
    assert (one.agent, one.left_at, one.acted, two.agent, two.left_at, two.acted) == (1, 400, 398, 2, 500, 496)
    assert [t for t in range(395, 402) if one.silent_at(t)] == [399]  # in the world without acting, then out
    assert [t for t in range(490, 505) if two.silent_at(t)] == [497, 498, 499]


def test_a_leave_the_rewind_lost_is_left_out_and_one_before_the_checkpoint_kept(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    for agent in (1, 2, 3, 4):
        attached(journal, tmp_path, agent, 100)
    leaves = {1: (150, 149), 2: (200, 199), 3: (200, 197), 4: (260, 259)}  # agent -> (tick, acted)
    for agent, (tick, acted) in leaves.items():
        journal.write("left", agent=agent, colour=1, tick=tick, by="hand", label=f"l{agent}", acted=acted)
    journal.write("died", process="world", how="was killed by signal 9", rewound_to=200)
    changes = {c.agent: c.left_at for c in hand_changes(tmp_path)}
    # before the checkpoint; at it but after the try ended (it acted in the try's last tick: the
    # checkpoint held it); as the try ended (the checkpoint did not hold it); after it
    assert changes == {1: 150, 2: None, 3: 200, 4: None}


def test_the_orchestrators_own_agents_leaving_is_the_curriculums_not_a_change(tmp_path):
    """A curriculum whose group shrinks: the orchestrator removes agents itself (a replay's
    curriculum does the same), so their leaving is no change of the journal's to replay."""
    journal = Journal(tmp_path / "journal.jsonl")
    attached(journal, tmp_path, 1, 100)
    journal.write("detached", agent=0, colour=0, tick=300, by="orchestrator", label="r-0",
                  reason="removed by the orchestrator")
    journal.write("detached", agent=2, colour=0, tick=300, by="orchestrator", label="r-2",
                  reason="removed by the orchestrator")
    (hand,) = hand_changes(tmp_path)
    assert (hand.agent, hand.left_at) == (1, None)


def test_a_leave_without_its_last_tick_acted_is_refused(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    attached(journal, tmp_path, 1, 100)
    journal.write("left", agent=1, colour=1, tick=400, by="hand", label="l1", reason="its worker is gone")
    with pytest.raises(ReplayError, match="left at tick 400, and the journal does not say its last tick acted"):
        hand_changes(tmp_path)


def test_a_hand_agent_whose_tables_were_not_saved_is_refused(tmp_path):
    Journal(tmp_path / "journal.jsonl").write("attached", agent=1, colour=1, tick=5, by="hand", label="x",
                                              tables=None)
    with pytest.raises(ReplayError, match="could ask for its tables"):
        hand_changes(tmp_path)


def test_the_replay_plays_a_hand_agent_to_its_last_tick_acted_then_lets_it_stand_then_takes_it_out():
    """Agent 1 came in at tick 0, acted last at tick 17 and was out of the world at the boundary
    of tick 20: in the replay it moves up to tick 17, stands on its cell at ticks 18 and 19, and
    is gone once tick 20 is played."""
    spec = LearnerSpec.from_dict(LEARNER)
    going = Change(agent=1, colour=1, tick=0, learner=spec, tables=np.zeros((1, 256, 4)), left_at=20, acted=17)
    runtime = ReplayRuntime([11], Rules(), [going])
    runtime.configure(8, 8, [0, 1])
    runtime.add_agent(0, spec)
    cells, present = [], []
    for tick in range(30):
        if tick == 0:
            runtime.run_try(1, None)  # the try starts: agent 1 is taken in, tick 0 played
            assert list(runtime.agents) == [0, 1]
        else:
            runtime.tick_once()
        cells.append(int(runtime.world.agent_cell[0, 1]))
        present.append(bool(runtime.world.agent_present[1]))
    assert present == [True] * 20 + [False] * 10  # present up to tick 19, out with tick 20
    assert cells[17] == cells[18] == cells[19]  # standing, without acting
    assert len(set(cells[:18])) > 1  # it did move while it acted (uniform policy, 18 ticks)
    assert list(runtime.agents) == [0]
    runtime.close()


def test_a_run_folder_without_a_journal_has_no_changes_by_hand(tmp_path):
    """A run no agent joined by hand and no death rewound may have written no journal at all."""
    assert Journal(tmp_path / "journal.jsonl").read() == [] and hand_changes(tmp_path) == []
