"""The engine against a per-world loop: the world service's tick at B = 1, and agent-steps per
second with learning at every batch size.

    python bench/bench_engine.py [--seconds S] [--rounds R] [--params FILE] [--json]

Two measures, each beside its baseline measured in the same run, R rounds of S seconds
each, alternating the two paths.  The best and the median round of each are reported, and
the speed-ups of both: these machines are shared and noisy (rounds differ by up to a third,
runs by more), and other tenants only ever slow a round down, so the best rounds are the
closest to the machine alone.  Everything runs in this process, on one core.

1. The world service's whole work per tick at B = 1: perceive (every agent's raw
   perception) + step, in microseconds, beside the same work done by the tests' scalar
   reference model.  Both are driven by OLPOMDP learners (so the states are those of a real
   run), and only the perceive and step calls are timed; the learner's time per tick on the
   same path is shown beside it.
2. Agent-steps per second with learning: OLPOMDP learners on random-placement worlds (tries
   of 100 ticks), batched, and the baseline, the reference model with one learner per world
   stepped in a plain Python loop, over the same worlds and policies.

Policies start from tables learned in the 2-agent 2-cube curriculum (trained first, or read
from --params), so that fusions, respawns and reward updates happen at the rate of a real run.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent_worker.params import PolicyTables, load  # noqa: E402
from agent_worker.registry import make_learner  # noqa: E402
from agent_worker.step import AgentStep  # noqa: E402
from orchestrator.curriculum import load_curriculum  # noqa: E402
from orchestrator.inprocess import InProcessRuntime  # noqa: E402
from orchestrator.training import DEFAULT_LEARNER, RunConfig, train_in_process  # noqa: E402
from protocol.seeds import world_seeds  # noqa: E402
from tests.reference_model import RefWorld  # noqa: E402
from world_service.engine import CubeWorld  # noqa: E402
from world_service.perception import raw_index  # noqa: E402
from world_service.rules import alternating_colours  # noqa: E402

SERVICE_CONFIGS = [  # width, height, agents, cubes: one world, as the world service runs it
    (8, 8, 2, 2),
    (10, 10, 20, 10),
]
CONFIGS = [  # width, height, agents, cubes, batch
    (8, 8, 2, 2, 1),
    (8, 8, 2, 2, 64),
    (8, 8, 2, 2, 1024),
    (10, 10, 20, 10, 1),
    (10, 10, 20, 10, 256),
]
TRY_TICKS = 100
SEED = 1


def learned_tables(path: str | None) -> PolicyTables:
    """2a2c tables: read from `path`, or learned through the paper curriculum (16 worlds)."""
    if path:
        return load(path)
    print("training 2a2c tables through the paper curriculum (16 worlds)...", file=sys.stderr)
    return train_in_process(RunConfig(load_curriculum("paper"), seed=12345, batch=16)).tables


def runtime_for(setting, tables: PolicyTables, first: int = 0) -> InProcessRuntime:
    """The in-process runtime of `batch` worlds, every agent an OLPOMDP learner from the tables."""
    width, height, agents, cubes, batch = setting
    runtime = InProcessRuntime(world_seeds(SEED, batch, first))
    runtime.configure(width, height, alternating_colours(cubes))
    theta = tables.for_roster(alternating_colours(agents), batch)
    for i, colour in enumerate(alternating_colours(agents)):
        runtime.add_agent(colour, DEFAULT_LEARNER, theta[:, i])
    return runtime


def reference_try(setting, tables: PolicyTables, b: int, on_tick=None) -> int:
    """One try of world b by the tests' scalar reference model, each agent its own step
    (the same agent-side step, one learner per agent): the per-world loop.  Returns ticks."""
    width, height, agents, cubes, _ = setting
    seed = int(world_seeds(SEED, 1, b)[0])
    engine = CubeWorld(width, height, [seed], alternating_colours(agents), alternating_colours(cubes))
    engine.place_randomly()
    ref = RefWorld.from_map(engine.snapshot(0), seed)
    theta = tables.for_roster(alternating_colours(agents), 1)
    steps = [AgentStep(make_learner(DEFAULT_LEARNER, 1, seed, i, theta[:, i])) for i in range(agents)]
    rewards = np.zeros(agents)
    clock = time.perf_counter
    for t in range(TRY_TICKS):
        t0 = clock()
        raw = [raw_index(**ref.perceive(i)) for i in range(agents)]
        t1 = clock()
        actions = [int(steps[i](np.array(raw[i:i + 1]), rewards[i:i + 1], t == 0, ref.tick)[0]) for i in range(agents)]
        t2 = clock()
        given = ref.step(dict(enumerate(actions)))
        t3 = clock()
        rewards = np.array([given[i] for i in range(agents)])
        if on_tick is not None:
            on_tick((t1 - t0) + (t3 - t2), t2 - t1)
    return TRY_TICKS


def service_tick(setting, tables: PolicyTables, seconds: float, reference: bool) -> tuple[float, float]:
    """Microseconds per tick spent in perceive + step, and in the agents' steps, one world at a
    time learning: the engine at B = 1, or the reference model."""
    spent = {"engine": 0.0, "agents": 0.0, "ticks": 0}

    def count(engine: float, agents: float) -> None:
        spent["engine"] += engine
        spent["agents"] += agents
        spent["ticks"] += 1

    start, b = time.perf_counter(), 0
    while time.perf_counter() - start < seconds:
        if reference:
            reference_try(setting, tables, b, count)
        else:
            runtime = runtime_for(setting, tables, b)
            runtime.begin_try(None)
            for _ in range(TRY_TICKS):
                timings: dict[str, float] = {}
                runtime.tick_once(timings)
                count(timings["perceive"] + timings["rules"], timings["agents"])
        b += 1
    return 1e6 * spent["engine"] / spent["ticks"], 1e6 * spent["agents"] / spent["ticks"]


def batched_rate(setting, tables: PolicyTables, seconds: float) -> tuple[float, float]:
    """Agent-steps per second and fusions per 1000 ticks of the batched runtime."""
    agents, batch = setting[2], setting[4]
    runtime = runtime_for(setting, tables)
    runtime.run_try(5, None)  # warm-up: first allocations
    ticks = fusions = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        fusions += int(runtime.run_try(TRY_TICKS, None).sum())
        ticks += TRY_TICKS
    elapsed = time.perf_counter() - start
    return ticks * batch * agents / elapsed, 1000 * fusions / (ticks * batch)


def loop_rate(setting, tables: PolicyTables, seconds: float) -> float:
    """Agent-steps per second of the per-world loop over the reference model."""
    steps, b = 0, 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        steps += reference_try(setting, tables, b) * setting[2]
        b += 1
    return steps / (time.perf_counter() - start)


def measure_service(tables: PolicyTables, args: argparse.Namespace) -> list[dict]:
    if not args.json:
        print("World service, B = 1: perceive + step, microseconds per tick (lower is better)")
        print(f"{'':18}{'engine':>16}{'reference loop':>22}{'speed-up':>16}{'learner, us/tick':>20}")
        print(f"{'':18}{'best':>8}{'median':>8}{'best':>11}{'median':>11}{'best':>8}{'median':>8}{'engine path':>20}")
    rows = []
    for width, height, agents, cubes in SERVICE_CONFIGS:
        setting = (width, height, agents, cubes, 1)
        engine, loop, learner = [], [], []
        for _ in range(args.rounds):
            spent, other = service_tick(setting, tables, args.seconds, reference=False)
            engine.append(spent)
            learner.append(other)
            loop.append(service_tick(setting, tables, args.seconds, reference=True)[0])
        row = {
            "world": f"{width}x{height}", "agents": agents, "cubes": cubes,
            "engine_us_best": round(min(engine), 1), "engine_us_median": round(statistics.median(engine), 1),
            "loop_us_best": round(min(loop), 1), "loop_us_median": round(statistics.median(loop), 1),
            "learner_us_median": round(statistics.median(learner), 1),
        }
        row["speedup_best"] = round(row["loop_us_best"] / row["engine_us_best"], 1)
        row["speedup_median"] = round(row["loop_us_median"] / row["engine_us_median"], 1)
        rows.append(row)
        if not args.json:
            print(f"{row['world']:>6} {agents:>3}a {cubes:>3}c   {row['engine_us_best']:>8}{row['engine_us_median']:>8}"
                  f"{row['loop_us_best']:>11}{row['loop_us_median']:>11}{row['speedup_best']:>7}x"
                  f"{row['speedup_median']:>7}x{row['learner_us_median']:>20}", flush=True)
    return rows


def measure_throughput(tables: PolicyTables, args: argparse.Namespace) -> list[dict]:
    if not args.json:
        print("\nWith learning: agent-steps per second (higher is better)")
        print(f"{'':24}{'batched agent-steps/s':>26}{'per-world loop':>22}{'speed-up':>16}")
        print(f"{'':24}{'best':>13}{'median':>13}{'best':>11}{'median':>11}{'best':>8}{'median':>8}")
    rows = []
    for setting in CONFIGS:
        width, height, agents, cubes, batch = setting
        rates, baselines, efficiency = [], [], 0.0
        for _ in range(args.rounds):
            rate, efficiency = batched_rate(setting, tables, args.seconds)
            rates.append(rate)
            baselines.append(loop_rate(setting, tables, args.seconds))
        row = {
            "world": f"{width}x{height}", "agents": agents, "cubes": cubes, "batch": batch,
            "batched_best": round(max(rates)), "batched_median": round(statistics.median(rates)),
            "loop_best": round(max(baselines)), "loop_median": round(statistics.median(baselines)),
            "fusions_per_1000_ticks": round(efficiency, 1),
        }
        row["speedup_best"] = round(row["batched_best"] / row["loop_best"], 1)
        row["speedup_median"] = round(row["batched_median"] / row["loop_median"], 1)
        rows.append(row)
        if not args.json:
            print(f"{row['world']:>6} {agents:>3}a {cubes:>3}c B={batch:<7}{row['batched_best']:>13,}"
                  f"{row['batched_median']:>13,}{row['loop_best']:>11,}{row['loop_median']:>11,}"
                  f"{row['speedup_best']:>7}x{row['speedup_median']:>7}x   ({efficiency:.1f} fusions/1000 ticks)",
                  flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="measuring time per round, path and configuration")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds of each path")
    parser.add_argument("--params", help="2a2c tables to start from (default: train them first)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    tables = learned_tables(args.params)
    result = {"service": measure_service(tables, args), "throughput": measure_throughput(tables, args)}
    if args.json:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
