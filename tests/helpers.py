"""Helpers shared by the tests."""

from pathlib import Path

import numpy as np

from world_service.engine import CubeWorld
from world_service.maps import parse_map
from world_service.rules import Rules, parse_action


def world_of(text: str, seed: int = 0, rules: Rules = Rules()) -> CubeWorld:
    """A batch of one world from map text (leading newline and indentation allowed)."""
    lines = [line.strip() for line in text.strip("\n").splitlines()]
    return CubeWorld.from_map(parse_map("\n".join(lines)), [seed], rules)


def step_names(world: CubeWorld, names: str):
    """Step with actions given as 'E W N' in agent-id order; returns the tick's result."""
    actions = np.array([[parse_action(a) for a in names.split()]])
    return world.step(actions)


def workers_ends(run_dir: Path) -> list[str]:
    """The last line of every worker of a run (`... acted N ticks in S s over the local link, why`)."""
    return [line for log in (Path(run_dir) / "logs").glob("*.log") for line in log.read_text().splitlines()
            if " acted " in line]
