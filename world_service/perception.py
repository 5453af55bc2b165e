"""What each agent perceives (spec section 3), batched, and the raw observation index.

Distances and directions come from lookup tables indexed by the offset between two cells,
built once per grid size, so a batch of perceptions costs a few gathers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from protocol.observations import N_RAW_OBSERVATIONS, raw_index

from .engine import NOT_ON_GRID, CubeWorld
from .rules import BLUE, YELLOW

__all__ = ["N_RAW_OBSERVATIONS", "ABSENT", "Perception", "perceive", "raw_index", "direction4", "sector8"]
ABSENT = -1  # the observation of an agent slot that is not in the world
_FAR = np.iinfo(np.int64).max


def direction4(dx: int, dy: int) -> int:
    """dir(oa): the dominant axis; an exact diagonal turns clockwise-first (NE->N, SE->E...)."""
    if abs(dx) > abs(dy):
        return 1 if dx > 0 else 3
    if abs(dy) > abs(dx):
        return 2 if dy > 0 else 0
    if dx == 0:
        return 0
    return {(1, -1): 0, (1, 1): 1, (-1, 1): 2, (-1, -1): 3}[(int(np.sign(dx)), int(np.sign(dy)))]


def sector8(dx: int, dy: int) -> int:
    """dir(cy), dir(cb): round(atan2(dx, -dy) / 45 deg) mod 8, clockwise from N."""
    return int(np.round(np.degrees(np.arctan2(dx, -dy)) / 45.0)) % 8


@dataclass(frozen=True)
class _OffsetTables:
    """Squared distance, dir4, sector8 and adjacency, indexed by a difference of cell codes.

    A padded cell (px, py) has code py * S + px, with S wide enough that the difference of
    two codes names the offset (dx, dy) uniquely; `offset` makes the index non-negative.
    """

    code: np.ndarray
    offset: int
    dist2: np.ndarray
    dir4: np.ndarray
    sector8: np.ndarray
    adjacent: np.ndarray


@lru_cache(maxsize=32)
def _offset_tables(width: int, height: int) -> _OffsetTables:
    pw, ph = width + 2, height + 2
    stride = 2 * pw - 1
    cells = np.arange(pw * ph)
    code = (cells // pw) * stride + cells % pw
    span_x, span_y = pw - 1, ph - 1
    size = (2 * span_y + 1) * stride
    dist2 = np.zeros(size, dtype=np.int64)
    dir4 = np.zeros(size, dtype=np.int64)
    sect = np.zeros(size, dtype=np.int64)
    adjacent = np.zeros(size, dtype=bool)
    offset = span_y * stride + span_x
    for dy in range(-span_y, span_y + 1):
        for dx in range(-span_x, span_x + 1):
            i = dy * stride + dx + offset
            dist2[i] = dx * dx + dy * dy
            dir4[i] = direction4(dx, dy)
            sect[i] = sector8(dx, dy)
            adjacent[i] = max(abs(dx), abs(dy)) == 1
    return _OffsetTables(code, offset, dist2, dir4, sect, adjacent)


@dataclass(frozen=True)
class Perception:
    """The five perceptions of every agent slot, (B, A) int arrays; ABSENT where no agent."""

    oa: np.ndarray
    cy: np.ndarray
    cb: np.ndarray
    ny: np.ndarray
    nb: np.ndarray

    @property
    def raw(self) -> np.ndarray:
        index = raw_index(self.oa, self.cy, self.cb, self.ny, self.nb)
        return np.where(self.oa == ABSENT, ABSENT, index)


def _towards(tables: _OffsetTables, me: np.ndarray, targets: np.ndarray, on_grid: np.ndarray | None,
             directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For cell codes `me` (B, M) and `targets` (B, T): the direction to each one's nearest
    target (lowest index on ties; 0, north, when none is on the grid), and all the offsets."""
    diff = targets[:, None, :] - me[:, :, None] + tables.offset  # [b, me, target]
    if targets.shape[1] == 0:
        return np.zeros(me.shape, dtype=np.int64), diff
    if targets.shape[1] == 1:
        closest = diff[:, :, 0]
    else:
        dist2 = tables.dist2[diff]
        if on_grid is not None:
            dist2 = np.where(on_grid[:, None, :], dist2, _FAR)
        closest = np.take_along_axis(diff, np.argmin(dist2, axis=2)[..., None], axis=2)[..., 0]
    direction = directions[closest]
    if on_grid is not None:
        direction = np.where(on_grid.any(axis=1)[:, None], direction, 0)
    return direction, diff


def perceive(world: CubeWorld) -> Perception:
    """Every agent's perception of the current state."""
    tables = _offset_tables(world.width, world.height)
    code = tables.code[world.agent_cell]  # (B, A); meaningless where the slot is absent
    fields = {name: np.full(code.shape, ABSENT, dtype=np.int64) for name in ("oa", "cy", "cb", "ny", "nb")}
    cubes = [world.cube_cell[:, world.cube_colour == c] for c in (YELLOW, BLUE)]
    for colour in (YELLOW, BLUE):
        mine = np.flatnonzero(world.agent_present & (world.agent_colour == colour))
        theirs = np.flatnonzero(world.agent_present & (world.agent_colour != colour))
        if len(mine) == 0:
            continue
        here = code[:, mine]
        fields["oa"][:, mine], _ = _towards(tables, here, code[:, theirs], None, tables.dir4)
        for (sector, near), cells in zip((("cy", "ny"), ("cb", "nb")), cubes):
            on_grid = cells != NOT_ON_GRID
            fields[sector][:, mine], diff = _towards(tables, here, tables.code[cells], on_grid, tables.sector8)
            fields[near][:, mine] = (tables.adjacent[diff] & on_grid[:, None, :]).any(axis=2)
    return Perception(**fields)
