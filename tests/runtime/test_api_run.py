"""orchestrator.api.run: a job over a world service and worker processes (real ones, zenoh on
loopback) from Python, with the tables of the same job in-process."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from orchestrator import api


def test_run_over_processes_gives_the_tables_of_train(tmp_path, endpoint):
    job = api.TrainConfig(ticks=300, try_ticks=100, width=6, height=6, batch=2, seed=4, window=100,
                          out=tmp_path / "run.npz")
    heard = []

    class Listening(api.Reporter):
        def world_up(self, run_id, endpoint, secret_file, run_dir):
            heard.append((run_id, endpoint, secret_file.is_file(), run_dir))

    ran = api.run(job, api.ZenohConfig(run_id="api", listen=endpoint), reporter=Listening())
    trained = api.train(replace(job, out=None))
    assert np.array_equal(ran.tables.theta, trained.tables.theta) and ran.complete
    assert np.array_equal(api.load_params(tmp_path / "run.npz").theta, trained.tables.theta)
    assert heard == [("api", endpoint, True, tmp_path / "run.npz.run")]
    assert ran.summary["runtime"] == "zenoh" and ran.summary["run_dir"] == str(tmp_path / "run.npz.run")
    assert (tmp_path / "run.npz.run" / "logs" / "world.log").is_file()
