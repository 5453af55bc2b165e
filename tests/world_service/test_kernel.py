"""The compiled kernel: its draws and directions equal the documented Python definitions, and
the engine equals the reference model on crowded states, random placement, joins and large maps."""

import numpy as np
import pytest

from protocol.draws import Stream, key, uniform
from tests.helpers import world_of
from tests.reference_model import RefWorld
from world_service.engine import NO_ACTION, CubeWorld, _kernel
from world_service.maps import Placement, WorldMap
from world_service.perception import direction4, perceive, sector8
from world_service.rules import Rules, alternating_colours


def test_draws_are_protocol_draws_bit_for_bit():
    rng = np.random.default_rng(3)
    for _ in range(300):
        seed = int(rng.integers(0, 2**64, dtype=np.uint64))
        counters = [int(c) for c in rng.integers(0, 2**63, size=int(rng.integers(0, 4)))]
        k = int(key(np.uint64(seed), *counters)[0])
        assert _kernel.key(seed, *counters) == k
        assert _kernel.uniform(k) == float(uniform(np.array([k], dtype=np.uint64))[0])
    assert _kernel.key(2**64 - 1, 2**64 - 1) == int(key(np.uint64(2**64 - 1), np.uint64(2**64 - 1))[0])
    streams = {s.name: int(s) for s in Stream if s.name not in ("WORLD", "ACTION", "DERIVED")}  # the world draws these
    assert streams == {name: getattr(_kernel, name) for name in streams}


def test_directions_equal_the_documented_formulas_for_every_offset_of_a_60x60_grid():
    # Offsets between two cells of a 60 x 60 grid (and of its wall ring) span -61..61.
    for dx in range(-61, 62):
        for dy in range(-61, 62):
            assert _kernel.direction4(dx, dy) == direction4(dx, dy), (dx, dy)
            assert _kernel.sector8(dx, dy) == sector8(dx, dy), (dx, dy)


def test_sectors_equal_the_formula_at_the_closest_offsets_to_every_boundary():
    # The best whole approximations of tan(22.5 deg) = sqrt(2) - 1 are ratios of Pell numbers,
    # p / q = 1/2, 2/5, 5/12, ...: the offsets nearest a sector boundary for their size.
    p, q = 1, 2
    offsets = []
    while q < 5000:
        for near in (p - 1, p, p + 1):
            for far in (q - 1, q, q + 1):
                offsets += [(near, far), (far, near)]
        p, q = q, 2 * q + p
    rng = np.random.default_rng(5)
    offsets += [tuple(int(v) for v in o) for o in rng.integers(-4000, 4001, size=(3000, 2))]
    for ax, ay in offsets:
        for dx, dy in ((ax, ay), (-ax, ay), (ax, -ay), (-ax, -ay)):
            assert _kernel.sector8(dx, dy) == sector8(dx, dy), (dx, dy)
            assert _kernel.direction4(dx, dy) == direction4(dx, dy), (dx, dy)


def assert_same(engine: CubeWorld, b: int, ref: RefWorld) -> None:
    assert engine.snapshot(b) == ref.snapshot()
    p = perceive(engine)
    for i in range(engine.n_agents):
        got = {k: int(getattr(p, k)[b, i]) for k in ("oa", "cy", "cb", "ny", "nb")}
        assert got == (ref.perceive(i) if i in ref.agents else dict.fromkeys(got, -1)), i


@pytest.mark.parametrize("width, height, agents, cubes, delay, cubes_wait", [
    (10, 10, 20, 10, 0, False),  # the Table 2 corner
    (5, 4, 12, 4, 0, True),      # 6 inner cells: fused cubes often find them all taken and wait
    (6, 4, 16, 6, 2, False),     # crowded, with a respawn delay
    (4, 3, 8, 2, 0, True),       # two inner cells, both cubes
])
def test_crowded_batches_match_the_reference_from_random_placement(width, height, agents, cubes, delay, cubes_wait):
    rules = Rules(respawn_delay=delay)
    seeds = 500 + np.arange(6)
    engine = CubeWorld(width, height, seeds, alternating_colours(agents), alternating_colours(cubes), rules)
    engine.tick = 977
    engine.place_randomly()
    refs = [RefWorld.placed_randomly(width, height, int(s), 977, alternating_colours(agents),
                                     alternating_colours(cubes), rules) for s in seeds]
    rng = np.random.default_rng(agents)
    fusions = waits = 0
    for tick in range(120):
        if tick == 60:  # a join on a random empty cell, the same draw in both
            joined = engine.add_agent(1)
            for ref in refs:
                ref.add_agent(1, joined)
        for b, ref in enumerate(refs):
            assert_same(engine, b, ref)
        actions = rng.integers(0, 4, size=(len(seeds), engine.n_agents))
        result = engine.step(actions)
        fusions += int(result.fusions.sum())
        waits += delay == 0 and int((engine.cube_cell == -1).sum())
        for b, ref in enumerate(refs):
            rewards = ref.step(dict(enumerate(actions[b].tolist())))
            assert result.rewards[b].tolist() == [rewards[i] for i in range(engine.n_agents)]
    for b, ref in enumerate(refs):
        assert_same(engine, b, ref)
    assert fusions > 0
    assert waits > 0 or not cubes_wait


def test_world_b_of_a_batch_is_the_batch_of_one_with_its_seed():
    seeds = 40 + np.arange(16)
    colours, cube_colours = alternating_colours(20), alternating_colours(10)
    batch = CubeWorld(10, 10, seeds, colours, cube_colours)
    singles = [CubeWorld(10, 10, [s], colours, cube_colours) for s in seeds]
    rng = np.random.default_rng(0)
    for tick in range(300):
        if tick % 100 == 0:
            for world in [batch, *singles]:
                world.place_randomly()
        actions = rng.integers(0, 4, size=(len(seeds), 20))
        raw = perceive(batch).raw
        result = batch.step(actions)
        for b, single in enumerate(singles):
            assert np.array_equal(perceive(single).raw[0], raw[b])
            alone = single.step(actions[b])
            assert np.array_equal(alone.rewards[0], result.rewards[b]) and alone.fusions[0] == result.fusions[b]
            assert np.array_equal(single.grid[0], batch.grid[b])


def test_a_large_map_perceives_and_steps_without_tables():
    # 2000 x 2000: perception and a tick cost the objects, not the cells.
    size = 2000
    agents = (Placement(3, 5, 0), Placement(1990, 1800, 1), Placement(1000, 1001, 0), Placement(700, 1999, 1))
    cubes = (Placement(1500, 2, 0), Placement(1998, 1998, 1), Placement(999, 1000, 1), Placement(1001, 1002, 0))
    m = WorldMap(size, size, agents, cubes)
    engine = CubeWorld.from_map(m, [9])
    ref = RefWorld.from_map(m, 9)
    assert_same(engine, 0, ref)
    engine.step(np.array([[1, 3, 0, 2]]))
    ref.step({0: 1, 1: 3, 2: 0, 3: 2})
    assert_same(engine, 0, ref)


def test_the_kernel_refuses_arrays_it_cannot_use():
    world = CubeWorld(5, 5, [1], [0, 1], [0, 1])
    with pytest.raises(ValueError, match="actions"):
        world.kernel.step(0, np.zeros(2, dtype=np.int32), np.zeros((1, 2)), np.zeros(1, dtype=np.int64))
    with pytest.raises(ValueError, match="rewards"):
        world.kernel.step(0, np.zeros(2, dtype=np.int64), np.zeros(2, dtype=np.float32), np.zeros(1, dtype=np.int64))
    with pytest.raises(AttributeError):
        world.grid = np.zeros_like(world.grid)  # the kernel holds the arrays: never rebind them
    with pytest.raises(ValueError, match="colour"):
        CubeWorld(5, 5, [1], [0, 2], [0, 1])


def test_an_agent_that_does_not_act_stays_put_can_be_pushed_and_does_not_fuse():
    world = world_of("""
        .......
        .YybB..
        .......
        YB.....
        .......
    """)
    # Agent 0 would fuse with agent 1 but does not act, so agent 1 pushes it west with both
    # cubes; agent 2 pushes agent 3, which does not act either, east.
    result = world.step(np.array([[NO_ACTION, 3, 1, NO_ACTION]]))
    assert result.fusions.tolist() == [0]
    assert [(a.x, a.y) for a in world.snapshot().agents] == [(0, 1), (3, 1), (1, 3), (2, 3)]
    with pytest.raises(ValueError, match="NO_ACTION"):
        world.step(np.array([[-2, 0, 0, 0]]))
