"""What `igrl replay` takes from a run's journal (orchestrator.replay.hand_changes): agents
attached by hand with the tables they joined with and ids given up, in order; those that came
in after the checkpoint a death rewound to are left out, as the rewound run lost them; an agent
attached by hand that left makes the run one a replay refuses."""

from __future__ import annotations

import numpy as np
import pytest

from agent_worker import params
from agent_worker.params import PolicyTables
from orchestrator.journal import Journal
from orchestrator.replay import ReplayError, hand_changes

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


def test_an_agent_attached_by_hand_that_left_is_refused(tmp_path):
    journal = Journal(tmp_path / "journal.jsonl")
    attached(journal, tmp_path, 1, 100)
    journal.write("left", agent=1, colour=1, tick=400, by="hand", label="l1", reason="its worker is gone")
    with pytest.raises(ReplayError, match="left at tick 400"):
        hand_changes(tmp_path)


def test_a_hand_agent_whose_tables_were_not_saved_is_refused(tmp_path):
    Journal(tmp_path / "journal.jsonl").write("attached", agent=1, colour=1, tick=5, by="hand", label="x",
                                              tables=None)
    with pytest.raises(ReplayError, match="could ask for its tables"):
        hand_changes(tmp_path)
