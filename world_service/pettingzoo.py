"""The cube world as a PettingZoo environment: an adapter over the engine and perception at B = 1.

    from world_service.pettingzoo import parallel_env
    env = parallel_env(width=8, height=8, agents=4, cubes=2)      # or env(...): the AEC form
    observations, infos = env.reset(seed=1)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

The rules are the engine's (`world_service.engine`), the perception is `perceive(world).raw`,
the encodings are `protocol.observations` and `agent_worker.symmetry`: nothing here is a
second copy of them.  This module needs the optional extra (pip install 'igrl[pettingzoo]'),
and nothing else in igrl imports it.

Agents are named by colour and id (yellow_0, blue_1, ...); actions are world actions 0 N,
1 E, 2 S, 3 W.  Observations, by `observation`: "raw", the raw index (Discrete(1024));
"reduced", the symmetry-reduced index (Discrete(256)) with info["turns"] = k, so that an
action a' chosen in the turned frame is the world action (a' + k) % 4; "parts",
MultiDiscrete([4, 8, 8, 2, 2]) in the order oa, cy, cb, ny, nb.  The reward of an agent is
the engine's (fusion_reward for each agent of a fusion, else 0).  Nothing terminates; every
agent is truncated after max_ticks ticks.

render(): "ansi", the map text; "human", the same printed; "rgb_array", a picture of the grid
(`world_service.picture`), (height * cell_pixels, width * cell_pixels, 3) uint8 at every step.

Seeds: reset(seed=S) plays world 0 of run seed S (world seed protocol.seeds.world_seed(S, 0)),
each later reset() without a seed the next world of that run (world_seed(S, k) for the k-th
episode since the seeded reset); an environment never seeded plays run seed 0.  Each episode
is a fresh engine whose tick counter starts at 0, so episode k depends on (S, k) and the
actions only, never on earlier episodes, and equals igrl's own run of that one world:
InProcessRuntime(world_seeds(S, 1, first=k)) for one try of max_ticks ticks, from random
placement (map=None) or from the map.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium.spaces import Box, Discrete, MultiDiscrete, Space
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS, reduce
from protocol.observations import N_RAW_OBSERVATIONS, parts
from protocol.seeds import check_seed, world_seed

from .engine import CubeWorld
from .maps import WorldMap, parse_map, render_map
from .perception import perceive
from .picture import MIN_CELL, rgb_image
from .rules import COLOUR_NAMES, Rules, alternating_colours, fits

__all__ = ["CubeWorldEnv", "env", "parallel_env", "OBSERVATIONS", "PARTS_NVEC"]

OBSERVATIONS = ("raw", "reduced", "parts")
PARTS_NVEC = (4, 8, 8, 2, 2)  # oa, cy, cb, ny, nb
# state(): one code per cell, as in the map text . Y B y b
STATE_EMPTY, STATE_AGENT, STATE_CUBE = 0, 1, 3  # + colour (0 yellow, 1 blue)


class CubeWorldEnv(ParallelEnv):
    """One cube world under PettingZoo's ParallelEnv API; see the module docstring."""

    metadata = {"name": "cube_world_v0", "render_modes": ["ansi", "human", "rgb_array"], "render_fps": 10,
                "is_parallelizable": True}

    def __init__(
        self,
        map: str | Path | WorldMap | None = None,
        width: int | None = None,
        height: int | None = None,
        agents: int | None = None,
        cubes: int | None = None,
        max_ticks: int = 1000,
        observation: str = "raw",
        render_mode: str | None = None,
        cell_pixels: int = 16,
        **rules,
    ) -> None:
        """Without a map: a `width` x `height` grid (default 10 x 10) with `agents` agents and
        `cubes` cubes (default 2 and 2, colours alternating from yellow, as igrl's rosters),
        placed at random at every reset.  With a map (text, a file, or a parsed WorldMap) every
        episode starts from it, and the map decides the size and the roster: `width`, `height`,
        `agents` and `cubes` may then be left out, and are refused if they disagree with it.
        `cell_pixels` is the side of a cell in "rgb_array" pictures (at least 8).
        Any other keyword is a rule option (`world_service.rules.Rules`: fusion_reward,
        respawn_delay, fusion_needs_both_agent_colours)."""
        self.start = _load(map)
        roster = _roster(self.start, width, height, agents, cubes)
        self.width, self.height, self.agent_colours, self.cube_colours = roster
        if not self.agent_colours:
            raise ValueError("the world needs at least one agent")
        if max_ticks < 1:
            raise ValueError(f"max_ticks must be at least 1, got {max_ticks}")
        if observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {', '.join(OBSERVATIONS)}; got {observation!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None, 'ansi', 'human' or 'rgb_array'; got {render_mode!r}")
        if cell_pixels < MIN_CELL:
            raise ValueError(f"cell_pixels must be at least {MIN_CELL}, got {cell_pixels}")
        self.max_ticks, self.observation, self.render_mode = max_ticks, observation, render_mode
        self.cell_pixels = cell_pixels
        self.rules = Rules.from_dict(rules)
        self.possible_agents = [f"{COLOUR_NAMES[c]}_{i}" for i, c in enumerate(self.agent_colours)]
        self.agents: list[str] = []
        # One space object per agent, always the same (PettingZoo seeds them one by one).
        self._observation_spaces = {a: _observation_space(observation) for a in self.possible_agents}
        self._action_spaces = {a: Discrete(N_ACTIONS) for a in self.possible_agents}
        self.state_space = Box(0, STATE_CUBE + 1, (self.height, self.width), np.int8)
        self.run_seed: int | None = None  # set by reset(seed=...)
        self.episode = -1  # k: the current episode is world k of the run seed
        self.world_seed: int | None = None  # world_seed(run_seed, episode)
        self.tick = 0  # ticks played in this episode: the engine's tick, which learners draw by
        self._world: CubeWorld | None = None

    # ------------------------------------------------------------ spaces

    def observation_space(self, agent: str) -> Space:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> Space:
        return self._action_spaces[agent]

    # ------------------------------------------------------------ episodes

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode: world 0 of run `seed`, or, without one, the next world of the run.
        `options` are accepted and not used."""
        if seed is not None:
            self.run_seed, self.episode = check_seed(seed), 0
        elif self.run_seed is None:
            self.run_seed, self.episode = 0, 0
        else:
            self.episode += 1
        self.world_seed = world_seed(self.run_seed, self.episode)
        world = CubeWorld(self.width, self.height, [self.world_seed], self.agent_colours, self.cube_colours,
                          self.rules)
        if self.start is None:
            world.place_randomly()
        else:
            world.load_map(self.start)
        self._world, self.tick = world, 0
        self.agents = list(self.possible_agents)
        return self._observe()

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """One tick of the engine with every agent's action (all of them are needed)."""
        if not self.agents:
            raise RuntimeError("no episode is running: call reset() first")
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self.agents]
        if missing or unknown:
            raise ValueError(f"actions are needed for exactly the agents {self.agents}; "
                             f"missing {missing}, unknown {unknown}")
        chosen = np.empty((1, len(self.possible_agents)), dtype=np.int64)
        for i, agent in enumerate(self.possible_agents):
            if not self.action_space(agent).contains(actions[agent]):
                raise ValueError(f"{agent}: action {actions[agent]!r} is not 0 (N), 1 (E), 2 (S) or 3 (W)")
            chosen[0, i] = int(actions[agent])
        result = self._world.step(chosen)
        self.tick += 1
        observations, infos = self._observe()
        rewards = {a: float(result.rewards[0, i]) for i, a in enumerate(self.possible_agents)}
        over = self.tick >= self.max_ticks
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, over)
        if over:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _observe(self) -> tuple[dict, dict]:
        """Every agent's observation of the current state, and its info."""
        raw = perceive(self._world).raw[0].astype(np.int64)
        names = self.possible_agents
        if self.observation == "raw":
            return {a: raw[i] for i, a in enumerate(names)}, {a: {} for a in names}
        if self.observation == "reduced":
            reduced, turns = reduce(raw)
            return ({a: np.int64(reduced[i]) for i, a in enumerate(names)},
                    {a: {"turns": int(turns[i])} for i, a in enumerate(names)})
        fields = np.stack(parts(raw), axis=1).astype(np.int64)  # (agents, 5)
        return {a: fields[i].copy() for i, a in enumerate(names)}, {a: {} for a in names}

    # ------------------------------------------------------------ views

    def render(self) -> str | np.ndarray | None:
        """The map text of the current state ("ansi"), printed ("human"), or its picture ("rgb_array")."""
        if self.render_mode is None:
            gymnasium.logger.warn("You are calling render method without specifying any render mode.")
            return None
        snapshot = self._running().snapshot(0)
        if self.render_mode == "rgb_array":
            return rgb_image(snapshot, self.cell_pixels)
        text = render_map(snapshot)
        if self.render_mode == "human":
            print(text, end="", flush=True)
            return None
        return text

    def state(self) -> np.ndarray:
        """The whole grid, (height, width) int8: 0 empty, 1/2 a yellow/blue agent, 3/4 a
        yellow/blue cube.  A global state for centralised critics: not what an agent perceives."""
        snapshot = self._running().snapshot(0)
        grid = np.full((self.height, self.width), STATE_EMPTY, dtype=np.int8)
        for p in snapshot.agents:
            grid[p.y, p.x] = STATE_AGENT + p.colour
        for p in snapshot.cubes:
            grid[p.y, p.x] = STATE_CUBE + p.colour
        return grid

    def close(self) -> None:
        """Nothing to release."""

    def _running(self) -> CubeWorld:
        if self._world is None:
            raise RuntimeError("call reset() first")
        return self._world


def parallel_env(**kwargs) -> CubeWorldEnv:
    """The cube world as a PettingZoo ParallelEnv; the options are CubeWorldEnv's."""
    return CubeWorldEnv(**kwargs)


def env(**kwargs) -> AECEnv:
    """The AEC form, by PettingZoo's own conversion of `parallel_env(**kwargs)`."""
    return parallel_to_aec(parallel_env(**kwargs))


def _observation_space(observation: str) -> Space:
    if observation == "raw":
        return Discrete(N_RAW_OBSERVATIONS)
    if observation == "reduced":
        return Discrete(N_REDUCED_OBSERVATIONS)
    return MultiDiscrete(PARTS_NVEC)


def _roster(start: WorldMap | None, width: int | None, height: int | None, agents: int | None,
            cubes: int | None) -> tuple[int, int, tuple[int, ...], tuple[int, ...]]:
    """Grid size, agent colours and cube colours: the map's, or the options' (default 10 x 10,
    2 agents, 2 cubes, colours alternating from yellow)."""
    if start is None:
        width, height = (10 if width is None else width), (10 if height is None else height)
        agent_colours = alternating_colours(2 if agents is None else agents)
        cube_colours = alternating_colours(2 if cubes is None else cubes)
        if not fits(width, height, len(agent_colours), len(cube_colours)):
            raise ValueError(f"{len(agent_colours)} agents and {len(cube_colours)} cubes do not fit "
                             f"a {width}x{height} grid")
        return width, height, agent_colours, cube_colours
    for name, asked, has in (("width", width, start.width), ("height", height, start.height),
                             ("agents", agents, len(start.agents)), ("cubes", cubes, len(start.cubes))):
        if asked is not None and asked != has:
            raise ValueError(f"{name}={asked}, but the map has {name} {has}")
    return start.width, start.height, tuple(p.colour for p in start.agents), tuple(p.colour for p in start.cubes)


def _load(start: str | Path | WorldMap | None) -> WorldMap | None:
    if start is None or isinstance(start, WorldMap):
        return start
    if isinstance(start, Path):
        return parse_map(start.read_text(), str(start))
    return parse_map(start)
