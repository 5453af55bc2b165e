"""A map loaded into a world whose agents are not the map's: strictly refused, or (for a world
that agents joined or left by hand) the map places the agents it has and the others go to
random empty cells."""

import numpy as np
import pytest

from world_service.engine import EMPTY, CubeWorld
from world_service.maps import MapError, parse_map

MAP = parse_map(".....\n.YybB\n.....\n")


def test_a_map_with_other_agents_is_refused_by_default():
    world = CubeWorld(5, 3, [1, 2], [0, 1, 0], [0, 1])
    with pytest.raises(ValueError, match="the map has 1 yellow agents, the world 2"):
        world.load_map(MAP)


def test_agents_beyond_the_map_go_to_random_empty_cells():
    world = CubeWorld(5, 3, np.arange(50), [0, 1, 0], [0, 1])
    world.load_map(MAP, agents_may_differ=True)
    for b in range(world.batch):
        snapshot = world.snapshot(b)
        assert snapshot.agents[:2] == MAP.agents and snapshot.cubes == MAP.cubes
        extra = snapshot.agents[2]
        assert (extra.x, extra.y) not in {(p.x, p.y) for p in MAP.agents + MAP.cubes}
    assert len({world.snapshot(b).agents[2] for b in range(world.batch)}) > 3  # drawn per world


def test_map_agents_beyond_the_world_are_left_out():
    world = CubeWorld(5, 3, [3], [0], [0, 1])
    world.load_map(MAP, agents_may_differ=True)
    assert world.snapshot().agents == MAP.agents[:1]
    assert (world.grid[0] == EMPTY).sum() == 5 * 3 - 3


@pytest.mark.parametrize("text, where", [("y...\n....\n....\n", "1:1"), ("....\n...b\n....\n", "2:4"),
                                         ("....\n....\n..y.\n", "3:3")])
def test_a_cube_on_any_border_cell_is_refused(text, where):
    with pytest.raises(MapError, match=f"m:{where}: cube .* on a border cell"):
        parse_map(text, "m")


def test_a_ragged_line_is_located_at_its_first_missing_column():
    with pytest.raises(MapError, match=r"^<map>:2:3: ragged line: 2 characters where the first line has 4"):
        parse_map("....\n..\n....\n")


@pytest.mark.parametrize("text, size", [("......\n.Y..B.\n", "6x2"), ("..\n..\n..\n..\n", "2x4"),
                                        ("...\n...\n...\n", None)])
def test_a_map_is_at_least_three_cells_each_way(text, size):
    if size is None:
        assert parse_map(text).width == 3
        return
    with pytest.raises(MapError, match=f"^m:1:1: the map is {size}; it must be at least 3x3$"):
        parse_map(text, "m")


def test_blank_lines_are_skipped_rows_count_from_the_first_line_of_the_map():
    plain = parse_map(".....\n.YybB\n.....\n")
    for text in ("\n\n.....\n.YybB\n.....\n", ".....\n.YybB\n.....\n\n  \n"):
        assert parse_map(text) == plain
    assert [(a.x, a.y) for a in plain.agents] == [(1, 1), (4, 1)]
