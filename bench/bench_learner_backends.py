"""The learners' hot path on both backends: the compiled agent_worker._tabular beside its numpy twin
agent_worker._tabular_py, in microseconds per tick (act + observe) of one OLPOMDP learner.

    python bench/bench_learner_backends.py [--n 1024] [--seconds S] [--rounds R]

A realistic size: N = 1024 agents (rows), 256 reduced observations, 4 actions, alpha 0.15, beta 0.85,
random observations, sparse rewards, tries of 100 ticks (begin_try is not timed).  Each backend runs in
its own process, chosen as igrl chooses it (IGRL_PURE_PYTHON, protocol/backend.py), for R rounds
alternating the two; the best and the median round are shown (a shared machine only ever slows a round).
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

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = {"compiled": "0", "pure-python": "1"}  # -> IGRL_PURE_PYTHON


def measure(n: int, seconds: float) -> dict:
    """Microseconds per act + observe of an OLPOMDP learner of n agents, on the backend igrl loaded."""
    import numpy as np

    from agent_worker.learners import Olpomdp
    from protocol import backend

    rng = np.random.default_rng(0)
    n_obs, n_actions, block = 256, 4, 100
    learner = Olpomdp(rng.normal(size=(n, n_obs, n_actions)) * 0.5, np.arange(n), np.arange(n), 0.15, 0.85)
    observations = rng.integers(0, n_obs, (block, n))
    rewards = rng.choice([0.0, 1.0, -1.0], (block, n), p=[0.97, 0.02, 0.01])
    spent, ticks, tick = 0.0, 0, 0
    while spent < seconds or ticks < 3 * block:
        learner.begin_try(tick)
        start = time.perf_counter()
        for k in range(block):
            learner.act(observations[k], tick + k)
            learner.observe(rewards[k])
        if tick:  # the first try warms up
            spent += time.perf_counter() - start
            ticks += block
        tick += block
    return {"backend": backend._loaded["agent_worker._tabular"], "us_per_tick": spent / ticks * 1e6}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--seconds", type=float, default=2.0, help="timed per round and backend")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.n, args.seconds)))
        return
    rounds: dict[str, list[float]] = {name: [] for name in BACKENDS}
    for _ in range(args.rounds):
        for name, pure in BACKENDS.items():
            env = {**os.environ, "IGRL_PURE_PYTHON": pure, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
            done = subprocess.run([sys.executable, __file__, "--child", "--n", str(args.n), "--seconds",
                                   str(args.seconds)], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
            result = json.loads(done.stdout)
            if result["backend"] != name:
                raise SystemExit(f"asked for the {name} backend, igrl loaded {result['backend']}")
            rounds[name].append(result["us_per_tick"])
    print(f"OLPOMDP act + observe per tick, N = {args.n}, 256 observations, 4 actions, beta 0.85 "
          f"({args.rounds} rounds of {args.seconds:g} s):")
    for name, figures in rounds.items():
        print(f"  {name:12s} best {min(figures):9.1f} us   median {statistics.median(figures):9.1f} us")
    best = {name: min(figures) for name, figures in rounds.items()}
    print(f"  the twin is {best['pure-python'] / best['compiled']:.1f} times slower")


if __name__ == "__main__":
    main()
