"""A multi-process run across two hosts over TLS, driven from host A (run it there):

    ip netns exec A python -m tests.runtime.tls_run DIR CURRICULUM SEED BATCH ADDRESS_A NAMESPACE_B ADDRESS_B

The orchestrator (certificate `orchestrator`) and the world service (`world`) run here, the
world listening on tls/ADDRESS_A:7447; the workers (`agent`) start in namespace B and listen
on tls/ADDRESS_B:0.  Once the world is up, the run waits for DIR/go, then plays the curriculum
and saves its tables to DIR/run.npz.  The run's secret is in DIR/run/secret."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from agent_worker import params
from orchestrator.curriculum import load_curriculum
from orchestrator.launch import Placement
from orchestrator.training import RunConfig, run_curriculum
from orchestrator.zenoh_runtime import ZenohRuntime
from protocol import tls
from tests.runtime.netns import tls_options

RUN = "overtls"
PORT = 7447


def main(folder: str, curriculum: str, seed: str, batch: str, address_a: str, namespace_b: str,
         address_b: str) -> int:
    folder_path = Path(folder)
    certificates = folder_path / "pki"
    ca, cert, key = tls_options(certificates, "orchestrator")[1::2]
    tls.use_files(argparse.Namespace(tls_ca=ca, tls_cert=cert, tls_key=key))
    config = RunConfig(load_curriculum(curriculum), seed=int(seed), batch=int(batch), window=100)
    endpoint = f"tls/{address_a}:{PORT}"
    placements = {
        "world_service": Placement(args=tuple(tls_options(certificates, "world"))),
        "agent_worker": Placement(("ip", "netns", "exec", namespace_b),
                                  ("--listen", f"tls/{address_b}:0", *tls_options(certificates, "agent"))),
    }
    runtime = ZenohRuntime(RUN, config.seed, config.rules, folder_path / "run", endpoint, batch=config.batch,
                           listen=f"tls/{address_a}:0", placements=placements,
                           local_link=False)  # the namespaces share a file system: across machines, no link
    try:
        due = time.monotonic() + 60
        while not (folder_path / "go").exists():
            if time.monotonic() > due:
                raise SystemExit("tls_run: no DIR/go within 60 s")
            time.sleep(0.05)
        result = run_curriculum(config, runtime)
    finally:
        runtime.close()
    params.save(folder_path / "run.npz", result.tables)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
