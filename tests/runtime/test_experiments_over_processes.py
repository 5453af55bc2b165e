"""The paper's experiments over world and worker processes give the numbers of the
in-process runtime: learning runs and measures alike (`--runtime zenoh`)."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from orchestrator import experiments as ex
from orchestrator.zenoh_runtime import OverZenoh


def test_fig2_quick_over_processes_gives_the_in_process_points(tmp_path):
    igrl = str(Path(sys.executable).with_name("igrl"))
    for runtime in ("in-process", "zenoh"):
        subprocess.run([igrl, "experiment", "fig2", "--quick", "--quiet", "--runtime", runtime,
                        "--out", str(tmp_path / runtime)], check=True, capture_output=True)
    local, remote = (json.loads((tmp_path / r / "results.json").read_text()) for r in ("in-process", "zenoh"))
    assert remote["runtime"] == "zenoh" and local["runtime"] == "in-process"
    assert remote["points"] == local["points"] and len(local["points"]) > 10
    assert (tmp_path / "zenoh" / "processes" / "u0-0" / "logs" / "world.log").is_file()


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
