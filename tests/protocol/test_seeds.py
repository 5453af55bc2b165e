"""Run and world seeds: every integer of 0..2**64 - 1, and nothing else."""

import numpy as np
import pytest

from protocol.seeds import MAX_SEED, check_seed, world_seeds


def test_seeds_are_the_integers_of_64_bits():
    for seed in (0, 1, MAX_SEED, np.uint64(MAX_SEED)):
        assert check_seed(seed) == int(seed)
    assert MAX_SEED == 2**64 - 1 and len(set(world_seeds(MAX_SEED, 3).tolist())) == 3
    for bad in (-1, 2**64, True, 1.0, "1"):
        with pytest.raises(ValueError, match="0..2\\*\\*64-1"):
            check_seed(bad)
