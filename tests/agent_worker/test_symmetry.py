"""The 1024 -> 256 reduction: its formula, and that it really is the world's symmetry."""

import numpy as np

from agent_worker.symmetry import reduce, world_action
from world_service.engine import CubeWorld
from world_service.maps import Placement, WorldMap
from world_service.perception import perceive, raw_index


def test_reduction_formula_on_every_raw_observation():
    raw = np.arange(1024)
    reduced, turns = reduce(raw)
    assert reduced.min() == 0 and reduced.max() == 255
    for r in [0, 1, 37, 300, 555, 1023]:
        oa, cy, cb, ny, nb = r >> 8, (r >> 5) & 7, (r >> 2) & 7, (r >> 1) & 1, r & 1
        assert raw_index(oa, cy, cb, ny, nb) == r
        assert turns[r] == oa
        assert reduced[r] == (((cy - 2 * oa) % 8 * 8 + (cb - 2 * oa) % 8) * 2 + ny) * 2 + nb
    # Each reduced observation comes from exactly one raw observation per turn.
    for k in range(4):
        assert sorted(reduced[turns == k].tolist()) == list(range(256))


def test_turned_actions_go_back_to_the_world_frame():
    assert world_action(np.array([0, 1, 2, 3]), np.array([0, 1, 2, 3])).tolist() == [0, 2, 0, 2]
    assert world_action(np.array([3]), np.array([3])).tolist() == [2]


def rotate(m: WorldMap) -> WorldMap:
    """A quarter turn clockwise of a square map, ids kept."""
    n = m.width

    def turn(p):
        return Placement(n - 1 - p.y, p.x, p.colour)

    return WorldMap(n, n, tuple(map(turn, m.agents)), tuple(map(turn, m.cubes)))


def test_a_rotated_world_gives_the_same_reduced_observation_and_rotated_actions():
    rng = np.random.default_rng(7)
    world = CubeWorld(9, 9, np.arange(200), [0, 1, 0, 1, 1], [0, 1, 1, 0])
    world.place_randomly()
    for b in range(200):
        m = world.snapshot(b)
        obs, turns = reduce(perceive(CubeWorld.from_map(m, [0])).raw[0])
        obs_r, turns_r = reduce(perceive(CubeWorld.from_map(rotate(m), [0])).raw[0])
        assert obs.tolist() == obs_r.tolist()
        assert ((turns + 1) % 4).tolist() == turns_r.tolist()
        turned = rng.integers(0, 4, len(obs))
        assert ((world_action(turned, turns) + 1) % 4).tolist() == world_action(turned, turns_r).tolist()
