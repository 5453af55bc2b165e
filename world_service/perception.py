"""What each agent perceives (spec section 3), batched, and the raw observation index.

Distances and directions come from lookup tables indexed by the offset between two cells,
built once per grid size, so a batch of perceptions costs a few gathers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .engine import NOT_ON_GRID, CubeWorld
from .rules import BLUE, YELLOW

N_RAW_OBSERVATIONS = 1024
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


def raw_index(oa, cy, cb, ny, nb):
    """The spec's raw observation index in 0..1023."""
    return (((oa * 8 + cy) * 8 + cb) * 2 + ny) * 2 + nb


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


def perceive(world: CubeWorld) -> Perception:
    """Every agent's perception of the current state."""
    tables = _offset_tables(world.width, world.height)
    rows = np.arange(world.batch)[:, None]
    code = tables.code[world.agent_cell]  # (B, A); meaningless where the slot is absent
    present = world.agent_present
    colour = world.agent_colour

    # dir(oa): nearest present agent of the other colour, ties to the lowest id (argmin).
    diff = code[:, None, :] - code[:, :, None] + tables.offset  # [b, me, other]
    other = (colour[None, :] != colour[:, None]) & present[None, :]
    nearest = np.argmin(np.where(other[None], tables.dist2[diff], _FAR), axis=2)
    oa = tables.dir4[code[rows, nearest] - code + tables.offset]
    oa = np.where(other.any(axis=1)[None, :], oa, 0)

    senses = []
    for c in (YELLOW, BLUE):
        cells = world.cube_cell[:, world.cube_colour == c]  # (B, C_c)
        if cells.shape[1] == 0:
            zero = np.zeros_like(oa)
            senses.append((zero, zero))
            continue
        on_grid = cells != NOT_ON_GRID
        diff = tables.code[cells][:, None, :] - code[:, :, None] + tables.offset  # [b, me, cube]
        if cells.shape[1] == 1:
            closest = diff[:, :, 0]
        else:
            nearest = np.argmin(np.where(on_grid[:, None, :], tables.dist2[diff], _FAR), axis=2)
            closest = np.take_along_axis(diff, nearest[..., None], axis=2)[..., 0]
        any_cube = on_grid.any(axis=1)[:, None]
        sector = np.where(any_cube, tables.sector8[closest], 0)
        near = (tables.adjacent[diff] & on_grid[:, None, :]).any(axis=2).astype(np.int64)
        senses.append((sector, near))
    (cy, ny), (cb, nb) = senses
    if present.all():
        return Perception(oa, cy, cb, ny, nb)
    absent = ~present[None, :]

    def masked(a):
        return np.where(absent, ABSENT, a)

    return Perception(masked(oa), masked(cy), masked(cb), masked(ny), masked(nb))
