"""`igrl run --tensorboard`: the scalars of a run over processes (real ones, zenoh on loopback)
are those of `igrl train` for the same job, but for the ticks per second; its curve is drawn too."""

from __future__ import annotations

import pytest

from protocol.session import free_loopback_endpoint
from tests.orchestrator.event_files import scalars
from tests.orchestrator.igrl_process import igrl


@pytest.mark.slow  # held fast by tests/orchestrator/test_tracking.py (train's scalars; run reports by the same job)
def test_run_writes_the_scalars_and_picture_of_train(tmp_path):
    job = ["--ticks", 400, "--try-ticks", 100, "--size", 6, "--agents", 4, "--cubes", 4, "--batch", 2, "--window",
           100, "--seed", 3, "--quiet"]
    igrl("train", *job, "--out", tmp_path / "t.npz", "--tensorboard", tmp_path / "train")
    igrl("run", *job, "--out", tmp_path / "r.npz", "--tensorboard", tmp_path / "run", "--run-id", "tracked",
         "--listen", free_loopback_endpoint(), "--curve-out", tmp_path / "r.json")
    trained, ran = scalars(tmp_path / "train"), scalars(tmp_path / "run")
    assert [step for step, _ in ran["efficiency"]] == [100, 200, 300, 400]
    for tag in ("efficiency", "fusions", "agents"):
        assert ran[tag] == trained[tag], tag
    assert all(value > 0 for _, value in ran["ticks_per_second"])
    assert (tmp_path / "r.png").is_file()
