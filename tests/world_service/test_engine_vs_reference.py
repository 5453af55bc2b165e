"""The batched engine against the scalar reference model, tick by tick, same draws."""

import numpy as np
import pytest

from tests.reference_model import RefWorld
from world_service.engine import NO_ACTION, CubeWorld
from world_service.maps import Placement, WorldMap
from world_service.perception import perceive
from world_service.rules import ACTION_OFFSETS, Rules


def random_map(rng: np.random.Generator) -> WorldMap:
    """Small crowded worlds, so that pushes, runs and fusions are frequent."""
    width, height = rng.integers(3, 8, size=2)
    inner = [(x, y) for y in range(1, height - 1) for x in range(1, width - 1)]
    n_cubes = int(rng.integers(0, min(len(inner), 6) + 1))
    cube_cells = [inner[i] for i in rng.choice(len(inner), n_cubes, replace=False)]
    rest = [(x, y) for y in range(height) for x in range(width) if (x, y) not in cube_cells]
    n_agents = int(rng.integers(1, min(len(rest), 10) + 1))
    agent_cells = [rest[i] for i in rng.choice(len(rest), n_agents, replace=False)]
    # The map format numbers objects in reading order; so does WorldMap's use here.
    agents = tuple(Placement(x, y, int(rng.integers(2))) for x, y in sorted(agent_cells, key=lambda c: (c[1], c[0])))
    cubes = tuple(Placement(x, y, int(rng.integers(2))) for x, y in sorted(cube_cells, key=lambda c: (c[1], c[0])))
    return WorldMap(int(width), int(height), agents, cubes)


def random_rules(rng: np.random.Generator) -> Rules:
    return Rules(
        fusion_needs_both_agent_colours=bool(rng.integers(2)),
        fusion_reward=float(rng.choice([5.0, 1.0])),
        respawn_delay=int(rng.choice([0, 0, 1, 3])),
    )


def pushy_actions(rng: np.random.Generator, m: WorldMap) -> np.ndarray:
    """Random actions, but mostly toward an adjacent cube: fusions become common."""
    cubes = {(c.x, c.y) for c in m.cubes}
    actions = rng.integers(0, 4, size=len(m.agents))
    for i, a in enumerate(m.agents):
        toward = [d for d, (dx, dy) in enumerate(ACTION_OFFSETS) if (a.x + dx, a.y + dy) in cubes]
        if toward and rng.random() < 0.8:
            actions[i] = rng.choice(toward)
        elif rng.random() < 0.1:
            actions[i] = NO_ACTION  # late for its deadline: does not act
    return actions


def assert_same(engine: CubeWorld, b: int, ref: RefWorld) -> None:
    assert engine.snapshot(b) == ref.snapshot()
    p = perceive(engine)
    for i in ref.agents:
        assert {k: int(getattr(p, k)[b, i]) for k in ("oa", "cy", "cb", "ny", "nb")} == ref.perceive(i), i


def test_engine_matches_reference_tick_by_tick_on_generated_states():
    rng = np.random.default_rng(20261214)
    fusions = long_pushes = 0
    for case in range(2000):
        world_map, rules, seed = random_map(rng), random_rules(rng), int(rng.integers(2**40))
        engine = CubeWorld.from_map(world_map, [seed], rules)
        ref = RefWorld.from_map(world_map, seed, rules)
        start = int(rng.integers(0, 1000))
        engine.tick = ref.tick = start
        for _ in range(4):
            before = engine.snapshot()
            actions = pushy_actions(rng, before)
            result = engine.step(actions[None, :])
            rewards = ref.step(dict(enumerate(actions.tolist())))
            assert result.rewards[0].tolist() == [rewards[i] for i in range(len(actions))], case
            assert_same(engine, 0, ref)
            fusions += int(result.fusions[0])
            after = engine.snapshot()
            moved = sum(o1 != o2 for o1, o2 in zip(before.agents + before.cubes, after.agents + after.cubes))
            long_pushes += moved >= 3
    # The generator must actually exercise the rules it checks.
    assert fusions > 100 and long_pushes > 1000, (fusions, long_pushes)


@pytest.mark.parametrize("batch", [1, 16])
def test_every_world_of_a_batch_matches_its_own_reference(batch):
    rng = np.random.default_rng(batch)
    seeds = 1000 + np.arange(batch)
    engine = CubeWorld(6, 5, seeds, [0, 1, 0, 1, 0, 1], [0, 1, 0, 1])
    engine.place_randomly()
    refs = [RefWorld.from_map(engine.snapshot(b), int(seeds[b])) for b in range(batch)]
    for _ in range(200):
        actions = rng.integers(0, 4, size=(batch, engine.n_agents))
        result = engine.step(actions)
        for b, ref in enumerate(refs):
            ref.tick = engine.tick - 1
            rewards = ref.step(dict(enumerate(actions[b].tolist())))
            assert result.rewards[b].tolist() == [rewards[i] for i in range(engine.n_agents)]
            assert_same(engine, b, ref)
