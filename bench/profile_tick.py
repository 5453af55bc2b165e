"""Where a batched tick's time goes: perception, reduction, action, rules, learning.

    python bench/profile_tick.py [--batch 1024] [--ticks 1000]

2 agents and 2 cubes on 8x8, OLPOMDP learners starting from zero tables, random placement
every 100 ticks; prints milliseconds per tick of each phase.  A profile, not a benchmark:
compare it with itself before and after a change, on the same machine.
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024)
    parser.add_argument("--ticks", type=int, default=1000)
    args = parser.parse_args()
    world = Population(8, 8, 2, 2, args.batch, seed=1).world()
    seeds, ids = learner_seeds(world.seeds, world.n_agents)
    learner = Olpomdp(np.zeros((world.batch * 2, 256, 4)), seeds, ids, alpha=0.3, beta=0.8)
    spent = dict.fromkeys(("begin try", "perceive", "reduce", "act", "rules", "learn"), 0.0)
    for tick in range(args.ticks):
        marks = [time.perf_counter()]
        if tick % 100 == 0:
            world.place_randomly()
            learner.begin_try(world.tick)
        marks.append(time.perf_counter())
        raw = perceive(world).raw.ravel()
        marks.append(time.perf_counter())
        reduced, turns = reduce(raw)
        marks.append(time.perf_counter())
        actions = world_action(learner.act(reduced, world.tick), turns).reshape(world.batch, 2)
        marks.append(time.perf_counter())
        result = world.step(actions)
        marks.append(time.perf_counter())
        learner.observe(result.rewards.ravel())
        marks.append(time.perf_counter())
        for name, start, end in zip(spent, marks, marks[1:]):
            spent[name] += end - start
    total = sum(spent.values())
    for name, seconds in spent.items():
        print(f"{name:>10}: {1000 * seconds / args.ticks:6.3f} ms/tick  ({100 * seconds / total:4.1f}%)")
    print(f"{'total':>10}: {1000 * total / args.ticks:6.3f} ms/tick = "
          f"{args.ticks * world.batch * 2 / total:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
