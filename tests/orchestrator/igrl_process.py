"""Running the igrl command line as a user would: real subprocesses."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from agent_worker.params import PolicyTables, save
from protocol.observations import N_RAW_OBSERVATIONS, parts

IGRL = Path(sys.executable).with_name("igrl")
SURE = 50.0  # a preference this far above the others makes softmax choose that action with probability 1.0


def igrl(*args, stdin=None, check=True, cwd=None, timeout=300, env=None) -> subprocess.CompletedProcess:
    """`igrl ARGS`; `env`: the whole environment of the process (default: this one's)."""
    proc = subprocess.run([str(IGRL), *map(str, args)], input=stdin, capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env)
    if check and proc.returncode != 0:
        raise AssertionError(f"igrl {' '.join(map(str, args))} failed ({proc.returncode}): {proc.stderr}")
    return proc


def igrl_json(*args, **kwargs):
    return json.loads(igrl(*args, "--json", **kwargs).stdout)


def towards_partner_tables(path: Path, replicas: int = 1) -> Path:
    """A yellow and a blue agent that always move toward the nearest agent of the other
    colour: action 0 (north) in the turned frame of the symmetry reduction, every row."""
    theta = np.zeros((replicas, 2, 256, 4))
    theta[..., 0] = SURE
    save(path, PolicyTables(theta, [0, 1], {"scripted": "toward the other colour"}))
    return path


def raw_table(choose) -> np.ndarray:
    """A table over raw observations (the world's frame): row s prefers action choose(oa, cy, cb, ny, nb)."""
    theta = np.zeros((N_RAW_OBSERVATIONS, 4))
    chosen = choose(*parts(np.arange(N_RAW_OBSERVATIONS)))
    theta[np.arange(N_RAW_OBSERVATIONS), chosen] = SURE
    return theta
