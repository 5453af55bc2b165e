"""Perception (spec section 3): sectors, the diagonal and tie rules, missing objects."""

import numpy as np
import pytest

from tests.helpers import world_of
from world_service.engine import CubeWorld
from world_service.maps import Placement, WorldMap
from world_service.perception import ABSENT, direction4, perceive, raw_index, sector8


def lone_agent_with_cube(dx, dy, colour=0):
    """A yellow agent at the centre of a 11x11 world and one cube at offset (dx, dy)."""
    m = WorldMap(11, 11, (Placement(5, 5, 0),), (Placement(5 + dx, 5 + dy, colour),))
    return perceive(CubeWorld.from_map(m, [0]))


@pytest.mark.parametrize(
    "dx, dy, sector",
    [
        (0, -3, 0), (2, -2, 1), (3, 0, 2), (2, 2, 3), (0, 3, 4), (-2, 2, 5), (-3, 0, 6), (-2, -2, 7),
        (1, -3, 0),   # 18.4 deg: N
        (2, -3, 1),   # 33.7 deg: NE
        (3, -1, 2),   # 71.6 deg: E
        (-1, -3, 0),  # -18.4 deg: N
        (-3, -1, 6),  # -71.6 deg: W
    ],
)
def test_every_sector_of_a_yellow_cube(dx, dy, sector):
    p = lone_agent_with_cube(dx, dy)
    assert p.cy.tolist() == [[sector]]
    assert p.cb.tolist() == [[0]]  # no blue cube: N


def test_sector_boundaries_around_the_compass():
    # Offsets just either side of 22.5 degrees and their eight rotations/reflections.
    for dx, dy, expected in [(2, -5, 0), (2, -4, 1), (4, -2, 1), (5, -2, 2)]:
        for turn in range(4):
            x, y = dx, dy
            for _ in range(turn):
                x, y = -y, x  # a quarter turn clockwise (y grows south)
            assert sector8(x, y) == (expected + 2 * turn) % 8


def test_near_is_the_eight_surrounding_cells_only():
    for dx in range(-2, 3):
        for dy in range(-2, 3):
            if (dx, dy) == (0, 0):
                continue
            p = lone_agent_with_cube(dx, dy, colour=1)
            assert p.nb.tolist() == [[int(max(abs(dx), abs(dy)) == 1)]]
            assert p.ny.tolist() == [[0]]


def test_other_agent_direction_dominant_axis_and_diagonals():
    assert [direction4(*o) for o in [(0, -1), (3, 1), (1, 4), (-5, -4)]] == [0, 1, 2, 3]
    # Exact diagonals turn to the first side clockwise from north.
    assert [direction4(*o) for o in [(2, -2), (2, 2), (-2, 2), (-2, -2)]] == [0, 1, 2, 3]


def test_nearest_other_agent_ties_to_lowest_id_and_ignores_own_colour():
    world = world_of("""
        ..B..
        .....
        B.Y.B
        .....
        ..Y..
    """)
    # Ids in reading order: 0 B(2,0), 1 B(0,2), 2 Y(2,2), 3 B(4,2), 4 Y(2,4).
    p = perceive(world)
    assert p.oa[0, 2] == 0  # blue agents 0, 1, 3 all at distance 2: the lowest id, 0, is north
    assert p.oa[0, 4] == 3  # from (2,4): agents 1 (-2,-2) and 3 (+2,-2) tie; agent 1 is NW -> W
    assert p.oa[0, 0] == 2  # blue agent 0 sees yellow 2 at distance 2 south, not blue agents


def test_missing_objects_read_north_and_not_near():
    world = world_of("""
        ...
        .Y.
        ...
    """)
    p = perceive(world)
    assert (p.oa[0, 0], p.cy[0, 0], p.cb[0, 0], p.ny[0, 0], p.nb[0, 0]) == (0, 0, 0, 0, 0)
    assert p.raw.tolist() == [[0]]


def test_nearest_cube_ties_to_lowest_id():
    world = world_of("""
        .....
        .y.y.
        ..Y..
        .....
        .....
    """)
    # Cubes 0 at (1,1) (NW) and 1 at (3,1) (NE) are equally near: cube 0 is taken.
    assert perceive(world).cy[0, 0] == 7


def test_paper_figure_1_style_example_and_raw_index():
    world = world_of("""
        .......
        .Y.....
        .......
        ...y...
        .b.....
        .....B.
        .......
    """)
    p = perceive(world)
    # Yellow (1,1): blue agent at (+4,+4) exact SE diagonal -> E; yellow cube (+2,+2) SE; blue cube (0,+3) S.
    assert (p.oa[0, 0], p.cy[0, 0], p.cb[0, 0], p.ny[0, 0], p.nb[0, 0]) == (1, 3, 4, 0, 0)
    assert p.raw[0, 0] == raw_index(1, 3, 4, 0, 0) == (((1 * 8 + 3) * 8 + 4) * 2 + 0) * 2 + 0
    # Blue (5,5): yellow agent (-4,-4) NW -> W; yellow cube (-2,-2) NW; blue cube (-4,-1): W.
    assert (p.oa[0, 1], p.cy[0, 1], p.cb[0, 1]) == (3, 7, 6)


def test_batched_perception_is_per_world():
    world = CubeWorld(8, 8, np.arange(32), [0, 1, 0, 1], [0, 1, 0, 1])
    world.place_randomly()
    batched = perceive(world).raw
    for b in range(32):
        single = CubeWorld.from_map(world.snapshot(b), [0])
        assert perceive(single).raw[0].tolist() == batched[b].tolist()


def test_an_agent_slot_not_in_the_world_is_absent_in_every_part():
    world = world_of("......\n.YybB.\n......\n", 0)
    world.add_agent(0)
    world.remove_agent(1)  # a gap in the ids: slot 1 is no agent's
    p = perceive(world)
    assert p.raw[0].tolist()[1] == ABSENT and p.raw[0, 0] != ABSENT and p.raw[0, 2] != ABSENT
    for part in ("oa", "cy", "cb", "ny", "nb"):
        assert getattr(p, part)[0, 1] == ABSENT, part
        assert 0 <= getattr(p, part)[0, 0] < 8, part
