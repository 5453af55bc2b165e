"""Measuring fixed policies: the Table 2 protocol (spec section 6), in either runtime.

Series r plays from a new random placement in world r of the run seed; its agents copy
learned replica r mod R (R replicas in the tables), by colour.  Series that share a replica
are not independent, so the interval is taken over the replicas' means when 1 < R < series;
with one replica (a run of one world), over the series: the uncertainty of
that one policy's efficiency, not of the learning that made it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agent_worker.params import PolicyTables
from agent_worker.registry import LearnerSpec
from world_service.rules import Rules, alternating_colours, fits

from .runtime import RuntimeFactory, in_process
from .stats import Interval, grouped_interval


@dataclass(frozen=True)
class Population:
    """`series` random-placement worlds of one size and roster (colours alternating, yellow first)."""

    width: int = 10
    height: int = 10
    agents: int = 2
    cubes: int = 2
    series: int = 100
    seed: int = 0
    rules: Rules = field(default_factory=Rules)

    def __post_init__(self) -> None:
        if self.agents < 1 or self.cubes < 0 or self.series < 1:
            raise ValueError("need at least one agent, no negative cube count and at least one series")
        if not fits(self.width, self.height, self.agents, self.cubes):
            raise ValueError(
                f"{self.agents} agents and {self.cubes} cubes do not fit a {self.width}x{self.height} grid")


@dataclass(frozen=True)
class Measure:
    """Efficiency (fusions per 1000 ticks) of fixed policies over series."""

    efficiency: Interval
    series: int
    replicas: int
    """Independent learned replicas the series drew on (the interval's sample size)."""
    per_series: np.ndarray

    def as_dict(self) -> dict:
        return {**self.efficiency.as_dict(), "series": self.series, "replicas": self.replicas}


def evaluate(population: Population, tables: PolicyTables | None, ticks: int = 1000,
             policy: LearnerSpec | None = None, on_progress: Callable[[int], None] | None = None,
             runtimes: RuntimeFactory = in_process) -> Measure:
    """Fixed policies: `tables` copied by colour (frozen), or, when None, `policy` (default:
    uniform random), for one series of `ticks` ticks per world.  `on_progress(ticks done)`
    is called every 100 ticks."""
    if ticks < 1:
        raise ValueError(f"a series lasts at least one tick, got {ticks}")
    runtime = runtimes(population.seed, population.series, 0, population.rules)
    try:
        fusions = _play(runtime, population, tables, ticks, policy, on_progress)
    finally:
        runtime.close()
    replicas = population.series if tables is None else min(population.series, tables.theta.shape[0])
    per_series = fusions * 1000.0 / ticks
    # One learned replica: the series measure that one policy, and their spread is its interval.
    groups = np.arange(population.series) % replicas if replicas > 1 else np.arange(population.series)
    return Measure(grouped_interval(per_series, groups), population.series, replicas, per_series)


def _play(runtime, population: Population, tables: PolicyTables | None, ticks: int, policy: LearnerSpec | None,
          on_progress: Callable[[int], None] | None) -> np.ndarray:
    """Fusions per series: one try of `ticks` ticks from random placement, in chunks of 100."""
    colours = alternating_colours(population.agents)
    runtime.configure(population.width, population.height, alternating_colours(population.cubes))
    if tables is None:
        spec, theta = policy or LearnerSpec("random"), None
    else:
        spec, theta = LearnerSpec("frozen"), tables.for_roster(colours, population.series)
    for i, colour in enumerate(colours):
        runtime.add_agent(colour, spec, None if theta is None else theta[:, i])
    fusions = np.zeros(population.series, dtype=np.int64)
    for done in range(0, ticks, 100):
        chunk = min(100, ticks - done)
        fusions += runtime.run_try(chunk, None, place=done == 0).sum(axis=1)
        if on_progress is not None and chunk == 100:
            on_progress(done + 100)
    return fusions
