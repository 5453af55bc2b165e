"""The one interface a curriculum loop drives, with two implementations: the in-process
batched runtime (`orchestrator.inprocess`) and the multi-process one over zenoh
(`orchestrator.zenoh_runtime`).  The loop, written once (`orchestrator.training`):

    runtime.configure(width, height, cube_colours)       # a grid and its cubes; agents kept
    a = runtime.add_agent(colour, learner, params)       # between ticks; returns the agent id
    fusions = runtime.run_try(ticks, start)              # a try from a map (None: random placement)
    fusions = runtime.run_try(ticks, None, place=False)  # ...or more ticks of the current try
    theta = runtime.params(a)                            # (batch, n_obs, n_actions)
    runtime.remove_agent(a)
    runtime.skip_agent(colour)                           # give up the next id (a resume recreating a gap)
    runtime.close()

A runtime holds `batch` independent worlds with the world seeds `seeds`; agent ids are
given in order of joining, from 0, and never reused.  A `RuntimeFactory` makes one from
(run seed, batch, first world, rules): `in_process` here, `orchestrator.zenoh_runtime.
OverZenoh` for world and worker processes; an experiment takes one and runs unchanged on
either.  `params`
first lets the agent observe the reward of its last action, so reading parameters between
tries gives the same numbers in both runtimes.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from agent_worker.registry import LearnerSpec
from world_service.maps import WorldMap
from world_service.rules import Rules


class Runtime(Protocol):
    batch: int
    seeds: np.ndarray
    tick: int

    @property
    def agents(self) -> dict[int, int]:
        """The present agents: id -> colour."""
        ...

    def configure(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        """A new grid and cubes (agents kept, placed at the next try); `tick` sets the clock."""
        ...

    def add_agent(self, colour: int, learner: LearnerSpec, params: np.ndarray | None = None,
                  lineage: dict | None = None) -> int: ...

    def remove_agent(self, agent: int) -> None: ...

    def skip_agent(self, colour: int) -> int:
        """Give up the next id, as a world gives up one never made ready; returns it."""
        ...

    def learner_of(self, agent: int) -> LearnerSpec:
        """The learner an agent plays with (one attached by hand may have its own)."""
        ...

    def run_try(self, ticks: int, start: WorldMap | None, place: bool = True) -> np.ndarray:
        """Fusions per world and tick, (batch, ticks), of a try from `start` (None: random
        placement), or, with `place` false, of more ticks of the current try."""
        ...

    def params(self, agent: int) -> np.ndarray: ...

    def close(self) -> None: ...


class RuntimeFactory(Protocol):
    def __call__(self, seed: int, batch: int, first_world: int, rules: Rules) -> Runtime:
        """A runtime of worlds first_world .. first_world + batch - 1 of run seed `seed`, holding no agent."""
        ...


def in_process(seed: int, batch: int, first_world: int, rules: Rules) -> Runtime:
    """The in-process runtime (`orchestrator.inprocess`)."""
    from protocol.seeds import world_seeds

    from .inprocess import InProcessRuntime

    return InProcessRuntime(world_seeds(seed, batch, first_world), rules)
