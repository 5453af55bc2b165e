"""The raw observation index the world sends to each agent (spec section 3).

    raw = (((oa * 8 + cy) * 8 + cb) * 2 + ny) * 2 + nb          in 0..1023

oa in 0..3 (N, E, S, W: the nearest agent of the other colour), cy and cb in 0..7 (N, NE,
E, SE, S, SW, W, NW: the nearest yellow and blue cube), ny and nb in {0, 1} (a yellow or
blue cube in one of the 8 cells around).  Written once here: the world encodes with
`raw_index`, learners decode with `parts`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

N_RAW_OBSERVATIONS = 1024


class Parts(NamedTuple):
    oa: np.ndarray
    cy: np.ndarray
    cb: np.ndarray
    ny: np.ndarray
    nb: np.ndarray


def raw_index(oa, cy, cb, ny, nb):
    """The five perceptions -> the raw index in 0..1023 (ints or integer arrays)."""
    return (((oa * 8 + cy) * 8 + cb) * 2 + ny) * 2 + nb


def parts(raw) -> Parts:
    """The raw index -> its five perceptions (ints or integer arrays)."""
    raw = np.asarray(raw)
    return Parts(raw >> 8, (raw >> 5) & 7, (raw >> 2) & 7, (raw >> 1) & 1, raw & 1)
