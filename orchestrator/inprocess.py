"""The in-process runtime: one batched engine, and one learner per agent id batched over
the worlds, driven through the same agent-side step a worker process uses.

It wraps exactly the pure cores the services wrap: the lockstep tick
(`world_service.lockstep`, over `world_service.engine`) and `agent_worker.step`.  World b
of the batch and its agents follow exactly the trajectory of a run of that one world with
seed seeds[b], and, with the same roster changes at the same ticks, of the multi-process
run with those world seeds.
"""

from __future__ import annotations

import time

import numpy as np

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep
from world_service.engine import CubeWorld
from world_service.lockstep import Lockstep
from world_service.maps import WorldMap
from world_service.rules import Rules


class InProcessRuntime:
    """`batch` worlds with these world seeds; see `orchestrator.runtime.Runtime`."""

    def __init__(self, seeds, rules: Rules = Rules()) -> None:
        self.seeds = np.atleast_1d(np.asarray(seeds, dtype=np.uint64)).copy()
        self.batch = len(self.seeds)
        self.rules = rules
        self.core: Lockstep | None = None
        self.steps: dict[int, AgentStep] = {}
        self.learners: dict[int, LearnerSpec] = {}
        self.lineage: dict[int, dict] = {}

    @property
    def world(self) -> CubeWorld | None:
        return None if self.core is None else self.core.world

    @property
    def tick(self) -> int:
        return 0 if self.core is None else self.core.tick

    @property
    def agents(self) -> dict[int, int]:
        return {a: int(self.world.agent_colour[a]) for a in self.steps}

    def configure(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        if self.core is None:
            self.core = Lockstep(CubeWorld(width, height, self.seeds, [], cube_colours, self.rules))
            if tick is not None:
                self.core.world.tick = tick
        else:
            self.core.resize(width, height, cube_colours, tick)

    def _core(self) -> Lockstep:
        if self.core is None:
            raise RuntimeError("configure the runtime's grid before adding agents or running")
        return self.core

    def add_agent(self, colour: int, learner: LearnerSpec, params: np.ndarray | None = None,
                  lineage: dict | None = None) -> int:
        core = self._core()
        agent = core.world.n_agents
        step = AgentStep(make_learner(learner, self.batch, self.seeds, agent, params))
        core.add_agent(colour)
        self.steps[agent] = step
        self.learners[agent] = learner
        self.lineage[agent] = dict(lineage or {})
        return agent

    def skip_agent(self, colour: int) -> int:
        core = self._core()
        agent = core.add_agent(colour)  # the slot is used and freed, as the world service does it
        core.remove_agent(agent)
        return agent

    def learner_of(self, agent: int) -> LearnerSpec:
        return self.learners[agent]

    def remove_agent(self, agent: int) -> None:
        if agent not in self.steps:
            raise ValueError(f"no agent {agent} in the run")
        self.steps.pop(agent).finish(self._core().owed(agent))
        self._core().remove_agent(agent)

    def params(self, agent: int) -> np.ndarray:
        step = self.steps[agent]
        step.finish(self._core().owed(agent))
        return step.learner.get_params()

    def learner(self, agent: int):
        """The learner of an agent (batched over the worlds), for inspection."""
        return self.steps[agent].learner

    def tick_once(self, timings: dict[str, float] | None = None) -> np.ndarray:
        """One tick in every world; returns fusions per world.  With `timings`, adds the
        seconds spent perceiving, in the agents' steps and in the rules (bench/profile_tick.py)."""
        core = self._core()
        clock = time.perf_counter if timings is not None else None
        started = clock() if clock else 0.0
        raw = core.perceive()
        perceived = clock() if clock else 0.0
        actions = core.no_actions()
        tick = core.tick
        for agent, step in self.steps.items():
            actions[:, agent] = step(raw[:, agent], core.owed(agent), core.starts(agent), tick)
        acted = clock() if clock else 0.0
        fusions = core.resolve(actions)
        if clock:
            for phase, seconds in (("perceive", perceived - started), ("agents", acted - perceived),
                                   ("rules", clock() - acted)):
                timings[phase] = timings.get(phase, 0.0) + seconds
        return fusions

    def begin_try(self, start: WorldMap | None) -> None:
        self._core().begin_try(start)

    def run_try(self, ticks: int, start: WorldMap | None, place: bool = True) -> np.ndarray:
        if place:
            self.begin_try(start)
        fusions = np.zeros((self.batch, ticks), dtype=np.int64)
        for t in range(ticks):
            fusions[:, t] = self.tick_once()
        return fusions

    def close(self) -> None:
        if self.core is not None:
            for agent, step in self.steps.items():
                step.finish(self.core.owed(agent))
