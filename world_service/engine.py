"""The rules engine of spec section 2, batched over B independent worlds.

All worlds of a batch share a size and a roster (agent ids and colours, cube ids and
colours); positions, the tick's random draws and everything else are per world.  Each
world b draws from its own seed only (see `protocol.draws`), so world b of a batch
follows exactly the trajectory of a batch of one with that seed.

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

from dataclasses import dataclass

import numpy as np

from protocol.draws import Stream, extend, key, uniform

from .maps import Placement, WorldMap
from .rules import ACTION_OFFSETS, BLUE, COLOUR_NAMES, YELLOW, Rules

EMPTY = -1
WALL = -2
CUBE_BASE = 1 << 20
NOT_ON_GRID = -1
NO_ACTION = -1


@dataclass(frozen=True)
class TickResult:
    """What one tick produced, per world: rewards per agent slot and fusions taken."""

    rewards: np.ndarray  # (B, A) float64
    fusions: np.ndarray  # (B,) int64


class CubeWorld:
    """B cube worlds of one size and roster, stepped together."""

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
        self.width, self.height, self.rules = width, height, rules
        self.seeds = np.atleast_1d(np.asarray(seeds, dtype=np.uint64)).copy()
        self.batch = len(self.seeds)
        self.tick = 0
        self.pw = width + 2  # padded width
        n_cells = (width + 2) * (height + 2)
        cell = np.arange(n_cells)
        self.cell_x = cell % self.pw - 1
        self.cell_y = cell // self.pw - 1
        on_grid = (self.cell_x >= 0) & (self.cell_x < width) & (self.cell_y >= 0) & (self.cell_y < height)
        self.inner = (self.cell_x >= 1) & (self.cell_x < width - 1) & (self.cell_y >= 1) & (self.cell_y < height - 1)
        self._cube_blocked = np.tile(~self.inner, self.batch)  # border and wall, per flat cell
        self.steps = np.array([dx + dy * self.pw for dx, dy in ACTION_OFFSETS], dtype=np.int64)
        self._blank = np.where(on_grid, EMPTY, WALL).astype(np.int32)
        self.grid = np.repeat(self._blank[None, :], self.batch, axis=0)
        self.agent_colour = np.asarray(agent_colours, dtype=np.int8).reshape(-1).copy()
        self.agent_present = np.ones(len(self.agent_colour), dtype=bool)
        self.agent_cell = np.full((self.batch, len(self.agent_colour)), NOT_ON_GRID, dtype=np.int64)
        self.cube_colour = np.asarray(cube_colours, dtype=np.int8).reshape(-1).copy()
        n_cubes = len(self.cube_colour)
        self.cube_cell = np.full((self.batch, n_cubes), NOT_ON_GRID, dtype=np.int64)
        # When and in which order each off-grid cube left; it comes back at left_tick + delay.
        self.cube_left_tick = np.zeros((self.batch, n_cubes), dtype=np.int64)
        self.cube_left_rank = np.zeros((self.batch, n_cubes), dtype=np.int64)
        self._rows = np.arange(self.batch)
        self._stream_keys = {stream: key(self.seeds, stream) for stream in Stream if stream != Stream.ACTION}

    # ----------------------------------------------------------------- set-up

    def _draws(self, stream: Stream, tick: int, worlds: np.ndarray | None = None) -> np.ndarray:
        """key(seed, stream, tick) of every world (or of `worlds`), from cached prefixes."""
        prefix = self._stream_keys[stream]
        return extend(prefix if worlds is None else prefix[worlds], tick)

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
        return len(self.agent_colour)

    @property
    def n_cubes(self) -> int:
        return len(self.cube_colour)

    def cell_of(self, x: int, y: int) -> int:
        return (y + 1) * self.pw + (x + 1)

    def load_map(self, world_map: WorldMap) -> None:
        """Put every world of the batch in the map's situation.

        The map's k-th agent of a colour (reading order) takes the world's k-th present agent
        id of that colour, and likewise for cubes; for a world made from this map, that is
        reading order.  The map must have the world's size and as many objects of each colour.
        """
        if (world_map.width, world_map.height) != (self.width, self.height):
            raise ValueError(
                f"map is {world_map.width}x{world_map.height}, the world {self.width}x{self.height}"
            )
        agents = _match_by_colour(world_map.agents, np.flatnonzero(self.agent_present), self.agent_colour, "agents")
        cubes = _match_by_colour(world_map.cubes, np.arange(self.n_cubes), self.cube_colour, "cubes")
        self.grid[:] = self._blank
        self.agent_cell[:] = NOT_ON_GRID
        for agent, p in agents:
            self.agent_cell[:, agent] = self.cell_of(p.x, p.y)
            self.grid[:, self.agent_cell[0, agent]] = agent
        for cube, p in cubes:
            self.cube_cell[:, cube] = self.cell_of(p.x, p.y)
            self.grid[:, self.cube_cell[0, cube]] = CUBE_BASE + cube

    def place_randomly(self) -> None:
        """Spec 5's random placement in every world: cubes first, then agents, all distinct."""
        self.grid[:] = self._blank
        self.agent_cell[:] = NOT_ON_GRID
        self.cube_cell[:] = NOT_ON_GRID
        cube_draws = self._draws(Stream.PLACE_CUBE, self.tick)
        for cube in range(self.n_cubes):
            cell = self._pick_cells(self.inner & (self.grid == EMPTY), extend(cube_draws, cube))
            self.cube_cell[:, cube] = cell
            self.grid[self._rows, cell] = CUBE_BASE + cube
        agent_draws = self._draws(Stream.PLACE_AGENT, self.tick)
        for agent in np.flatnonzero(self.agent_present):
            cell = self._pick_cells(self.grid == EMPTY, extend(agent_draws, agent))
            self.agent_cell[:, agent] = cell
            self.grid[self._rows, cell] = agent

    def add_agent(self, colour: int, cell: int | None = None) -> int:
        """A new agent slot in every world, on `cell` or on a random empty cell; returns its id."""
        agent = self.n_agents
        if cell is None:
            draws = extend(self._draws(Stream.PLACE_AGENT, self.tick), agent)
            cells = self._pick_cells(self.grid == EMPTY, draws)
        else:
            if not (self.grid[:, cell] == EMPTY).all():
                raise ValueError(f"cell ({self.cell_x[cell]}, {self.cell_y[cell]}) is not empty")
            cells = np.full(self.batch, cell, dtype=np.int64)
        self.agent_colour = np.append(self.agent_colour, np.int8(colour))
        self.agent_present = np.append(self.agent_present, True)
        self.agent_cell = np.concatenate([self.agent_cell, cells[:, None]], axis=1)
        self.grid[self._rows, cells] = agent
        return agent

    def remove_agent(self, agent: int) -> None:
        """The agent leaves every world; its id is never reused."""
        if not (0 <= agent < self.n_agents) or not self.agent_present[agent]:
            raise ValueError(f"no agent {agent} in the world")
        placed = self.agent_cell[:, agent] != NOT_ON_GRID
        self.grid[self._rows[placed], self.agent_cell[placed, agent]] = EMPTY
        self.agent_cell[:, agent] = NOT_ON_GRID
        self.agent_present[agent] = False

    def resized(self, width: int, height: int, cube_colours) -> CubeWorld:
        """A world of another size and set of cubes, with these seeds, rules, tick and agent
        ids (absent ones stay absent); nothing is placed until a map or random placement."""
        world = CubeWorld(width, height, self.seeds, self.agent_colour, cube_colours, self.rules)
        world.agent_present[:] = self.agent_present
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
            placed(self.agent_cell[b], self.agent_colour),
            placed(self.cube_cell[b], self.cube_colour),
        )

    # ------------------------------------------------------------------ a tick

    def step(self, actions: np.ndarray) -> TickResult:
        """One tick of spec section 2 in every world; actions (B, A) are indices 0..3, or
        NO_ACTION for an agent that does not act this tick (late for its deadline): like a
        fused agent, it stays put and can still be pushed."""
        actions = np.asarray(actions, dtype=np.int64).reshape(self.batch, self.n_agents)
        acting = actions[:, self.agent_present]
        if acting.size and (acting.min() < NO_ACTION or acting.max() > 3):
            raise ValueError("actions must be 0 (N), 1 (E), 2 (S), 3 (W) or NO_ACTION (-1)")
        rewards = np.zeros((self.batch, self.n_agents))
        fused = np.zeros((self.batch, self.n_agents), dtype=bool)
        fusions = self._fuse(actions, rewards, fused)
        self._move(actions, fused)
        self.tick += 1
        self._respawn(self.tick - 1)
        return TickResult(rewards, fusions)

    def _fuse(self, actions: np.ndarray, rewards: np.ndarray, fused: np.ndarray) -> np.ndarray:
        """Step 1: take fusion candidates in random order, drop those sharing a cube."""
        fusions = np.zeros(self.batch, dtype=np.int64)
        present = np.flatnonzero(self.agent_present)
        if len(present) < 2 or self.n_cubes < 2:
            return fusions
        acts = actions[:, present]
        cells = self.agent_cell[:, present]
        # Each candidate is enumerated once, from its west or north agent (action E or S).
        step = self.steps[acts]
        last = self.grid.shape[1] - 1
        grid = self.grid.reshape(-1)
        base = self._rows[:, None] * self.grid.shape[1]
        v1 = np.take(grid, base + cells + step)
        v2 = np.take(grid, base + np.minimum(cells + 2 * step, last))
        v3 = np.take(grid, base + np.minimum(cells + 3 * step, last))
        ok = ((acts == 1) | (acts == 2)) & (v1 >= CUBE_BASE) & (v2 >= CUBE_BASE) & (v3 >= 0) & (v3 < CUBE_BASE)
        if not ok.any():
            return fusions
        c1 = np.where(ok, v1 - CUBE_BASE, 0)
        c2 = np.where(ok, v2 - CUBE_BASE, 0)
        a2 = np.where(ok, v3, 0)
        ok &= self.cube_colour[c1] != self.cube_colour[c2]
        ok &= np.take(actions, self._rows[:, None] * self.n_agents + a2) == (acts + 2) % 4
        if self.rules.fusion_needs_both_agent_colours:
            ok &= self.agent_colour[a2] != self.agent_colour[present][None, :]
        worlds, slots = np.nonzero(ok)
        if len(worlds) == 0:
            return fusions
        a1 = present[slots]
        c1, c2, a2 = c1[worlds, slots], c2[worlds, slots], a2[worlds, slots]
        rank = np.zeros(len(worlds), dtype=np.int64)  # order of the fusion within its world
        taken = np.ones(len(worlds), dtype=bool)
        crowded = np.bincount(worlds, minlength=self.batch)[worlds] > 1
        if crowded.any():
            # Several candidates in a world: take them by increasing key, skipping any that
            # shares a cube with one already taken (they never share an agent).
            keys = extend(self._draws(Stream.FUSION_ORDER, self.tick, worlds), a1)
            used: dict[int, set[int]] = {}
            count: dict[int, int] = {}
            for i in np.lexsort((keys, worlds)):
                if not crowded[i]:
                    continue
                b = int(worlds[i])
                cubes = used.setdefault(b, set())
                if c1[i] in cubes or c2[i] in cubes:
                    taken[i] = False
                    continue
                cubes.update((int(c1[i]), int(c2[i])))
                rank[i] = count.get(b, 0)
                count[b] = rank[i] + 1
        worlds, a1, a2, c1, c2, rank = (x[taken] for x in (worlds, a1, a2, c1, c2, rank))
        rewards[worlds, a1] += self.rules.fusion_reward
        rewards[worlds, a2] += self.rules.fusion_reward
        fused[worlds, a1] = fused[worlds, a2] = True
        for cube, leaving_rank in ((c1, 2 * rank), (c2, 2 * rank + 1)):
            self.grid[worlds, self.cube_cell[worlds, cube]] = EMPTY
            self.cube_cell[worlds, cube] = NOT_ON_GRID
            self.cube_left_tick[worlds, cube] = self.tick
            self.cube_left_rank[worlds, cube] = leaving_rank
        np.add.at(fusions, worlds, 1)
        return fusions

    def _move(self, actions: np.ndarray, fused: np.ndarray) -> None:
        """Step 2: the other agents act one at a time in a random order.

        Works on flat indices into the batch's grid (world b's cell c is b * cells + c):
        one-dimensional gathers and scatters are several times cheaper than two-dimensional.
        """
        present = np.flatnonzero(self.agent_present)
        if len(present) == 0:
            return
        order_keys = extend(self._draws(Stream.MOVE_ORDER, self.tick)[:, None], present[None, :])
        order = present[np.argsort(order_keys, axis=1, kind="stable")]
        grid = self.grid.reshape(-1)
        slot_base = self._rows * self.n_agents
        cell_base = self._rows * self.grid.shape[1]
        agent_cell = self.agent_cell.reshape(-1)
        blocked = self._cube_blocked
        for slot in range(order.shape[1]):
            agent_slot = slot_base + order[:, slot]
            acting = ~fused.reshape(-1)[agent_slot] & (actions.reshape(-1)[agent_slot] != NO_ACTION)
            here = cell_base + agent_cell[agent_slot]
            step = self.steps[actions.reshape(-1)[agent_slot]]
            # Scan the run of occupied cells from here + step; `bad` if a cube would reach a border.
            run = np.zeros(self.batch, dtype=np.int64)
            cur = here + step
            alive = acting.copy()
            bad = np.zeros(self.batch, dtype=bool)
            while True:
                v = grid[cur]
                alive &= v >= 0
                if not alive.any():
                    break
                nxt = np.where(alive, cur + step, cur)
                bad |= alive & (v >= CUBE_BASE) & blocked[nxt]
                run += alive
                cur = nxt
            # `cur` is the cell just past the run and v its content (unchanged since read).
            ok = acting & ~bad & (v == EMPTY)
            if ok.any():
                worlds = np.flatnonzero(ok)
                self._shift(worlds, agent_slot[worlds], here[worlds], step[worlds], run[worlds])

    def _shift(self, worlds, agent_slot, here, step, run) -> None:
        """Move each run of objects one cell along `step`, then the agent into the first.

        All the runs' objects are read before any is written, so each lands on the cell the
        next one leaves (the agent on the first one's)."""
        grid = self.grid.reshape(-1)
        if run.any():
            owner = np.repeat(np.arange(len(worlds)), run)
            depth = np.arange(len(owner)) - np.repeat(np.cumsum(run) - run, run) + 1
            s = step[owner]
            src = here[owner] + depth * s
            obj = grid[src]
            grid[src + s] = obj
            cube = obj >= CUBE_BASE
            b = worlds[owner]
            self.cube_cell.reshape(-1)[b[cube] * self.n_cubes + obj[cube] - CUBE_BASE] += s[cube]
            self.agent_cell.reshape(-1)[b[~cube] * self.n_agents + obj[~cube]] += s[~cube]
        grid[here + step] = agent_slot - worlds * self.n_agents
        grid[here] = EMPTY
        self.agent_cell.reshape(-1)[agent_slot] += step

    def _respawn(self, tick: int) -> None:
        """Step 3: due cubes come back on random empty inner cells, in the order they left.

        The k-th cube of a world takes the m-th of the cells still empty; the empty cells
        are listed once, and the m-th still empty is the m-th listed, skipping those taken."""
        due = (self.cube_cell == NOT_ON_GRID) & (self.cube_left_tick + self.rules.respawn_delay <= tick)
        if not due.any():
            return
        worlds = np.flatnonzero(due.any(axis=1))
        due = due[worlds]
        order_of_leaving = self.cube_left_tick[worlds] * (2 * self.n_cubes) + self.cube_left_rank[worlds]
        queue = np.argsort(np.where(due, order_of_leaving, np.iinfo(np.int64).max), axis=1, kind="stable")
        cells, count, first = _listed(self.inner & (self.grid[worlds] == EMPTY))
        n_due = np.minimum(due.sum(axis=1), count)  # with no empty inner cell left, the rest wait
        draws = self._draws(Stream.RESPAWN, tick, worlds)
        taken = np.empty((len(worlds), 0), dtype=np.int64)  # list positions taken, per world
        for rank in range(int(n_due.max())):
            sel = np.flatnonzero(n_due > rank)
            cube = queue[sel, rank]
            m = (uniform(extend(draws[sel], cube)) * (count[sel] - rank)).astype(np.int64)
            for used in np.sort(taken[sel], axis=1).T:
                m += m >= used
            cell = cells[first[sel] + m]
            self.grid[worlds[sel], cell] = CUBE_BASE + cube
            self.cube_cell[worlds[sel], cube] = cell
            column = np.full(len(worlds), np.iinfo(np.int64).max)
            column[sel] = m
            taken = np.column_stack([taken, column])

    @staticmethod
    def _pick_cells(free: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """Per row, the m-th True cell of `free` (reading order), m = floor(u * count)."""
        cells, count, first = _listed(free)
        if (count == 0).any():
            raise ValueError("no free cell left to place an object on")
        return cells[first + (uniform(keys) * count).astype(np.int64)]


def _listed(free: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The True cells of each row of `free` as one list, row by row in reading order, with
    each row's count and the list position of its first cell."""
    rows, cells = np.nonzero(free)
    count = np.bincount(rows, minlength=len(free))
    return cells, count, np.cumsum(count) - count


def _match_by_colour(placements, ids: np.ndarray, colours: np.ndarray, what: str) -> list[tuple[int, Placement]]:
    """Pair the k-th placement of each colour with the k-th id of that colour."""
    pairs = []
    for colour in (YELLOW, BLUE):
        mine = [p for p in placements if p.colour == colour]
        owners = ids[colours[ids] == colour]
        if len(mine) != len(owners):
            raise ValueError(
                f"the map has {len(mine)} {COLOUR_NAMES[colour]} {what}, the world {len(owners)}"
            )
        pairs.extend(zip(owners.tolist(), mine))
    return pairs
