"""A run across two hosts over TLS: the world service and the orchestrator in one network
namespace, the workers in another, joined by a veth pair, each process on its own
namespace's address, with certificates made by openssl as docs/runtime.md shows.  The run
ends with the parameters of the same run in-process (what `igrl train` plays).  Peers without
a certificate of the run's authority (none, or one of another authority) get no link, though
they know the run's secret: nothing they send is answered or arrives.  And a peer holding a
worker's own certificate, linked and seeing every real tick, cannot make a worker act on a
forged tick or stop: the run's parameters are still the undisturbed ones.

Where network namespaces cannot be made (no root, no iproute2 or openssl), the test says so
and skips."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from orchestrator.curriculum import load_curriculum
from orchestrator.training import RunConfig, train_in_process
from protocol import secret as run_secret
from tests.runtime import netns
from tests.runtime.tls_run import PORT, RUN

ROOT = Path(__file__).resolve().parents[2]
CURRICULUM = ("[[experiment]]\nticks=6\ntries=40\nmap='''\n......\n.YybB.\n......\n'''\n"
              "[[experiment]]\nticks=100\ntries=100\nrandom={width=8,height=8}\n")
SEED, BATCH = 9, 2
FORGERS = ("nocert", "stranger", "insider")


@pytest.fixture
def hosts():
    why = netns.unavailable()
    if why is None:
        try:
            made = netns.Hosts.make(str(os.getpid())[-6:])
        except subprocess.CalledProcessError as error:
            why = f"ip {' '.join(error.cmd[1:])} failed: {error.stderr.strip()}"
    if why is not None:
        pytest.skip(f"no network namespaces on this machine: {why}")
    try:
        yield made
    finally:
        made.remove()


@pytest.fixture
def pki(tmp_path, hosts) -> Path:
    folder = tmp_path / "pki"
    folder.mkdir()
    netns.authority(folder, "ca")
    netns.authority(folder, "other-ca")
    for name, address, ca in (("world", hosts.address_a, "ca"), ("orchestrator", hosts.address_a, "ca"),
                              ("agent", hosts.address_b, "ca"), ("stranger", hosts.address_b, "other-ca")):
        netns.certificate(folder, name, address, ca)
    return folder


def wait_for(paths: list[Path], processes: list[subprocess.Popen], timeout: float) -> None:
    """Until every path exists; AssertionError, with the stderr of one that exited, if a process ends first."""
    due = time.monotonic() + timeout
    while not all(p.exists() for p in paths):
        for process in processes:
            if process.poll() is not None:
                raise AssertionError(f"{process.args[7]} exited ({process.returncode}): {process.stderr.read()}")
        assert time.monotonic() < due, f"not there within {timeout} s: {[str(p) for p in paths if not p.exists()]}"
        time.sleep(0.05)


def report(forger: subprocess.Popen) -> dict:
    """What a forger that was told to stop printed."""
    out, err = forger.communicate(timeout=30)
    assert forger.returncode == 0, f"{forger.args[7]} exited ({forger.returncode}): {err}"
    return json.loads(out)


def test_a_run_across_two_hosts_over_tls(tmp_path, hosts, pki):
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(CURRICULUM)
    undisturbed = train_in_process(RunConfig(load_curriculum(curriculum), seed=SEED, batch=BATCH, window=100))
    driver = subprocess.Popen([*hosts.inside(hosts.a), sys.executable, "-m", "tests.runtime.tls_run", str(tmp_path),
                               str(curriculum), str(SEED), str(BATCH), hosts.address_a, hosts.b, hosts.address_b],
                              cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    forgers: list[subprocess.Popen] = []
    try:
        wait_for([tmp_path / "run" / "secret"], [driver], 30)
        env = {**os.environ, run_secret.VARIABLE: run_secret.read_file(tmp_path / "run" / "secret")}
        for kind in FORGERS:
            forgers.append(subprocess.Popen(
                [*hosts.inside(hosts.b), sys.executable, "-m", "tests.runtime.tls_forger", kind, str(pki), RUN,
                 str(BATCH), f"tls/{hosts.address_a}:{PORT}", f"tls/{hosts.address_b}:0", str(tmp_path)],
                cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        wait_for([tmp_path / f"ready-{kind}" for kind in FORGERS], [driver, *forgers], 30)
        (tmp_path / "go").touch()  # the run starts with every forger under way
        assert driver.wait(120) == 0, driver.stderr.read()
        (tmp_path / "done").touch()
        reports = {kind: report(forger) for kind, forger in zip(FORGERS, forgers)}
    finally:
        (tmp_path / "done").touch()
        for process in (driver, *forgers):
            if process.poll() is None:
                process.kill()
            process.communicate()
    for kind in ("nocert", "stranger"):
        assert reports[kind]["forged"] > 0 and reports[kind]["answered"] == [] and not reports[kind]["linked"], kind
    insider = reports["insider"]
    assert insider["linked"] and insider["seen"] > 0 and insider["forged"] >= insider["seen"], insider
    assert np.array_equal(params.load(tmp_path / "run.npz").theta, undisturbed.tables.theta)
