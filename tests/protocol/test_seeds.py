"""Run and world seeds: every integer of 0..2**64 - 1, and nothing else."""

import re
from pathlib import Path

import numpy as np
import pytest

from protocol.draws import Stream
from protocol.seeds import MAX_SEED, check_seed, derived_seed, world_seeds


def test_seeds_are_the_integers_of_64_bits():
    for seed in (0, 1, MAX_SEED, np.uint64(MAX_SEED)):
        assert check_seed(seed) == int(seed)
    assert MAX_SEED == 2**64 - 1 and len(set(world_seeds(MAX_SEED, 3).tolist())) == 3
    for bad in (-1, 2**64, True, 1.0, "1"):
        with pytest.raises(ValueError, match="0..2\\*\\*64-1"):
            check_seed(bad)
        with pytest.raises(ValueError, match="0..2\\*\\*64-1"):  # an experiment's phases derive from it
            derived_seed(bad, 1, 2)
    assert derived_seed(MAX_SEED, 1, 2) != derived_seed(0, 1, 2)


def test_the_draws_streams_are_the_numbers_docs_rules_md_gives():
    page = (Path(__file__).resolve().parents[2] / "docs" / "rules.md").read_text()
    documented = {name: int(number) for name, number in re.findall(r"`([A-Z_]+)` (\d)\b", page)}
    assert documented == {stream.name: int(stream) for stream in Stream}
