"""Counter-based random draws shared by the world and every agent.

Every random number of a run is a pure function of (seed, stream, counter, counter):
no generator state is carried between ticks, so a replica of a batch, a batch of one,
or an agent living in its own process all draw the same numbers.  The hash is the
SplitMix64 finaliser applied once per key component; a learner written in another
language reproduces a run by implementing `key` and `uniform` as below.

    mix(x)    = x ^= x >> 30; x *= 0xBF58476D1CE4E5B9; x ^= x >> 27;
                x *= 0x94D049BB133111EB; x ^= x >> 31          (all mod 2**64)
    key(s, c1, c2, ...) = mix(...mix(mix(s + GOLDEN) + c1 * GOLDEN + GOLDEN)...)
    uniform(k) = (k >> 11) * 2**-53                             (in [0, 1))
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = (np.uint64(s) for s in (30, 27, 31, 11))
_TO_UNIT = 2.0**-53


class Stream(IntEnum):
    """What a draw is for; the first counter after the seed."""

    WORLD = 0  # counters: world index in the run (key(run seed, WORLD, b) is a world seed)
    ACTION = 1  # counters: agent id, tick
    MOVE_ORDER = 2  # counters: tick, agent id
    FUSION_ORDER = 3  # counters: tick, id of the candidate's west/north agent
    RESPAWN = 4  # counters: tick, cube id
    PLACE_CUBE = 5  # counters: tick, cube id
    PLACE_AGENT = 6  # counters: tick, agent id
    DERIVED = 7  # counters: what for (run seeds of an experiment's phases, protocol.seeds.derived_seed)


def _mix(x: np.ndarray) -> np.ndarray:
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


def key(seed, *counters) -> np.ndarray:
    """Hash a seed and any number of counters (ints or integer arrays, broadcast) to uint64."""
    h = _mix(np.atleast_1d(np.asarray(seed, dtype=np.uint64)) + GOLDEN)
    for c in counters:
        h = extend(h, c)
    return h


def extend(h: np.ndarray, counter) -> np.ndarray:
    """key(seed, *cs, counter) from h = key(seed, *cs), for hot loops that reuse a prefix.

    Everything is a uint64 array (never a numpy scalar), so arithmetic wraps mod 2**64
    silently, as the hash wants."""
    c = np.atleast_1d(np.asarray(counter).astype(np.uint64))
    return _mix(h + c * GOLDEN + GOLDEN)


def uniform(k: np.ndarray) -> np.ndarray:
    """Map uint64 keys to floats in [0, 1) with 53 random bits."""
    return (k >> _S11).astype(np.float64) * _TO_UNIT
