"""What each agent perceives (spec section 3), batched, and the raw observation index.

The perception is computed by the compiled kernel (`world_service/_kernel.c`), in one call
for the whole batch, straight from the positions: for each agent, the nearest agent of the
other colour and the nearest cube of each colour by squared distance (ties to the lowest
id), and their directions in integer arithmetic, so that no offset table is built and any
grid size costs the same.  `direction4` and `sector8` below are the documented definitions
the kernel reproduces exactly (tested for every offset of a 60 x 60 grid and beyond).
"""

from __future__ import annotations

import numpy as np

from protocol.observations import N_RAW_OBSERVATIONS, parts, raw_index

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
    """The perceptions of every agent slot, (B, A) int64 arrays; ABSENT in all of them where
    no agent is.

    The kernel computes the raw index only (one number per agent: all that crosses to a
    learner); the five parts are decoded from it on demand (`protocol.observations.parts`)."""

    __slots__ = ("raw",)

    def __init__(self, raw: np.ndarray) -> None:
        self.raw = raw  # the raw index, 0..1023 (protocol.observations)

    def _part(self, i: int) -> np.ndarray:
        return np.where(self.raw == ABSENT, ABSENT, parts(self.raw)[i])

    oa = property(lambda self: self._part(0), doc="dir(oa), 0..3")
    cy = property(lambda self: self._part(1), doc="dir(cy), 0..7")
    cb = property(lambda self: self._part(2), doc="dir(cb), 0..7")
    ny = property(lambda self: self._part(3), doc="near(cy), 0 or 1")
    nb = property(lambda self: self._part(4), doc="near(cb), 0 or 1")

    def __repr__(self) -> str:
        return f"Perception(raw={self.raw.tolist()})"


def perceive(world: CubeWorld) -> Perception:
    """Every agent's perception of the current state."""
    raw = np.empty(world.shape, dtype=np.int64)
    world.kernel.perceive(raw)
    return Perception(raw)
