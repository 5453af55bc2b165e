"""The rules engine of spec section 2, batched over B independent worlds.

All worlds of a batch share a size and a roster (agent ids and colours, cube ids and
colours); positions, the tick's random draws and everything else are per world.  Each
world b draws from its own seed only (see `protocol.draws`), so world b of a batch
follows exactly the trajectory of a batch of one with that seed.

The rules themselves are compiled, once, in `world_service/_kernel.c` (a CPython
extension built by `pip install`): the tick, random placement, a joining agent's random
cell and perception are each one C call over the whole batch, so a tick costs a few
microseconds at B = 1 and scales with B from there.  Where it is not built (or with
IGRL_PURE_PYTHON=1), its numpy twin `_kernel_py.py` runs instead, bit for bit the same.
This class owns the state, as numpy arrays the kernel reads and writes in place, and does
the rest: set-up, maps, snapshots, agents joining and leaving.

The grid is stored flat with a ring of wall cells around it, so that a run of pushed
objects always ends on an empty or a wall cell and needs no bounds checks.  Cell
values: EMPTY, WALL, an agent id (>= 0), or CUBE_BASE + a cube id.

Random draws, per world with seed s at tick t (the conventions every reimplementation
must follow to reproduce a run, checked by the reference model in tests/):
- fusion candidates are taken by increasing key(s, FUSION_ORDER, t, a) where a is the
  candidate's west or north agent; the cubes of a fusion leave the grid west/north first;
- agents move by increasing key(s, MOVE_ORDER, t, agent id);
- a cube coming back takes the m-th empty inner cell in reading order, with
  m = floor(uniform(key(s, RESPAWN, t, cube id)) * number of empty inner cells);
- random placement puts cubes first (by id, on the m-th empty inner cell, stream
  PLACE_CUBE), then agents (by id, on the m-th empty cell, stream PLACE_AGENT).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np

from protocol import backend

from .maps import Placement, WorldMap
from .rules import BLUE, COLOUR_NAMES, YELLOW, Rules

_kernel = backend.load("world_service._kernel", "world_service._kernel_py")

EMPTY = _kernel.EMPTY
WALL = _kernel.WALL
CUBE_BASE = _kernel.CUBE_BASE
NOT_ON_GRID = _kernel.NOT_ON_GRID
NO_ACTION = _kernel.NO_ACTION


class TickResult(NamedTuple):
    """What one tick produced, per world: rewards per agent slot and fusions taken.

    (A named tuple: built in a fifth of a frozen dataclass's time, which shows at B = 1.)"""

    rewards: np.ndarray  # (B, A) float64
    fusions: np.ndarray  # (B,) int64


class CubeWorld:
    """B cube worlds of one size and roster, stepped together.

    The state arrays (`grid`, `agent_cell`, `cube_cell`, ...) are bound to the compiled
    kernel, which trusts their contents (cells in range, a consistent grid): they are locked
    (numpy's `writeable` flag off) except inside this class's own set-up, so that no write from
    outside, public view or private array, can make the kernel read out of bounds."""

    kernels = _kernel  # the module whose Kernel runs the rules (the tests set its twin)

    def __init__(
        self,
        width: int,
        height: int,
        seeds,
        agent_colours,
        cube_colours,
        rules: Rules = Rules(),
    ) -> None:
        if width < 3 or height < 3:
            raise ValueError(f"the grid is {width}x{height}; it must be at least 3x3")
        self.width, self.height, self._rules = width, height, rules
        self._seeds = np.atleast_1d(np.asarray(seeds, dtype=np.uint64)).copy()
        self.batch = len(self._seeds)
        self.tick = 0
        self.pw = width + 2  # padded width
        n_cells = (width + 2) * (height + 2)
        cell = np.arange(n_cells, dtype=np.int64)
        self._cell_x = x = cell % self.pw - 1
        self._cell_y = y = cell // self.pw - 1
        on_grid = (x >= 0) & (x < width) & (y >= 0) & (y < height)
        self._inner = (x >= 1) & (x < width - 1) & (y >= 1) & (y < height - 1)
        self._blank = np.where(on_grid, EMPTY, WALL).astype(np.int32)
        self._grid = np.repeat(self._blank[None, :], self.batch, axis=0)
        self._agent_colour = np.asarray(agent_colours, dtype=np.int8).reshape(-1).copy()
        self._agent_present = np.ones(len(self._agent_colour), dtype=bool)
        self._agent_cell = np.full((self.batch, len(self._agent_colour)), NOT_ON_GRID, dtype=np.int64)
        self._cube_colour = np.asarray(cube_colours, dtype=np.int8).reshape(-1).copy()
        n_cubes = len(self._cube_colour)
        self._cube_cell = np.full((self.batch, n_cubes), NOT_ON_GRID, dtype=np.int64)
        # When and in which order each off-grid cube left; it comes back at left_tick + delay.
        self._cube_left_tick = np.zeros((self.batch, n_cubes), dtype=np.int64)
        self._cube_left_rank = np.zeros((self.batch, n_cubes), dtype=np.int64)
        self._bind()

    def _bind(self) -> None:
        """(Re)bind the kernel to the state arrays; needed whenever one is reallocated."""
        with self._unlocked():
            self.kernel = self.kernels.Kernel(
                self.width, self.height, self._grid, self._agent_cell, self._cube_cell,
                self._cube_left_tick, self._cube_left_rank, self._agent_colour, self._agent_present,
                self._cube_colour, self._inner, self._blank, self._cell_x, self._cell_y, self._seeds,
                self._rules.fusion_needs_both_agent_colours, float(self._rules.fusion_reward),
                int(self._rules.respawn_delay),
            )
        self.shape = (self.batch, self.n_agents)  # of actions, rewards, perceptions

    _STATE = ("_grid", "_agent_cell", "_cube_cell", "_cube_left_tick", "_cube_left_rank", "_agent_colour",
              "_agent_present", "_cube_colour", "_inner", "_blank", "_cell_x", "_cell_y", "_seeds")

    @contextmanager
    def _unlocked(self) -> Iterator[None]:
        """The state arrays writable for this class's own set-up, locked again after (the
        kernel keeps writing through the buffers it took while they were writable)."""
        for name in self._STATE:
            getattr(self, name).flags.writeable = True
        try:
            yield
        finally:
            for name in self._STATE:  # the arrays now bound (add_agent reallocates some)
                getattr(self, name).flags.writeable = False

    # The arrays the kernel holds, as read-only views.
    rules = property(lambda self: self._rules)
    seeds = property(lambda self: _read_only(self._seeds))
    cell_x = property(lambda self: _read_only(self._cell_x),
                      doc="(cells,) int64: x of each padded cell (-1 or W on the ring)")
    cell_y = property(lambda self: _read_only(self._cell_y),
                      doc="(cells,) int64: y of each padded cell (-1 or H on the ring)")
    inner = property(lambda self: _read_only(self._inner), doc="(cells,) bool: the padded cells that are inner cells")
    grid = property(lambda self: _read_only(self._grid),
                    doc="(B, cells) int32: EMPTY, WALL, agent id or CUBE_BASE + cube id")
    agent_colour = property(lambda self: _read_only(self._agent_colour))
    agent_present = property(lambda self: _read_only(self._agent_present))
    agent_cell = property(lambda self: _read_only(self._agent_cell), doc="(B, A) int64: padded cell, or NOT_ON_GRID")
    cube_colour = property(lambda self: _read_only(self._cube_colour))
    cube_cell = property(lambda self: _read_only(self._cube_cell), doc="(B, C) int64: padded cell, or NOT_ON_GRID")
    cube_left_tick = property(lambda self: _read_only(self._cube_left_tick))
    cube_left_rank = property(lambda self: _read_only(self._cube_left_rank))

    # ----------------------------------------------------------------- set-up

    @classmethod
    def from_map(cls, world_map: WorldMap, seeds, rules: Rules = Rules()) -> CubeWorld:
        world = cls(
            world_map.width,
            world_map.height,
            seeds,
            [p.colour for p in world_map.agents],
            [p.colour for p in world_map.cubes],
            rules,
        )
        world.load_map(world_map)
        return world

    @property
    def n_agents(self) -> int:
        """Agent slots, present or not (ids are stable slot indices)."""
        return len(self._agent_colour)

    @property
    def n_cubes(self) -> int:
        return len(self._cube_colour)

    def cell_of(self, x: int, y: int) -> int:
        return (y + 1) * self.pw + (x + 1)

    def load_map(self, world_map: WorldMap, agents_may_differ: bool = False) -> None:
        """Put every world of the batch in the map's situation.

        The map's k-th agent of a colour (reading order) takes the world's k-th present agent
        id of that colour, and likewise for cubes; for a world made from this map, that is
        reading order.  The map must have the world's size and as many objects of each colour;
        with `agents_may_differ` (a world that agents joined or left), agents beyond the map's
        of their colour go to random empty cells afterwards (by id, as a joining agent does)
        and the map's agents beyond the world's are left out.
        """
        agents, cubes = self._matched(world_map, agents_may_differ)
        present = np.flatnonzero(self._agent_present)
        with self._unlocked():
            self._grid[:] = self._blank
            self._agent_cell[:] = NOT_ON_GRID
            for agent, p in agents:
                cell = self.cell_of(p.x, p.y)
                self._agent_cell[:, agent] = cell
                self._grid[:, cell] = agent
            for cube, p in cubes:
                cell = self.cell_of(p.x, p.y)
                self._cube_cell[:, cube] = cell
                self._grid[:, cell] = CUBE_BASE + cube
            for agent in sorted(set(present.tolist()) - {a for a, _ in agents}):
                cells = np.empty(self.batch, dtype=np.int64)
                self.kernel.random_cells(self.tick, agent, cells)
                self._agent_cell[:, agent] = cells
                self._grid[np.arange(self.batch), cells] = agent

    def check_map(self, world_map: WorldMap, agents_may_differ: bool = False) -> None:
        """ValueError, saying why, if `load_map` would refuse the map; nothing changes."""
        self._matched(world_map, agents_may_differ)

    def _matched(self, world_map: WorldMap, agents_may_differ: bool) -> tuple[list, list]:
        """The map's agents and cubes paired with the world's ids (load_map's rule), or ValueError."""
        if (world_map.width, world_map.height) != (self.width, self.height):
            raise ValueError(
                f"map is {world_map.width}x{world_map.height}, the world {self.width}x{self.height}"
            )
        present = np.flatnonzero(self._agent_present)
        agents = _match_by_colour(world_map.agents, present, self._agent_colour, "agents", agents_may_differ)
        cubes = _match_by_colour(world_map.cubes, np.arange(self.n_cubes), self._cube_colour, "cubes")
        return agents, cubes

    def place_randomly(self) -> None:
        """Spec 5's random placement in every world: cubes first, then agents, all distinct."""
        self.kernel.place(self.tick)

    def add_agent(self, colour: int, cell: int | None = None) -> int:
        """A new agent slot in every world, on `cell` or on a random empty cell; returns its id."""
        agent = self.n_agents
        if cell is None:
            cells = np.empty(self.batch, dtype=np.int64)
            self.kernel.random_cells(self.tick, agent, cells)
        else:
            if not (self._grid[:, cell] == EMPTY).all():
                raise ValueError(f"cell ({self.cell_x[cell]}, {self.cell_y[cell]}) is not empty")
            cells = np.full(self.batch, cell, dtype=np.int64)
        self._agent_colour = np.append(self._agent_colour, np.int8(colour))
        self._agent_present = np.append(self._agent_present, True)
        self._agent_cell = np.ascontiguousarray(np.concatenate([self._agent_cell, cells[:, None]], axis=1))
        with self._unlocked():
            self._grid[np.arange(self.batch), cells] = agent
        self._bind()
        return agent

    def remove_agent(self, agent: int) -> None:
        """The agent leaves every world; its id is never reused."""
        if not (0 <= agent < self.n_agents) or not self._agent_present[agent]:
            raise ValueError(f"no agent {agent} in the world")
        placed = self._agent_cell[:, agent] != NOT_ON_GRID
        with self._unlocked():
            self._grid[np.flatnonzero(placed), self._agent_cell[placed, agent]] = EMPTY
            self._agent_cell[:, agent] = NOT_ON_GRID
            self._agent_present[agent] = False

    def resized(self, width: int, height: int, cube_colours) -> CubeWorld:
        """A world of another size and set of cubes, with these seeds, rules, tick and agent
        ids (absent ones stay absent); nothing is placed until a map or random placement."""
        world = CubeWorld(width, height, self.seeds, self.agent_colour, cube_colours, self.rules)
        with world._unlocked():
            world._agent_present[:] = self._agent_present
        world.tick = self.tick
        return world

    def snapshot(self, b: int = 0) -> WorldMap:
        """World b as a map: agents and cubes in id order (absent and off-grid ones left out)."""
        def placed(cells, colours):
            return tuple(
                Placement(int(self.cell_x[c]), int(self.cell_y[c]), int(col))
                for c, col in zip(cells, colours)
                if c != NOT_ON_GRID
            )

        return WorldMap(
            self.width,
            self.height,
            placed(self._agent_cell[b], self._agent_colour),
            placed(self._cube_cell[b], self._cube_colour),
        )

    # ------------------------------------------------------------------ a tick

    def step(self, actions: np.ndarray) -> TickResult:
        """One tick of spec section 2 in every world; actions (B, A) are indices 0..3, or
        NO_ACTION for an agent that does not act this tick (late for its deadline): like a
        fused agent, it stays put and can still be pushed.

        Bad actions (anything else for a present agent, or not B x A of them) are refused
        with a ValueError before anything moves."""
        actions = np.ascontiguousarray(actions, dtype=np.int64)
        if actions.size != self.batch * self.n_agents:
            raise ValueError(f"expected {self.batch} x {self.n_agents} actions, got shape {actions.shape}")
        rewards = np.empty(self.shape)
        fusions = np.empty(self.batch, dtype=np.int64)
        self.kernel.step(self.tick, actions, rewards, fusions)
        self.tick += 1
        return TickResult(rewards, fusions)


def _read_only(array: np.ndarray) -> np.ndarray:
    view = array.view()
    view.flags.writeable = False
    return view


def _match_by_colour(placements, ids: np.ndarray, colours: np.ndarray, what: str,
                     may_differ: bool = False) -> list[tuple[int, Placement]]:
    """Pair the k-th placement of each colour with the k-th id of that colour (as many as both
    have, when they may differ)."""
    pairs = []
    for colour in (YELLOW, BLUE):
        mine = [p for p in placements if p.colour == colour]
        owners = ids[colours[ids] == colour]
        if len(mine) != len(owners) and not may_differ:
            raise ValueError(
                f"the map has {len(mine)} {COLOUR_NAMES[colour]} {what}, the world {len(owners)}"
            )
        pairs.extend(zip(owners.tolist(), mine))
    return pairs
