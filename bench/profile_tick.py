"""Where a batched tick's time goes: perception, the agents' steps, the rules.

    python bench/profile_tick.py [--batch 1024] [--ticks 1000] [--agents 2 --cubes 2 --size 8]

OLPOMDP learners starting from zero tables in the in-process runtime, random placement every
100 ticks; prints microseconds per tick of each phase of `InProcessRuntime.tick_once`: the
engine (perceive + rules: the world service's whole work) and the agents (the agent-side
step: begin try, reduce, act, learn).  A profile, not a benchmark: compare it with itself before and after a change, on
the same machine; bench/bench_engine.py gives figures beside a baseline.
"""

from __future__ import annotations

import argparse
import time

from orchestrator.inprocess import InProcessRuntime
from orchestrator.training import DEFAULT_LEARNER
from protocol.seeds import world_seeds
from world_service.rules import alternating_colours

ENGINE = ("perceive", "rules")


def profile(size: int, agents: int, cubes: int, batch: int, ticks: int) -> dict[str, float]:
    """Seconds spent in each phase over `ticks` ticks."""
    runtime = InProcessRuntime(world_seeds(1, batch))
    runtime.configure(size, size, alternating_colours(cubes))
    for colour in alternating_colours(agents):
        runtime.add_agent(colour, DEFAULT_LEARNER)
    spent = {"placement": 0.0}
    for tick in range(ticks):
        if tick % 100 == 0:
            start = time.perf_counter()
            runtime.begin_try(None)
            spent["placement"] += time.perf_counter() - start
        runtime.tick_once(spent)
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
                                ("agents", spent["agents"], "the agents' steps: reduce, begin try, act, learn")):
        print(f"{name:>10}: {1e6 * seconds / args.ticks:9.1f} us/tick  ({100 * seconds / total:4.1f}%)  {what}")
    print(f"{'total':>10}: {1e6 * total / args.ticks:9.1f} us/tick = "
          f"{args.ticks * args.batch * args.agents / total:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
