"""The symmetry reduction of spec section 3: 1024 raw observations to 256.

The frame is turned by k = dir(oa) quarter turns so that the other agent is always north;
a policy over reduced observations answers in the turned frame, and the world action is
(a' + k) mod 4.  Raw index layout: (((oa * 8 + cy) * 8 + cb) * 2 + ny) * 2 + nb.
"""

from __future__ import annotations

import numpy as np

N_REDUCED_OBSERVATIONS = 256
N_ACTIONS = 4


def _tables() -> tuple[np.ndarray, np.ndarray]:
    raw = np.arange(1024)
    oa, cy, cb = raw >> 8, (raw >> 5) & 7, (raw >> 2) & 7
    ny, nb = (raw >> 1) & 1, raw & 1
    cy_turned, cb_turned = (cy - 2 * oa) % 8, (cb - 2 * oa) % 8
    reduced = ((cy_turned * 8 + cb_turned) * 2 + ny) * 2 + nb
    return reduced, oa


REDUCED_OF_RAW, TURNS_OF_RAW = _tables()


def reduce(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Raw observations -> (reduced observation in 0..255, quarter turns k)."""
    raw = np.asarray(raw)
    if raw.size and (raw.min() < 0 or raw.max() > 1023):
        raise ValueError("raw observations must lie in 0..1023")
    return REDUCED_OF_RAW[raw], TURNS_OF_RAW[raw]


def world_action(turned_action: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """An action chosen in the turned frame, back in the world's frame."""
    return (turned_action + turns) % N_ACTIONS
