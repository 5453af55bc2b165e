"""The two backends give one run: `igrl train` on the compiled kernels, and `igrl train` and
`igrl run` (a world service and a worker per agent, all on the numpy twins, IGRL_PURE_PYTHON=1)
end with the same parameters bit for bit and the same learning curve, through a curriculum that
grows its group by cloning."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from protocol.session import free_loopback_endpoint

pytest.importorskip("world_service._kernel", reason="the compiled kernels are not built")
pytest.importorskip("agent_worker._tabular", reason="the compiled kernels are not built")
# Held fast by tests/world_service/test_kernel_twin.py and tests/agent_worker/test_tabular_twin.py (each twin
# against its kernel, bit for bit), which `make test` also runs on the twins.
pytestmark = pytest.mark.slow

IGRL = str(Path(sys.executable).with_name("igrl"))
GROWING = ("[[experiment]]\nticks=6\ntries=60\nmap='''\n......\n.YybB.\n......\n'''\n"
           "[[experiment]]\nticks=100\ntries=6\nrandom={width=8,height=8}\n"
           "[[experiment]]\nticks=100\ntries=6\nrandom={width=8,height=8}\nagents=4\ncubes=4\n")


def igrl(command: str, tmp_path: Path, name: str, pure: bool, *more: str) -> tuple[np.ndarray, list]:
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(GROWING)
    out, curve = tmp_path / f"{name}.npz", tmp_path / f"{name}.json"
    env = dict(os.environ, IGRL_PURE_PYTHON="1" if pure else "0")
    subprocess.run([IGRL, command, "--curriculum", str(curriculum), "--seed", "3", "--batch", "3", "--window", "100",
                    "--out", str(out), "--curve-out", str(curve), "--quiet", *more], env=env, check=True, timeout=300)
    return params.load(out).theta, json.loads(curve.read_text())["curve"]


def test_train_and_run_on_the_numpy_twins_end_as_train_on_the_kernels(tmp_path):
    theta, curve = igrl("train", tmp_path, "compiled", False)
    assert np.abs(theta).sum() > 0
    for name, command, more in (("pure-train", "train", ()),
                                ("pure-run", "run", ("--listen", free_loopback_endpoint()))):
        other, other_curve = igrl(command, tmp_path, name, True, *more)
        assert np.array_equal(theta, other), name
        assert curve == other_curve, name
