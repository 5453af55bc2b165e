"""The rules of the cube world in numpy: the twin of `world_service/_kernel.c`.

Same names, same arguments, same refusals, and bit-identical results: a run gives the same
trajectory on either (tests/world_service/test_kernel_twin.py holds them together).  It runs
where the kernel could not be compiled, or everywhere with IGRL_PURE_PYTHON=1
(`protocol.backend`).  Each step is vectorised over the B worlds; what the rules do one at a
time within a world (agents moving in turn, fusions taken in turn, cubes coming back in turn)
is a Python loop over those few objects, each turn one numpy operation across all worlds.

The conventions (cell values, draw streams, orders) are those of `_kernel.c` and
`world_service/engine.py`; read them there.
"""

from __future__ import annotations

import numpy as np

from protocol import buffers, draws
from protocol.draws import Stream, extend

EMPTY = -1
WALL = -2
CUBE_BASE = 1 << 20
NOT_ON_GRID = -1
ABSENT = -1
NO_ACTION = -1
MOVE_ORDER, FUSION_ORDER, RESPAWN = int(Stream.MOVE_ORDER), int(Stream.FUSION_ORDER), int(Stream.RESPAWN)
PLACE_CUBE, PLACE_AGENT = int(Stream.PLACE_CUBE), int(Stream.PLACE_AGENT)
_N_STREAMS = len(Stream)
_NO_ROOM = "no free cell left to place an object on"
_FAR = np.iinfo(np.int64).max  # farther than any square distance, later than any rank


def _direction4(dx, dy):
    """dir(oa) of offsets (integers or arrays): the dominant axis; an exact diagonal turns
    clockwise-first (NE->N, SE->E, SW->S, NW->W); (0, 0) is N."""
    dx, dy = np.asarray(dx, dtype=np.int64), np.asarray(dy, dtype=np.int64)
    ax, ay = np.abs(dx), np.abs(dy)
    diagonal = np.where(dx > 0, np.where(dy < 0, 0, 1), np.where(dy > 0, 2, 3))
    return np.where(ax > ay, np.where(dx > 0, 1, 3),
                    np.where(ay > ax, np.where(dy > 0, 2, 0), np.where(dx == 0, 0, diagonal)))


def _sector8(dx, dy):
    """dir(cy), dir(cb) of offsets: round(atan2(dx, -dy) / 45 deg) mod 8 in integers, as the
    kernel computes it (within 22.5 deg of an axis: (min + max)^2 < 2 max^2, never equal)."""
    dx, dy = np.asarray(dx, dtype=np.int64), np.asarray(dy, dtype=np.int64)
    ax, ay = np.abs(dx), np.abs(dy)
    lo, hi = np.minimum(ax, ay), np.maximum(ax, ay)
    near_axis = (lo + hi) * (lo + hi) < 2 * hi * hi
    on_axis = np.where(ay > ax, np.where(dy < 0, 0, 4), np.where(dx > 0, 2, 6))
    between = np.where(dx > 0, np.where(dy < 0, 1, 3), np.where(dy > 0, 5, 7))
    return np.where((ax == 0) & (ay == 0), 0, np.where(near_axis, on_axis, between))


def _mth_free(free: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Per row of free (rows, cells) bool, the index of its m-th (from 0) True cell."""
    return np.argmax(np.cumsum(free, axis=1) > m[:, None], axis=1)


class Kernel:
    """The rules over the batch whose state is in these arrays (held, never copied)."""

    _ready = False  # a kernel whose set-up failed, or never ran, refuses every call

    def __init__(self, width, height, grid, agent_cell, cube_cell, left_tick, left_rank, agent_colour,
                 agent_present, cube_colour, inner, blank, cell_x, cell_y, seeds, needs_both_colours,
                 fusion_reward, respawn_delay) -> None:
        self._ready = False
        W, H = buffers.integer(width, buffers.SSIZE_BITS), buffers.integer(height, buffers.SSIZE_BITS)
        if W < 3 or H < 3:
            raise ValueError(f"the grid is {W}x{H}; it must be at least 3x3")
        pw, n_cells = W + 2, (W + 2) * (H + 2)
        B = memoryview(seeds).nbytes // 8
        A = memoryview(agent_colour).nbytes
        C = memoryview(cube_colour).nbytes
        self._grid = buffers.view(grid, "grid", "i", 4, B * n_cells, True).reshape(B, n_cells)
        self._ac = buffers.view(agent_cell, "agent_cell", "i", 8, B * A, True).reshape(B, A)
        self._cc = buffers.view(cube_cell, "cube_cell", "i", 8, B * C, True).reshape(B, C)
        self._left_tick = buffers.view(left_tick, "left_tick", "i", 8, B * C, True).reshape(B, C)
        self._left_rank = buffers.view(left_rank, "left_rank", "i", 8, B * C, True).reshape(B, C)
        self._agent_colour = buffers.view(agent_colour, "agent_colour", "i", 1, A, False)
        self._present = buffers.view(agent_present, "agent_present", "b", 1, A, False)
        self._cube_colour = buffers.view(cube_colour, "cube_colour", "i", 1, C, False)
        self._inner = buffers.view(inner, "inner", "b", 1, n_cells, False)
        self._blank = buffers.view(blank, "blank", "i", 4, n_cells, False)
        self._cell_x = buffers.view(cell_x, "cell_x", "i", 8, n_cells, False)
        self._cell_y = buffers.view(cell_y, "cell_y", "i", 8, n_cells, False)
        seeds = buffers.view(seeds, "seeds", "u", 8, B, False)
        for what, colours in (("agent", self._agent_colour), ("cube", self._cube_colour)):
            bad = np.flatnonzero((colours != 0) & (colours != 1))
            if bad.size:
                raise ValueError(f"{what} {bad[0]} has colour {colours[bad[0]]}; colours are 0 (yellow) and 1 (blue)")
        self.B, self.A, self.C, self.W, self.H, self.pw = B, A, C, W, H, pw
        self._steps = np.array([-pw, 1, pw, -1], dtype=np.int64)
        self._needs_both = bool(needs_both_colours)
        self._reward = float(fusion_reward)
        self._delay = buffers.integer(respawn_delay, buffers.INT64_BITS)
        # key(seeds[b], stream) for every stream: the prefix of every draw of world b
        self._prefix = extend(draws.key(seeds)[:, None], np.arange(_N_STREAMS)[None, :])
        cells = np.arange(n_cells)
        self._on_grid = np.flatnonzero((self._cell_x[cells] >= 0) & (self._cell_x[cells] < W)
                                       & (self._cell_y[cells] >= 0) & (self._cell_y[cells] < H))
        self._inner_cells = np.flatnonzero(self._inner)
        self._rows = np.arange(B)
        self._ready = True

    def _tick_key(self, stream: int, tick: int) -> np.ndarray:
        """key(seed_b, stream, tick) of every world, (B,) uint64."""
        return extend(self._prefix[:, stream], tick)

    # ------------------------------------------------------------------ one tick

    def step(self, tick, actions, rewards, fusions) -> None:
        """One tick of spec section 2 in every world (see _kernel.c's step)."""
        buffers.check_ready(self._ready)
        tick = buffers.integer(tick, buffers.INT64_BITS)
        B, A = self.B, self.A
        act = buffers.view(actions, "actions", "i", 8, B * A, False).reshape(B, A)
        rw = buffers.view(rewards, "rewards", "f", 8, B * A, True).reshape(B, A)
        fu = buffers.view(fusions, "fusions", "i", 8, B, True)
        if ((act < NO_ACTION) | (act > 3))[:, self._present].any():
            raise ValueError("actions must be 0 (N), 1 (E), 2 (S), 3 (W) or NO_ACTION (-1)")
        roster = np.flatnonzero(self._present)
        rw[:] = 0.0
        fused = np.zeros((B, A), dtype=bool)
        fu[:] = self._fuse(tick, act, rw, fused, roster)
        self._move(tick, act, fused, roster)
        self._respawn(tick)

    def _fuse(self, tick: int, act: np.ndarray, rw: np.ndarray, fused: np.ndarray, roster: np.ndarray) -> np.ndarray:
        """Step 1: fusion candidates (enumerated from their west or north agent, acting E or S)
        taken by increasing key(s, FUSION_ORDER, t, a1), skipping any that shares a cube with
        one already taken.  Returns the fusions of each world."""
        B, g, ac, cc = self.B, self._grid, self._ac, self._cc
        taken = np.zeros(B, dtype=np.int64)
        if self.C < 2 or roster.size == 0:
            return taken
        n_cells = g.shape[1]
        d = act[:, roster]
        cell = ac[:, roster]
        facing = ((d == 1) | (d == 2)) & (cell != NOT_ON_GRID)
        s = self._steps[np.where(facing, d, 0)]
        rows = self._rows[:, None]

        def at(k: int) -> np.ndarray:  # (negative cells, of agents off the grid, index from the end: masked below)
            return g[rows, np.minimum(cell + k * s, n_cells - 1)]

        v1, v2, v3 = at(1), at(2), at(3)
        ok = facing & (v1 >= CUBE_BASE) & (v2 >= CUBE_BASE) & (v3 >= 0) & (v3 < CUBE_BASE)
        c1, c2, a2 = np.where(ok, v1 - CUBE_BASE, 0), np.where(ok, v2 - CUBE_BASE, 0), np.where(ok, v3, 0)
        ok &= self._cube_colour[c1] != self._cube_colour[c2]
        ok &= act[rows, a2] == (d + 2) % 4
        if self._needs_both:
            ok &= self._agent_colour[a2] != self._agent_colour[roster][None, :]
        if not ok.any():
            return taken
        # Candidates in the order they are taken: by key within each world, ties by the order
        # found, which is by agent id.
        keys = extend(self._tick_key(FUSION_ORDER, tick)[:, None], roster[None, :].astype(np.uint64))
        order = np.lexsort((keys, ~ok), axis=1)  # candidates first, then by key; lexsort is stable
        a1 = np.broadcast_to(roster, ok.shape)
        used = np.zeros((B, self.C), dtype=bool)
        for j in range(int(ok.sum(axis=1).max())):
            i = order[:, j]
            b = np.flatnonzero(ok[self._rows, i])
            i = i[b]
            f1, f2 = c1[b, i], c2[b, i]
            b, i, f1, f2 = (x[~(used[b, f1] | used[b, f2])] for x in (b, i, f1, f2))
            used[b, f1] = used[b, f2] = True
            for agent in (a1[b, i], a2[b, i]):
                rw[b, agent] += self._reward
                fused[b, agent] = True
            # the cubes leave the grid west/north one first, fusions in the order taken
            for j_cube, cube in enumerate((f1, f2)):
                g[b, cc[b, cube]] = EMPTY
                cc[b, cube] = NOT_ON_GRID
                self._left_tick[b, cube] = tick
                self._left_rank[b, cube] = 2 * taken[b] + j_cube
            taken[b] += 1
        return taken

    def _move(self, tick: int, act: np.ndarray, fused: np.ndarray, roster: np.ndarray) -> None:
        """Step 2: the agents that did not fuse act one at a time, by increasing
        key(s, MOVE_ORDER, t, id), each pushing the run of objects before it."""
        if roster.size == 0:
            return
        g, ac, cc, inner = self._grid, self._ac, self._cc, self._inner
        keys = extend(self._tick_key(MOVE_ORDER, tick)[:, None], roster[None, :].astype(np.uint64))
        order = roster[np.argsort(keys, axis=1, kind="stable")]
        for turn in range(roster.size):
            a = order[:, turn]
            b = self._rows
            here = ac[b, a]
            moving = ~fused[b, a] & (here != NOT_ON_GRID) & (act[b, a] != NO_ACTION)
            b, a, here = b[moving], a[moving], here[moving]
            s = self._steps[act[b, a]]
            # The run of occupied cells from here + s; a cube of it must not land on a border
            # cell; the wall ring ends every run.
            end = here + s
            walking = np.ones(b.size, dtype=bool)
            free = np.zeros(b.size, dtype=bool)
            while walking.any():
                w = np.flatnonzero(walking)
                v = g[b[w], end[w]]
                stuck = (v >= CUBE_BASE) & ~inner[np.minimum(end[w] + s[w], inner.size - 1)]
                stopped = (v < 0) | stuck
                free[w[stopped]] = (v[stopped] == EMPTY) & ~stuck[stopped]
                walking[w[stopped]] = False
                end[w[~stopped]] += s[w[~stopped]]
            b, a, here, s, end = b[free], a[free], here[free], s[free], end[free]
            # from the far end of the run back to the agent, each object one step on
            length = (end - here) // s - 1
            for k in range(int(length.max(initial=0)), 0, -1):
                m = length >= k
                bm, p, sm = b[m], here[m] + k * s[m], s[m]
                v = g[bm, p]
                g[bm, p + sm] = v
                cube = v >= CUBE_BASE
                cc[bm[cube], v[cube] - CUBE_BASE] += sm[cube]
                ac[bm[~cube], v[~cube]] += sm[~cube]
            g[b, here + s] = a
            g[b, here] = EMPTY
            ac[b, a] += s

    def _respawn(self, tick: int) -> None:
        """Step 3: the cubes due at the end of tick t come back, in the order they left, each
        on the m-th still empty inner cell (reading order), m = floor(u * cells still empty)."""
        if self.C == 0:
            return
        cc, g = self._cc, self._grid
        due = (cc == NOT_ON_GRID) & (self._left_tick + self._delay <= tick)
        if not due.any():
            return
        n_due = due.sum(axis=1)
        rank = np.where(due, self._left_tick * (2 * self.C) + self._left_rank, _FAR)
        order = np.argsort(rank, axis=1, kind="stable")
        h = self._tick_key(RESPAWN, tick)
        for r in range(int(n_due.max())):
            b = np.flatnonzero(n_due > r)
            free = g[b][:, self._inner_cells] == EMPTY
            empty = free.sum(axis=1)
            b, free, empty = b[empty > 0], free[empty > 0], empty[empty > 0]  # with no room, the rest wait
            if b.size == 0:
                return
            c = order[b, r]
            m = (draws.uniform(extend(h[b], c)) * empty.astype(np.float64)).astype(np.int64)
            cell = self._inner_cells[_mth_free(free, m)]
            g[b, cell] = CUBE_BASE + c
            cc[b, c] = cell

    # ------------------------------------------------------------------ placement

    def place(self, tick) -> None:
        """Spec 5's random placement in every world: cubes by id on the m-th empty inner cell
        (PLACE_CUBE), then present agents by id on the m-th empty cell (PLACE_AGENT)."""
        buffers.check_ready(self._ready)
        tick = buffers.integer(tick, buffers.INT64_BITS)
        agents = np.flatnonzero(self._present)
        if self.C > self._inner_cells.size or agents.size + self.C > self.W * self.H:
            raise ValueError(_NO_ROOM)
        g, b = self._grid, self._rows
        g[:] = self._blank
        self._ac[:] = NOT_ON_GRID
        h = self._tick_key(PLACE_CUBE, tick)
        for c in range(self.C):
            free = g[:, self._inner_cells] == EMPTY
            m = (draws.uniform(extend(h, c)) * float(self._inner_cells.size - c)).astype(np.int64)
            cell = self._inner_cells[_mth_free(free, m)]
            g[b, cell] = CUBE_BASE + c
            self._cc[:, c] = cell
        h = self._tick_key(PLACE_AGENT, tick)
        for n, a in enumerate(agents, start=self.C):
            free = g[:, self._on_grid] == EMPTY
            m = (draws.uniform(extend(h, int(a))) * float(self.W * self.H - n)).astype(np.int64)
            cell = self._on_grid[_mth_free(free, m)]
            g[b, cell] = a
            self._ac[:, a] = cell

    def random_cells(self, tick, agent, cells) -> None:
        """The cell a joining agent `agent` takes in each world: the m-th empty cell,
        m = floor(u * empty cells), u from key(s, PLACE_AGENT, tick, agent); written to cells
        (B,) int64.  Nothing else changes."""
        buffers.check_ready(self._ready)
        tick, agent = buffers.integer(tick, buffers.INT64_BITS), buffers.integer(agent, buffers.INT64_BITS)
        out = buffers.view(cells, "cells", "i", 8, self.B, True)
        free = self._grid[:, self._on_grid] == EMPTY
        empty = free.sum(axis=1)
        if (empty == 0).any():
            raise ValueError(_NO_ROOM)
        m = (draws.uniform(extend(self._tick_key(PLACE_AGENT, tick), np.uint64(agent % 2**64)))
             * empty.astype(np.float64)).astype(np.int64)
        out[:] = self._on_grid[_mth_free(free, m)]

    # ------------------------------------------------------------------ perception

    def perceive(self, out) -> None:
        """Every agent's perception (spec section 3) as its raw index, into out (B, A) int64;
        ABSENT (-1) for a slot not in the world."""
        buffers.check_ready(self._ready)
        B, A = self.B, self.A
        raw = buffers.view(out, "out", "i", 8, B * A, True).reshape(B, A)
        raw[:] = ABSENT
        agents = np.flatnonzero(self._present)
        if agents.size == 0:
            return
        ac = self._ac[:, agents]
        placed = ac != NOT_ON_GRID
        ax, ay = self._cell_x[ac], self._cell_y[ac]
        cc = self._cc
        cube_placed = cc != NOT_ON_GRID
        cx, cy = self._cell_x[cc], self._cell_y[cc]
        colour = self._agent_colour[agents]
        # The nearest agent of the other colour: squared distances (B, me, other), the lowest id on ties.
        dx, dy = ax[:, None, :] - ax[:, :, None], ay[:, None, :] - ay[:, :, None]
        oa = self._nearest_direction(dx, dy, placed[:, None, :] & (colour[None, :] != colour[:, None])[None],
                                     _direction4)
        parts = [oa]
        nears = []
        for cube_colour in (0, 1):
            mine = self._cube_colour == cube_colour
            dx = cx[:, None, mine] - ax[:, :, None]
            dy = cy[:, None, mine] - ay[:, :, None]
            visible = np.broadcast_to(cube_placed[:, None, mine], dx.shape)
            parts.append(self._nearest_direction(dx, dy, visible, _sector8))
            nears.append((visible & (dx * dx + dy * dy <= 2)).any(axis=2).astype(np.int64))
        index = (((parts[0] * 8 + parts[1]) * 8 + parts[2]) * 2 + nears[0]) * 2 + nears[1]
        mine = raw[:, agents]
        mine[placed] = index[placed]
        raw[:, agents] = mine

    @staticmethod
    def _nearest_direction(dx: np.ndarray, dy: np.ndarray, visible: np.ndarray, direction) -> np.ndarray:
        """direction(offset) of the nearest visible object (the first on ties), 0 where none."""
        shape, k = dx.shape[:2], dx.shape[2]
        if k == 0:
            return np.zeros(shape, dtype=np.int64)
        dx, dy, visible = dx.reshape(-1, k), dy.reshape(-1, k), visible.reshape(-1, k)
        j = np.where(visible, dx * dx + dy * dy, _FAR).argmin(axis=1)
        r = np.arange(len(j))
        return np.where(visible[r, j], direction(dx[r, j], dy[r, j]), 0).reshape(shape)


# Scalar entry points, for the tests, as the compiled module has them.

def direction4(dx: int, dy: int) -> int:
    """dir(oa) of an offset, as the kernel computes it."""
    return int(_direction4(dx, dy))


def sector8(dx: int, dy: int) -> int:
    """dir(cy) of an offset, as the kernel computes it."""
    return int(_sector8(dx, dy))


def key(seed: int, *counters: int) -> int:
    """protocol.draws.key as the kernel computes it (every argument taken mod 2**64)."""
    return int(draws.key(np.uint64(seed % 2**64), *(np.uint64(c % 2**64) for c in counters))[0])


def uniform(k: int) -> float:
    """protocol.draws.uniform as the kernel computes it."""
    return float(draws.uniform(np.array([k % 2**64], dtype=np.uint64))[0])
