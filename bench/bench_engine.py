"""Agent-steps per second with learning: the batched in-process path against a per-world loop.

    python bench/bench_engine.py [--seconds S] [--rounds R] [--params FILE]

Each configuration runs OLPOMDP learners on random-placement worlds (tries of 100 ticks),
batched, and the baseline, the tests' scalar reference model with one learner per world
stepped in a plain Python loop, over the same worlds and policies: R rounds of S seconds
each, alternating the two.  The best and the median round of each are reported: these
machines are shared and noisy (rounds differ by up to a third), and other tenants only
ever slow a round down.
Policies start from tables learned in the 2-agent 2-cube curriculum (trained first, or
read from --params), so that fusions, respawns and reward updates happen at the rate of
a real run.  Both paths run in this process, on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent_worker.learners import Olpomdp  # noqa: E402
from agent_worker.params import PolicyTables, load  # noqa: E402
from agent_worker.symmetry import reduce, world_action  # noqa: E402
from orchestrator.curriculum import load_curriculum  # noqa: E402
from orchestrator.experiments import DEFAULT_ALPHA, DEFAULT_BETA, Population, train  # noqa: E402
from orchestrator.inprocess import BatchedRun, learner_seeds  # noqa: E402
from tests.reference_model import RefWorld  # noqa: E402
from world_service.perception import raw_index  # noqa: E402

CONFIGS = [  # width, height, agents, cubes, batch
    (8, 8, 2, 2, 1),
    (8, 8, 2, 2, 64),
    (8, 8, 2, 2, 1024),
    (10, 10, 20, 10, 256),
]
TRY_TICKS = 100


def learner_for(tables: PolicyTables, world) -> Olpomdp:
    theta = tables.for_roster(world.agent_colour, world.batch).reshape(world.batch * world.n_agents, 256, 4)
    return Olpomdp(theta, *learner_seeds(world.seeds, world.n_agents), DEFAULT_ALPHA, DEFAULT_BETA)


def batched_rate(population: Population, tables: PolicyTables, seconds: float) -> tuple[float, float]:
    """Agent-steps per second and fusions per 1000 ticks of the batched runner."""
    world = population.world()
    run = BatchedRun(world, learner_for(tables, world))
    run.run_try(5)  # warm-up: lookup tables, first allocations
    ticks = fusions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        fusions += int(run.run_try(TRY_TICKS).sum())
        ticks += TRY_TICKS
    elapsed = time.perf_counter() - start
    return ticks * population.batch * population.agents / elapsed, 1000 * fusions / (ticks * population.batch)


def loop_rate(population: Population, tables: PolicyTables, seconds: float) -> float:
    """Agent-steps per second of a plain per-world loop over the reference model."""
    steps = 0
    start = time.perf_counter()
    b = 0
    while time.perf_counter() - start < seconds:
        # One try of one world: the reference model and that world's own learner.
        w1 = replace(population, batch=1, seed=population.seed + b).world()
        w1.place_randomly()
        ref = RefWorld.from_map(w1.snapshot(0), int(w1.seeds[0]))
        learner = learner_for(tables, w1)
        learner.begin_try(0)
        for _ in range(TRY_TICKS):
            raw = [raw_index(**ref.perceive(i)) for i in sorted(ref.agents)]
            reduced, turns = reduce(np.array(raw))
            actions = world_action(learner.act(reduced, ref.tick), turns)
            rewards = ref.step(dict(enumerate(actions.tolist())))
            learner.observe(np.array([rewards[i] for i in range(len(actions))]))
            steps += len(actions)
        b += 1
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per round, path and configuration")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds of each path")
    parser.add_argument("--params", help="2a2c tables to start from (default: train them first)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if args.params:
        tables = load(args.params)
    else:
        print("training 2a2c tables through the paper curriculum (16 worlds)...", file=sys.stderr)
        tables = train(load_curriculum("paper"), batch=16, seed=12345, progress=False).tables
    if not args.json:
        print(f"{'':24}{'batched agent-steps/s':>26}{'per-world loop':>22}{'speed-up':>10}")
        print(f"{'':24}{'best':>13}{'median':>13}{'best':>11}{'median':>11}{'median':>10}")
    rows = []
    for width, height, agents, cubes, batch in CONFIGS:
        population = Population(width, height, agents, cubes, batch, seed=1)
        rates, baselines, efficiency = [], [], 0.0
        for _ in range(args.rounds):
            rate, efficiency = batched_rate(population, tables, args.seconds)
            rates.append(rate)
            baselines.append(loop_rate(population, tables, args.seconds))
        row = {
            "world": f"{width}x{height}", "agents": agents, "cubes": cubes, "batch": batch,
            "batched_best": round(max(rates)), "batched_median": round(statistics.median(rates)),
            "loop_best": round(max(baselines)), "loop_median": round(statistics.median(baselines)),
            "fusions_per_1000_ticks": round(efficiency, 1),
        }
        row["speedup_median"] = round(row["batched_median"] / row["loop_median"], 1)
        rows.append(row)
        if not args.json:
            print(f"{row['world']:>6} {agents:>3}a {cubes:>3}c B={batch:<7}{row['batched_best']:>13,}"
                  f"{row['batched_median']:>13,}{row['loop_best']:>11,}{row['loop_median']:>11,}"
                  f"{row['speedup_median']:>9}x   ({efficiency:.1f} fusions/1000 ticks)", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
