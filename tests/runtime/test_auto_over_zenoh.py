"""The automatic curriculum over world and worker processes: the same starts, chosen from the
same measured success, and bit-identical parameters as in-process, growth by cloning included."""

from __future__ import annotations

import numpy as np

from orchestrator.curriculum import parse_curriculum
from orchestrator.training import RunConfig, train_in_process
from tests.runtime.test_two_modes import assert_same, zenoh_run


def test_an_automatic_curriculum_gives_the_in_process_run(tmp_path):
    curriculum = parse_curriculum({"experiment": [
        {"ticks": 20, "tries": 14, "auto": {"width": 8, "height": 8, "tries_per_start": 2}, "agents": 2, "cubes": 2},
        {"ticks": 50, "tries": 2, "random": {"width": 8, "height": 8}, "agents": 4, "cubes": 4}]}, "small")
    config = RunConfig(curriculum, seed=5, batch=2, window=40)
    inprocess = train_in_process(config)
    over_zenoh = zenoh_run(config, tmp_path, "auto")
    assert_same(inprocess, over_zenoh)
    assert over_zenoh.auto == inprocess.auto and len(inprocess.auto[0]) == 7
    assert np.array_equal(inprocess.tables.colours, [1, 0, 0, 1])  # seed 5: its first start has blue first
