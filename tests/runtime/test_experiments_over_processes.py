"""The paper's experiments over world and worker processes give the numbers of the
in-process runtime: learning runs and measures alike (`--runtime zenoh`)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from orchestrator import experiments as ex
from orchestrator.zenoh_runtime import OverZenoh


@pytest.mark.slow  # its fast twin: test_each_part_of_an_experiment_over_processes_gives_the_in_process_numbers
def test_fig2_quick_over_processes_gives_the_in_process_points(tmp_path):
    igrl = str(Path(sys.executable).with_name("igrl"))
    for runtime in ("in-process", "zenoh"):
        subprocess.run([igrl, "experiment", "fig2", "--quick", "--quiet", "--runtime", runtime,
                        "--out", str(tmp_path / runtime)], check=True, capture_output=True)
    local, remote = (json.loads((tmp_path / r / "results.json").read_text()) for r in ("in-process", "zenoh"))
    assert remote["runtime"] == "zenoh" and local["runtime"] == "in-process"
    assert remote["points"] == local["points"] and len(local["points"]) > 10
    assert (tmp_path / "zenoh" / "processes" / "u0-0" / "logs" / "world.log").is_file()


@pytest.mark.slow  # its fast twin: test_each_part_of_an_experiment_over_processes_gives_the_in_process_numbers
def test_a_table2_cell_over_processes_gives_the_in_process_numbers(tmp_path):
    """Learning 2a2c, growing a group by cloning, measuring fixed and random policies: every
    part of a Table 2 cell over processes."""
    scale = replace(ex.QUICK, cells=((4, 2),), series=6, group_agent_ticks=4000)
    settings = ex.Settings("table2", (3,), scale)
    local = ex.run(settings)
    remote = ex.run(settings, runtimes=OverZenoh(tmp_path))
    assert remote["cells"] == local["cells"]
    learned = [c["mean"] for c in local["cells"] if c["grid"] in ("fixed-2a2c", "learned-in-group")]
    assert all(v > 0 for v in learned)


def test_each_part_of_an_experiment_over_processes_gives_the_in_process_numbers(tmp_path):
    """The fast twin of the two above, at a smaller scale: a group of three starting from copies of
    learned 2a2c tables by colour, learning, then measured fixed, and random policies measured."""
    scale = replace(ex.QUICK, curriculum_scale=50, then_ticks=1000, train_batch=2, series=4, series_ticks=200,
                    try_ticks=500, window=500)
    over = OverZenoh(tmp_path)
    pair = ex.learn_2a2c(3, scale).tables
    group = ex.learn_in_group(3, scale, 3, 2, pair, 1000, 2)
    remote = ex.learn_in_group(3, scale, 3, 2, pair, 1000, 2, runtimes=over)
    assert np.array_equal(group.tables.theta, remote.tables.theta) and group.curve.efficiency == remote.curve.efficiency
    assert group.tables.meta["agents"] == remote.tables.meta["agents"]
    for tables in (group.tables, None):
        assert ex.measure(3, scale, 2, 2, tables) == ex.measure(3, scale, 2, 2, tables, runtimes=over)
