"""The in-process runner: one batched engine and one batched learner, tick by tick.

It wraps exactly the pure cores the services wrap: `world_service.engine`,
`world_service.perception` and `agent_worker.learners`, with the symmetry reduction
done on the learner's side.  World b of the batch and its agents follow exactly the
trajectory of a run of one world with seed seeds[b].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent_worker.learners import Learner
from agent_worker.symmetry import reduce, world_action
from world_service.engine import CubeWorld
from world_service.maps import WorldMap
from world_service.perception import perceive

__all__ = ["BatchedRun", "learner_seeds"]


def learner_seeds(seeds: np.ndarray, n_agents: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeds and agent ids of the flattened (world, agent) rows a learner holds, row b * A + a."""
    return np.repeat(seeds, n_agents), np.tile(np.arange(n_agents), len(seeds))


@dataclass
class BatchedRun:
    """A batch of worlds with one learner row per (world, agent), row = b * A + agent."""

    world: CubeWorld
    learner: Learner

    def __post_init__(self) -> None:
        if self.learner.n != self.world.batch * self.world.n_agents:
            raise ValueError(f"learner has {self.learner.n} rows, the batch {self.world.batch}x{self.world.n_agents}")

    def tick(self) -> np.ndarray:
        """One tick in every world; returns fusions per world."""
        world = self.world
        reduced, turns = reduce(perceive(world).raw.ravel())
        turned = self.learner.act(reduced, world.tick)
        actions = world_action(turned, turns).reshape(world.batch, world.n_agents)
        result = world.step(actions)
        self.learner.observe(result.rewards.ravel())
        return result.fusions

    def run_try(
        self,
        ticks: int,
        start: WorldMap | None = None,
        on_tick: Callable[[np.ndarray], None] | None = None,
    ) -> np.ndarray:
        """A try: `ticks` ticks from `start` (random placement when None); fusions per world."""
        if start is None:
            self.world.place_randomly()
        else:
            self.world.load_map(start)
        self.learner.begin_try(self.world.tick)
        total = np.zeros(self.world.batch, dtype=np.int64)
        for _ in range(ticks):
            fusions = self.tick()
            total += fusions
            if on_tick is not None:
                on_tick(fusions)
        return total
