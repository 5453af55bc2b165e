"""Where a batched tick's time goes: perception, reduction, action, rules, learning.

    python bench/profile_tick.py [--batch 1024] [--ticks 1000] [--agents 2 --cubes 2 --size 8]

OLPOMDP learners starting from zero tables, random placement every 100 ticks; prints
microseconds per tick of each phase, and the share of the engine (perceive + rules: the
world service's whole work) and of the learner (begin try, reduce, act, learn: the agents'
side).  A profile, not a benchmark: compare it with itself before and after a change, on
the same machine; bench/bench_engine.py gives figures beside a baseline.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agent_worker.learners import Olpomdp
from agent_worker.symmetry import reduce, world_action
from orchestrator.experiments import Population
from orchestrator.inprocess import learner_seeds
from world_service.perception import perceive

ENGINE = ("perceive", "rules")


def profile(size: int, agents: int, cubes: int, batch: int, ticks: int) -> dict[str, float]:
    """Seconds spent in each phase over `ticks` ticks."""
    world = Population(size, size, agents, cubes, batch, seed=1).world()
    seeds, ids = learner_seeds(world.seeds, world.n_agents)
    learner = Olpomdp(np.zeros((world.batch * agents, 256, 4)), seeds, ids, alpha=0.3, beta=0.8)
    spent = dict.fromkeys(("begin try", "perceive", "reduce", "act", "rules", "learn"), 0.0)
    for tick in range(ticks):
        marks = [time.perf_counter()]
        if tick % 100 == 0:
            world.place_randomly()
            learner.begin_try(world.tick)
        marks.append(time.perf_counter())
        raw = perceive(world).raw.ravel()
        marks.append(time.perf_counter())
        reduced, turns = reduce(raw)
        marks.append(time.perf_counter())
        actions = world_action(learner.act(reduced, world.tick), turns).reshape(world.batch, agents)
        marks.append(time.perf_counter())
        result = world.step(actions)
        marks.append(time.perf_counter())
        learner.observe(result.rewards.ravel())
        marks.append(time.perf_counter())
        for name, start, end in zip(spent, marks, marks[1:]):
            spent[name] += end - start
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--ticks", type=int, default=1000)
    parser.add_argument("--agents", type=int, default=2)
    parser.add_argument("--cubes", type=int, default=2)
    parser.add_argument("--size", type=int, default=8, help="width and height of the grid")
    args = parser.parse_args()
    spent = profile(args.size, args.agents, args.cubes, args.batch, args.ticks)
    total = sum(spent.values())
    print(f"{args.size}x{args.size}, {args.agents} agents, {args.cubes} cubes, B = {args.batch}, {args.ticks} ticks")
    for name, seconds in spent.items():
        print(f"{name:>10}: {1e6 * seconds / args.ticks:9.1f} us/tick  ({100 * seconds / total:4.1f}%)")
    engine = sum(spent[name] for name in ENGINE)
    for name, seconds, what in (("engine", engine, "perceive + rules"),
                                ("learner", total - engine, "begin try + reduce + act + learn")):
        print(f"{name:>10}: {1e6 * seconds / args.ticks:9.1f} us/tick  ({100 * seconds / total:4.1f}%)  {what}")
    print(f"{'total':>10}: {1e6 * total / args.ticks:9.1f} us/tick = "
          f"{args.ticks * args.batch * args.agents / total:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
