"""The in-process runtime: one batched engine, and one learner per agent id batched over
the worlds, driven through the same agent-side step a worker process uses.

It wraps exactly the pure cores the services wrap: `world_service.engine`,
`world_service.perception` and `agent_worker.step`.  World b of the batch and its agents
follow exactly the trajectory of a run of that one world with seed seeds[b], and, with
the same roster changes at the same ticks, of the multi-process run with that world seed.
"""

from __future__ import annotations

import time

import numpy as np

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep
from world_service.engine import CubeWorld
from world_service.maps import WorldMap
from world_service.perception import perceive
from world_service.rules import Rules


class InProcessRuntime:
    """`batch` worlds with these world seeds; see `orchestrator.runtime.Runtime`."""

    def __init__(self, seeds, rules: Rules = Rules()) -> None:
        self.seeds = np.atleast_1d(np.asarray(seeds, dtype=np.uint64)).copy()
        self.batch = len(self.seeds)
        self.rules = rules
        self.world: CubeWorld | None = None
        self.steps: dict[int, AgentStep] = {}
        self.lineage: dict[int, dict] = {}
        self._reward = np.zeros((self.batch, 0))  # (batch, agent slots): the last tick's rewards
        self._starting: set[int] = set()  # agents whose next tick begins a try of their own

    @property
    def tick(self) -> int:
        return 0 if self.world is None else self.world.tick

    @property
    def agents(self) -> dict[int, int]:
        return {a: int(self.world.agent_colour[a]) for a in self.steps}

    def configure(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        if self.world is None:
            self.world = CubeWorld(width, height, self.seeds, [], cube_colours, self.rules)
        else:
            self.world = self.world.resized(width, height, cube_colours)
        if tick is not None:
            self.world.tick = tick

    def _world(self) -> CubeWorld:
        if self.world is None:
            raise RuntimeError("configure the runtime's grid before adding agents or running")
        return self.world

    def add_agent(self, colour: int, learner: LearnerSpec, params: np.ndarray | None = None,
                  lineage: dict | None = None) -> int:
        world = self._world()
        agent = world.n_agents
        step = AgentStep(make_learner(learner, self.batch, self.seeds, agent, params))
        world.add_agent(colour)
        self.steps[agent] = step
        self.lineage[agent] = dict(lineage or {})
        self._reward = np.column_stack([self._reward, np.zeros(self.batch)])
        self._starting.add(agent)
        return agent

    def remove_agent(self, agent: int) -> None:
        if agent not in self.steps:
            raise ValueError(f"no agent {agent} in the run")
        self.steps.pop(agent).finish(self._reward[:, agent])
        self._world().remove_agent(agent)

    def params(self, agent: int) -> np.ndarray:
        step = self.steps[agent]
        step.finish(self._reward[:, agent])
        return step.learner.get_params()

    def learner(self, agent: int):
        """The learner of an agent (batched over the worlds), for inspection."""
        return self.steps[agent].learner

    def tick_once(self, timings: dict[str, float] | None = None) -> np.ndarray:
        """One tick in every world; returns fusions per world.  With `timings`, adds the
        seconds spent perceiving, in the agents' steps and in the rules (bench/profile_tick.py)."""
        world = self._world()
        clock = time.perf_counter if timings is not None else None
        started = clock() if clock else 0.0
        raw = perceive(world).raw
        perceived = clock() if clock else 0.0
        actions = np.zeros((self.batch, world.n_agents), dtype=np.int64)
        tick = world.tick
        for agent, step in self.steps.items():
            actions[:, agent] = step(raw[:, agent], self._reward[:, agent], agent in self._starting, tick)
        self._starting.clear()
        acted = clock() if clock else 0.0
        result = world.step(actions)
        self._reward = result.rewards
        if clock:
            for phase, seconds in (("perceive", perceived - started), ("agents", acted - perceived),
                                   ("rules", clock() - acted)):
                timings[phase] = timings.get(phase, 0.0) + seconds
        return result.fusions

    def begin_try(self, start: WorldMap | None) -> None:
        world = self._world()
        if start is None:
            world.place_randomly()
        else:
            world.load_map(start)
        self._starting = set(self.steps)

    def run_try(self, ticks: int, start: WorldMap | None) -> np.ndarray:
        self.begin_try(start)
        fusions = np.zeros((self.batch, ticks), dtype=np.int64)
        for t in range(ticks):
            fusions[:, t] = self.tick_once()
        return fusions

    def close(self) -> None:
        for agent, step in self.steps.items():
            step.finish(self._reward[:, agent])
