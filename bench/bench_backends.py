"""The compiled kernels against their numpy twins: agent-steps per second of the in-process
runtime (rules, perception and OLPOMDP learners), each backend in its own process.

    python bench/bench_backends.py [--seconds S] [--rounds R] [--json]

R rounds, alternating the backends, each round a fresh process per backend (the backend is
chosen at import, by IGRL_PURE_PYTHON); the best and the median round are reported, and the
ratio of the two backends' medians.  Learners start from zero tables (uniform policies), in
tries of 100 ticks of random placement.  One core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SETTINGS = [  # width, height, agents, cubes, batch
    (8, 8, 2, 2, 1),
    (8, 8, 2, 2, 32),
    (8, 8, 2, 2, 1024),
    (10, 10, 20, 10, 1),
    (10, 10, 20, 10, 256),
]
TRY_TICKS = 100
ROOT = Path(__file__).resolve().parents[1]


def measure(seconds: float) -> dict:
    """In this process: the backend that loaded, and agent-steps per second of each setting."""
    sys.path.insert(0, str(ROOT))
    import numpy as np

    from orchestrator.inprocess import InProcessRuntime
    from orchestrator.training import DEFAULT_LEARNER
    from protocol import backend
    from protocol.seeds import world_seeds
    from world_service.rules import alternating_colours

    rates = []
    for width, height, agents, cubes, batch in SETTINGS:
        runtime = InProcessRuntime(world_seeds(1, batch))
        runtime.configure(width, height, alternating_colours(cubes))
        for colour in alternating_colours(agents):
            runtime.add_agent(colour, DEFAULT_LEARNER, np.zeros((batch, 256, 4)))
        runtime.run_try(5, None)  # warm-up
        ticks, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            runtime.run_try(TRY_TICKS, None)
            ticks += TRY_TICKS
        rates.append(ticks * batch * agents / (time.perf_counter() - start))
    return {"backend": backend.active(), "rates": rates}


def one_round(pure: bool, seconds: float) -> dict:
    env = dict(os.environ, IGRL_PURE_PYTHON="1" if pure else "0", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", "--seconds", str(seconds)], env=env, cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.5, help="measuring time per setting and round")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.seconds)))
        return
    runs: dict[bool, list[list[float]]] = {False: [], True: []}
    for _ in range(args.rounds):
        for pure in (False, True):
            result = one_round(pure, args.seconds)
            if result["backend"] != ("pure-python" if pure else "compiled"):
                sys.exit(f"asked for the {'pure-python' if pure else 'compiled'} backend, got {result['backend']}")
            runs[pure].append(result["rates"])
    rows = []
    for i, (width, height, agents, cubes, batch) in enumerate(SETTINGS):
        row = {"world": f"{width}x{height}", "agents": agents, "cubes": cubes, "batch": batch}
        for pure, name in ((False, "compiled"), (True, "pure")):
            rates = [r[i] for r in runs[pure]]
            row[f"{name}_best"], row[f"{name}_median"] = round(max(rates)), round(statistics.median(rates))
        row["compiled_over_pure"] = round(row["compiled_median"] / row["pure_median"], 1)
        rows.append(row)
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print("Agent-steps per second, in-process, with learning (higher is better)")
    print(f"{'':24}{'compiled':>22}{'pure numpy':>22}{'compiled / pure':>18}")
    print(f"{'':24}{'best':>11}{'median':>11}{'best':>11}{'median':>11}{'(medians)':>18}")
    for row in rows:
        print(f"{row['world']:>6} {row['agents']:>3}a {row['cubes']:>3}c B={row['batch']:<7}"
              f"{row['compiled_best']:>11,}{row['compiled_median']:>11,}{row['pure_best']:>11,}"
              f"{row['pure_median']:>11,}{row['compiled_over_pure']:>17}x")


if __name__ == "__main__":
    main()
