"""The lockstep tick, written once for both runtimes: B worlds stepped together, and what
each agent is owed between two ticks (the reward of its last action, whether a try begins
for it).  Pure: no I/O.  The in-process runtime hands each agent its part by a call, the
world service by a message; both drive this core the same way:

    core = Lockstep(world)
    agent = core.add_agent(colour)            # between ticks; its first tick begins a try
    core.begin_try(start)                     # a map, or None: random placement
    raw = core.perceive()                     # (B, A) raw observations of the coming tick
    for each agent a:                         # hand it raw[:, a], core.owed(a), core.starts(a)
        actions[:, a] = ...its answer...      # core.no_actions() for the others (late, absent)
    fusions = core.resolve(actions)           # the rules; the rewards become owed

`owed` hands the reward over once: a reward-only tick (flush) and the tick after it do not
count it twice.
"""

from __future__ import annotations

import numpy as np

from .engine import NO_ACTION, CubeWorld
from .maps import WorldMap
from .perception import perceive


class Lockstep:
    def __init__(self, world: CubeWorld) -> None:
        self.world = world
        self._owed = np.zeros((world.batch, world.n_agents))  # (B, agent slots)
        self._starting: set[int] = set()  # agents whose next tick begins a try of their own

    @property
    def batch(self) -> int:
        return self.world.batch

    @property
    def tick(self) -> int:
        return self.world.tick

    def present(self) -> list[int]:
        """Ids of the agents in the worlds, in id order."""
        return np.flatnonzero(self.world.agent_present).tolist()

    def resize(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        """A new grid and cubes for the next try; agents and what they are owed are kept."""
        self.world = self.world.resized(width, height, cube_colours)
        if tick is not None:
            self.world.tick = tick

    def add_agent(self, colour: int) -> int:
        agent = self.world.add_agent(colour)
        self._owed = np.column_stack([self._owed, np.zeros(self.batch)])
        self._starting.add(agent)
        return agent

    def remove_agent(self, agent: int) -> None:
        self.world.remove_agent(agent)
        self._starting.discard(agent)

    def begin_try(self, start: WorldMap | None, agents_may_differ: bool = False) -> None:
        """Place everything anew (a map, or random placement); every agent's next tick begins a try."""
        if start is None:
            self.world.place_randomly()
        else:
            self.world.load_map(start, agents_may_differ)
        self._starting = set(self.present())

    def perceive(self) -> np.ndarray:
        """(B, A) raw observations of the state before the coming tick."""
        return perceive(self.world).raw

    def owed(self, agent: int) -> np.ndarray:
        """The reward of the agent's last action in every world, handed over once (then zero)."""
        reward = self._owed[:, agent].copy()
        self._owed[:, agent] = 0.0
        return reward

    def starts(self, agent: int) -> bool:
        """Whether the agent's coming tick begins a try for it (told once)."""
        if agent in self._starting:
            self._starting.discard(agent)
            return True
        return False

    def no_actions(self) -> np.ndarray:
        """(B, A) actions with no agent acting, to fill in."""
        return np.full(self.world.shape, NO_ACTION, dtype=np.int64)

    def resolve(self, actions: np.ndarray) -> np.ndarray:
        """One tick of the rules in every world; fusions per world.  The rewards are owed."""
        result = self.world.step(actions)
        self._owed = result.rewards
        return result.fusions
