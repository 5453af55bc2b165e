"""What each agent perceives (spec section 3), batched, and the raw observation index.

Directions come from lookup tables indexed by the offset (dx, dy), built once per grid
size, so a batch of perceptions costs a few gathers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .engine import NOT_ON_GRID, CubeWorld
from .rules import BLUE, YELLOW

N_RAW_OBSERVATIONS = 1024
ABSENT = -1  # the observation of an agent slot that is not in the world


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


@lru_cache(maxsize=32)
def _direction_tables(span_x: int, span_y: int) -> tuple[np.ndarray, np.ndarray]:
    """DIR4 and SECTOR8 over offsets dx in [-span_x, span_x], dy in [-span_y, span_y]."""
    d4 = np.zeros((2 * span_y + 1, 2 * span_x + 1), dtype=np.int64)
    s8 = np.zeros_like(d4)
    for dy in range(-span_y, span_y + 1):
        for dx in range(-span_x, span_x + 1):
            d4[dy + span_y, dx + span_x] = direction4(dx, dy)
            s8[dy + span_y, dx + span_x] = sector8(dx, dy)
    return d4.ravel(), s8.ravel()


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
    span_x, span_y = world.width + 1, world.height + 1
    d4, s8 = _direction_tables(span_x, span_y)
    stride = 2 * span_x + 1
    ax = world.cell_x[world.agent_cell]  # (B, A); meaningless where the slot is absent
    ay = world.cell_y[world.agent_cell]
    present = world.agent_present
    colour = world.agent_colour

    # dir(oa): nearest present agent of the other colour, ties to the lowest id.
    dx = ax[:, None, :] - ax[:, :, None]
    dy = ay[:, None, :] - ay[:, :, None]
    other = (colour[None, :] != colour[:, None]) & present[None, :]
    d2 = np.where(other[None], dx * dx + dy * dy, np.iinfo(np.int64).max)
    nearest = np.argmin(d2, axis=2)[..., None]
    offset = (np.take_along_axis(dy, nearest, 2) + span_y) * stride + np.take_along_axis(dx, nearest, 2) + span_x
    oa = np.where(other.any(axis=1)[None, :], d4[offset[..., 0]], 0)

    absent = ~present[None, :]

    def masked(a):
        return np.where(absent, ABSENT, a.astype(np.int64))

    if world.n_cubes == 0:
        zero = np.zeros_like(oa)
        return Perception(masked(oa), masked(zero), masked(zero), masked(zero), masked(zero))
    on_grid = world.cube_cell != NOT_ON_GRID  # (B, C)
    cx = world.cell_x[world.cube_cell]
    cyy = world.cell_y[world.cube_cell]
    cdx = cx[:, None, :] - ax[:, :, None]  # (B, A, C)
    cdy = cyy[:, None, :] - ay[:, :, None]
    adjacent = (np.abs(cdx) <= 1) & (np.abs(cdy) <= 1)
    cd2 = cdx * cdx + cdy * cdy
    cube_offset = (cdy + span_y) * stride + cdx + span_x
    per_colour = []
    for c in (YELLOW, BLUE):
        mine = on_grid & (world.cube_colour == c)[None, :]  # (B, C)
        d2c = np.where(mine[:, None, :], cd2, np.iinfo(np.int64).max)
        nearest = np.argmin(d2c, axis=2)[..., None]
        sector = s8[np.take_along_axis(cube_offset, nearest, 2)[..., 0]]
        any_cube = mine.any(axis=1)[:, None]
        per_colour.append((np.where(any_cube, sector, 0), (adjacent & mine[:, None, :]).any(axis=2)))
    (cy, ny), (cb, nb) = per_colour
    return Perception(masked(oa), masked(cy), masked(cb), masked(ny), masked(nb))
