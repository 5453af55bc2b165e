"""orchestrator.api.run: a job over a world service and worker processes (real ones, zenoh on
loopback) from Python, with the tables of the same job in-process."""

from __future__ import annotations

import socket
from dataclasses import replace

import numpy as np
import pytest

from orchestrator import api
from protocol import secret as run_secret
from protocol.session import DEFAULT_ENDPOINT
from tests.helpers import workers_ends


@pytest.mark.parametrize("local_link", [True, False])
def test_run_over_processes_gives_the_tables_of_train(tmp_path, endpoint, local_link):
    job = api.TrainConfig(ticks=300, try_ticks=100, width=6, height=6, batch=2, seed=4, window=100,
                          out=tmp_path / "run.npz")
    heard = []

    class Listening(api.Reporter):
        def world_up(self, run_id, endpoint, secret_file, run_dir):
            heard.append((run_id, endpoint, secret_file.is_file(), run_dir))

    ran = api.run(job, api.ZenohConfig(run_id="api", listen=endpoint, local_link=local_link), reporter=Listening())
    trained = api.train(replace(job, out=None))
    assert np.array_equal(ran.tables.theta, trained.tables.theta) and ran.complete
    assert np.array_equal(api.load_params(tmp_path / "run.npz").theta, trained.tables.theta)
    assert heard == [("api", endpoint, True, tmp_path / "run.npz.run")]
    assert ran.summary["runtime"] == "zenoh" and ran.summary["run_dir"] == str(tmp_path / "run.npz.run")
    assert (tmp_path / "run.npz.run" / "logs" / "world.log").is_file()
    transport = "over the local link," if local_link else "over zenoh,"
    ends = workers_ends(tmp_path / "run.npz.run")
    assert len(ends) == 2 and all(transport in line for line in ends), ends


def test_a_run_takes_igrl_secret_and_another_port_when_the_default_one_is_busy(tmp_path, monkeypatch):
    """docs/security.md: a run's secret is IGRL_SECRET when set; docs/runtime.md: without
    --listen a run listens on tcp/127.0.0.1:7447, or on a free port when that one is taken."""
    secret = run_secret.new_secret()
    monkeypatch.setenv(run_secret.VARIABLE, secret)
    heard = []

    class Listening(api.Reporter):
        def world_up(self, run_id, endpoint, secret_file, run_dir):
            heard.append((endpoint, secret_file.read_text().strip()))

    with socket.socket() as busy:
        try:
            busy.bind(("127.0.0.1", 7447))
            busy.listen()
        except OSError:
            pass  # taken already, by someone else: busy all the same
        job = api.TrainConfig(ticks=200, try_ticks=100, width=6, height=6, batch=1, seed=4, out=tmp_path / "p.npz")
        assert api.run(job, api.ZenohConfig(run_id="busy"), reporter=Listening()).complete
    ((endpoint, used),) = heard
    assert endpoint.startswith("tcp/127.0.0.1:") and endpoint != DEFAULT_ENDPOINT and used == secret
