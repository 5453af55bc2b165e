"""Shared helpers: the reference model lives beside the tests, importable by name."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from world_service.engine import CubeWorld  # noqa: E402
from world_service.maps import parse_map  # noqa: E402
from world_service.rules import Rules, parse_action  # noqa: E402


def world_of(text: str, seed: int = 0, rules: Rules = Rules()) -> CubeWorld:
    """A batch of one world from map text (leading newline and indentation allowed)."""
    lines = [line.strip() for line in text.strip("\n").splitlines()]
    return CubeWorld.from_map(parse_map("\n".join(lines)), [seed], rules)


def step_names(world: CubeWorld, names: str):
    """Step with actions given as 'E W N' in agent-id order; returns the tick's result."""
    actions = np.array([[parse_action(a) for a in names.split()]])
    return world.step(actions)
