"""What each agent perceives (spec section 3), batched, and the raw observation index.

The perception is computed by the compiled kernel (`world_service/_kernel.c`), in one call
for the whole batch, straight from the positions: for each agent, the nearest agent of the
other colour and the nearest cube of each colour by squared distance (ties to the lowest
id), and their directions in integer arithmetic, so that no table is built and any grid
size costs the same.  `direction4` and `sector8` below are the documented definitions the
kernel reproduces exactly (tested for every offset of a 60 x 60 grid and beyond).
"""

from __future__ import annotations

import numpy as np

from protocol.observations import N_RAW_OBSERVATIONS, raw_index

from .engine import CubeWorld, _kernel

__all__ = ["N_RAW_OBSERVATIONS", "ABSENT", "Perception", "perceive", "raw_index", "direction4", "sector8"]
ABSENT = _kernel.ABSENT  # the observation of an agent slot that is not in the world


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


class Perception:
    """The five perceptions of every agent slot and their raw index, (B, A) int64 arrays;
    ABSENT in all of them where no agent is.

    They are views of one (6, B, A) array, `fields`, that the kernel fills in one call."""

    __slots__ = ("fields",)

    def __init__(self, fields: np.ndarray) -> None:
        self.fields = fields

    oa = property(lambda self: self.fields[0], doc="dir(oa), 0..3")
    cy = property(lambda self: self.fields[1], doc="dir(cy), 0..7")
    cb = property(lambda self: self.fields[2], doc="dir(cb), 0..7")
    ny = property(lambda self: self.fields[3], doc="near(cy), 0 or 1")
    nb = property(lambda self: self.fields[4], doc="near(cb), 0 or 1")
    raw = property(lambda self: self.fields[5], doc="the raw index, 0..1023 (protocol.observations)")

    def __repr__(self) -> str:
        return f"Perception(raw={self.raw.tolist()})"


def perceive(world: CubeWorld) -> Perception:
    """Every agent's perception of the current state."""
    fields = np.empty(world._perception_shape, dtype=np.int64)
    world.kernel.perceive(fields)
    return Perception(fields)
