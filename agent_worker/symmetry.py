"""The symmetry reduction of spec section 3: 1024 raw observations to 256.

The frame is turned by k = dir(oa) quarter turns so that the other agent is always north;
a policy over reduced observations answers in the turned frame, and the world action is
(a' + k) mod 4.  The raw index is decoded by `protocol.observations`.
"""

from __future__ import annotations

import numpy as np

from protocol.observations import N_RAW_OBSERVATIONS, parts

N_REDUCED_OBSERVATIONS = 256
N_ACTIONS = 4


def _tables() -> tuple[np.ndarray, np.ndarray]:
    oa, cy, cb, ny, nb = parts(np.arange(N_RAW_OBSERVATIONS))
    cy_turned, cb_turned = (cy - 2 * oa) % 8, (cb - 2 * oa) % 8
    reduced = ((cy_turned * 8 + cb_turned) * 2 + ny) * 2 + nb
    return reduced, oa


REDUCED_OF_RAW, TURNS_OF_RAW = _tables()


def reduce(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raw observations -> (reduced observation in 0..255, quarter turns k)."""
    raw = np.asarray(raw)
    if raw.size and (raw.min() < 0 or raw.max() >= N_RAW_OBSERVATIONS):
        raise ValueError("raw observations must lie in 0..1023")
    return REDUCED_OF_RAW[raw], TURNS_OF_RAW[raw]


def world_action(turned_action: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """An action chosen in the turned frame, back in the world's frame."""
    return (turned_action + turns) % N_ACTIONS
