"""The numpy twin of the rules kernel (world_service/_kernel_py.py) against the compiled kernel,
bit for bit: the same state after every placement, tick, join and leave, the same rewards,
fusions and perceptions, on crowded batches of every size and rule set.  (Both also run the
reference-model tests: `make test` runs those again with IGRL_PURE_PYTHON=1.)"""

from __future__ import annotations

import numpy as np
import pytest

from protocol.seeds import world_seeds
from world_service import _kernel_py
from world_service.engine import CUBE_BASE, NO_ACTION, CubeWorld
from world_service.maps import Placement, WorldMap
from world_service.perception import perceive
from world_service.rules import Rules

compiled = pytest.importorskip("world_service._kernel", reason="the compiled kernel is not built")


class CompiledWorld(CubeWorld):
    kernels = compiled


class TwinWorld(CubeWorld):
    kernels = _kernel_py


STATE = ("grid", "agent_cell", "cube_cell", "cube_left_tick", "cube_left_rank", "agent_present")


def assert_same_state(a: CubeWorld, b: CubeWorld) -> None:
    for name in STATE:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(perceive(a).raw, perceive(b).raw)


def pair(rng: np.random.Generator) -> tuple[CubeWorld, CubeWorld]:
    width, height = (int(v) for v in rng.integers(3, 9, size=2))
    n_cubes = int(rng.integers(0, min((width - 2) * (height - 2), 8) + 1))
    n_agents = int(rng.integers(1, min(width * height - n_cubes, 12) + 1))
    agents, cubes = rng.integers(0, 2, size=n_agents), rng.integers(0, 2, size=n_cubes)
    rules = Rules(fusion_needs_both_agent_colours=bool(rng.integers(2)), fusion_reward=float(rng.choice([5.0, 0.3])),
                  respawn_delay=int(rng.choice([0, 1, 4])))
    seeds = world_seeds(int(rng.integers(2**40)), int(rng.integers(1, 9)))
    return (CompiledWorld(width, height, seeds, agents, cubes, rules),
            TwinWorld(width, height, seeds, agents, cubes, rules))


def pushy_actions(rng: np.random.Generator, world: CubeWorld) -> np.ndarray:
    """Random actions, but mostly toward an adjacent cube, and some NO_ACTION: pushes, runs,
    fusions and fusion candidates sharing a cube are frequent."""
    actions = rng.integers(0, 4, size=world.shape)
    steps = np.array([-world.pw, 1, world.pw, -1])
    cells = np.where(world.agent_cell >= 0, world.agent_cell, 0)
    for d in rng.permutation(4):
        beside = np.take_along_axis(world.grid, cells + steps[d], axis=1) >= CUBE_BASE
        actions[beside & (rng.random(world.shape) < 0.8)] = d
    actions[rng.random(world.shape) < 0.08] = NO_ACTION
    return actions


def test_the_twin_plays_every_rule_as_the_compiled_kernel_does():
    rng = np.random.default_rng(20261215)
    fusions = joins = 0
    for case in range(150):
        a, b = pair(rng)
        a.place_randomly()
        b.place_randomly()
        assert_same_state(a, b)
        for _ in range(60):
            event = rng.random()
            if event < 0.03 and a.agent_present.sum() > 1:
                agent = int(rng.choice(np.flatnonzero(a.agent_present)))
                a.remove_agent(agent)
                b.remove_agent(agent)
            elif event < 0.06 and (a.grid == -1).sum(axis=1).min() > 0:
                colour = int(rng.integers(2))
                assert a.add_agent(colour) == b.add_agent(colour)
                joins += 1
            elif event < 0.08 and a.agent_present.sum() + a.n_cubes <= a.width * a.height:
                a.place_randomly()
                b.place_randomly()
            actions = pushy_actions(rng, a)
            ra, rb = a.step(actions), b.step(actions)
            assert np.array_equal(ra.rewards, rb.rewards) and np.array_equal(ra.fusions, rb.fusions)
            fusions += int(ra.fusions.sum())
            assert_same_state(a, b)
    assert fusions > 500 and joins > 50  # the rare paths ran


def test_two_fusions_sharing_a_cube_are_settled_as_the_compiled_kernel_settles_them():
    """A yellow cube with a blue one east of it and another south of it, an agent pair on each
    line: one fusion is taken, by the key order of the tick, in 64 worlds."""
    agents = (Placement(1, 0, 0), Placement(0, 1, 0), Placement(3, 1, 1), Placement(1, 3, 1))
    cubes = (Placement(1, 1, 0), Placement(2, 1, 1), Placement(1, 2, 1))
    world_map = WorldMap(5, 5, agents, cubes)
    a, b = (kind.from_map(world_map, world_seeds(7, 64)) for kind in (CompiledWorld, TwinWorld))
    actions = np.tile([2, 1, 3, 0], (64, 1))  # S, E, W, N: toward the cubes
    ra, rb = a.step(actions), b.step(actions)
    assert np.array_equal(ra.rewards, rb.rewards) and (ra.fusions == 1).all()
    assert len(set(map(tuple, ra.rewards.tolist()))) == 2  # both fusions were taken, in some worlds
    assert_same_state(a, b)


def test_the_twin_refuses_what_the_compiled_kernel_refuses():
    for world in (CompiledWorld(4, 4, world_seeds(1, 2), [0, 1], [0, 1]),
                  TwinWorld(4, 4, world_seeds(1, 2), [0, 1], [0, 1])):
        world.place_randomly()
        with pytest.raises(ValueError, match="actions must be"):
            world.step(np.full(world.shape, 4))
        with pytest.raises(ValueError, match="actions: expected 4 items"):
            world.kernel.step(0, np.zeros(3, dtype=np.int64), np.zeros(4), np.zeros(2, dtype=np.int64))
        with pytest.raises(ValueError, match="agent 0 has colour 2"):
            type(world)(4, 4, world_seeds(1, 1), [2], [])
        crowded = type(world)(3, 3, world_seeds(1, 1), [0] * 9, [0])
        with pytest.raises(ValueError, match="no free cell"):
            crowded.place_randomly()


def test_the_twin_draws_and_directions_are_the_compiled_ones():
    rng = np.random.default_rng(5)
    for _ in range(200):
        seed, *counters = (int(c) for c in rng.integers(0, 2**63, size=int(rng.integers(1, 5))))
        k = compiled.key(seed, *counters)
        assert _kernel_py.key(seed, *counters) == k
        assert _kernel_py.uniform(k) == compiled.uniform(k)
    for dx in range(-30, 31):
        for dy in range(-30, 31):
            assert _kernel_py.direction4(dx, dy) == compiled.direction4(dx, dy)
            assert _kernel_py.sector8(dx, dy) == compiled.sector8(dx, dy)
