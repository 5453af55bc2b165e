"""`igrl replay RUN_DIR`: a run of `igrl run` played again in-process from its folder, bit for
bit, agents attached by hand included (`orchestrator.replay`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from agent_worker import params as params_file

from ..checks import check_output
from ..replay import ReplayError, ReplayRuntime, hand_changes, read_run_file
from ..training import run_curriculum


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("replay", formatter_class=formatter,
                       help="play a run of igrl run again in this process, from its folder, and compare")
    p.add_argument("run_dir", help="the run's folder (OUT.run of igrl run --out OUT, or its --run-dir)")
    p.add_argument("--out", help="parameter file to write (default RUN_DIR/replay.npz)")
    p.set_defaults(handler=replay)


def replay(args: argparse.Namespace) -> int:
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        raise ReplayError(f"{run_dir}: no such run folder")
    out = Path(args.out) if args.out else run_dir / "replay.npz"
    check_output(str(out), "--out")
    config, run_out = read_run_file(run_dir)
    changes = hand_changes(run_dir)
    began = time.perf_counter()
    runtime = ReplayRuntime(config.world_seeds(), config.rules, changes)
    try:
        result = run_curriculum(config, runtime)
    finally:
        runtime.close()
    if runtime.left_over():
        first = runtime.left_over()[0]
        raise ReplayError(f"{run_dir}: the journal has agent {first.agent} coming in at tick {first.tick}, which the "
                          "replayed run never reached: the journal does not belong to this run")
    params_file.save(out, result.tables)
    agents = len(result.tables.colours)
    told = (f"replayed {run_dir} in {time.perf_counter() - began:.1f} s: {agents} agents, {len(changes)} of them "
            f"taken in by the world by itself; saved {out}")
    if not run_out.is_file():
        print(f"{told}; the run's own parameters ({run_out}) are not there to compare")
        return 0
    theirs = params_file.load(run_out)
    same = np.array_equal(theirs.theta, result.tables.theta) and np.array_equal(theirs.colours, result.tables.colours)
    print(f"{told}; {'the same parameters as' if same else 'NOT the parameters of'} {run_out}"
          f"{', bit for bit' if same else ''}")
    return 0 if same else 1
