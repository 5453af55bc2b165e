"""How a run's seed becomes the seeds of its worlds and agents (the same in every runtime).

World b of a run with seed S has the world seed

    world_seed(S, b) = key(S, WORLD, b)          (protocol.draws: SplitMix64 over the key)

so two runs with different seeds share no world (a collision needs two 64-bit hashes to
meet), and world b can be rerun alone from (S, b) or from its printed world seed.  Every
random draw of a world and of its agents then hashes that world seed (see `protocol.draws`):
an agent's actions depend only on (world seed, agent id, tick) and its own table, so an
agent living in its own process draws what its in-process twin draws.
"""

from __future__ import annotations

import numpy as np

from .draws import Stream, key

MAX_SEED = 2**64 - 1


def check_seed(seed: int) -> int:
    """A run or world seed: an integer in 0..2**64 - 1."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"a seed is an integer in 0..2**64-1, got {seed!r}")
    return int(seed)


def world_seeds(run_seed: int, batch: int, first: int = 0) -> np.ndarray:
    """World seeds of worlds first .. first + batch - 1 of the run with seed `run_seed`."""
    run_seed = check_seed(run_seed)
    if batch < 0 or first < 0:
        raise ValueError(f"worlds are numbered from 0, got first={first}, batch={batch}")
    return key(np.uint64(run_seed), Stream.WORLD, np.arange(first, first + batch, dtype=np.uint64))


def world_seed(run_seed: int, world: int = 0) -> int:
    """The world seed of world `world` of a run."""
    return int(world_seeds(run_seed, 1, world)[0])


def derived_seed(run_seed: int, *counters: int) -> int:
    """A run seed for one phase of an experiment (training a cell, measuring it...), from the
    experiment's seed and integers naming the phase: key(S, DERIVED, *counters)."""
    return int(key(np.uint64(check_seed(run_seed)), Stream.DERIVED, *counters)[0])
