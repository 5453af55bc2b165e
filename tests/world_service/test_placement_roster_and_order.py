"""Rules checked on their own, not only through the reference model: random placement, the
roster (joining, leaving, the actions of absent agents), the move order drawn anew every
tick, the respawn order within a tick, and waiting cubes unseen by perception."""

from __future__ import annotations

import numpy as np
import pytest

from protocol.seeds import world_seeds
from tests.helpers import step_names, world_of
from world_service.engine import CUBE_BASE, EMPTY, NOT_ON_GRID, CubeWorld
from world_service.maps import parse_map, render_map
from world_service.perception import perceive
from world_service.rules import Rules


def cells_of(world: CubeWorld, b: int):
    agents = [(int(world.cell_x[c]), int(world.cell_y[c])) for c in world.agent_cell[b] if c != NOT_ON_GRID]
    cubes = [(int(world.cell_x[c]), int(world.cell_y[c])) for c in world.cube_cell[b] if c != NOT_ON_GRID]
    return agents, cubes


def assert_grid_agrees(world: CubeWorld) -> None:
    """The grid holds exactly the objects at the cells their records give, nothing else."""
    for b in range(world.batch):
        expected = {int(c): a for a, c in enumerate(world.agent_cell[b]) if c != NOT_ON_GRID}
        expected.update({int(c): CUBE_BASE + k for k, c in enumerate(world.cube_cell[b]) if c != NOT_ON_GRID})
        held = {int(c): int(v) for c, v in enumerate(world.grid[b]) if v >= 0}
        assert held == expected, b


def test_random_placement_puts_cubes_on_inner_cells_and_every_object_on_its_own_cell():
    world = CubeWorld(7, 6, world_seeds(1, 400), [0, 1] * 4, [0, 1] * 5)
    world.place_randomly()
    assert_grid_agrees(world)
    for b in range(world.batch):
        agents, cubes = cells_of(world, b)
        assert len(agents) == 8 and len(cubes) == 10
        assert all(1 <= x <= 5 and 1 <= y <= 4 for x, y in cubes), cubes
        assert len(set(agents + cubes)) == 18


def test_agents_are_placed_on_border_cells_too_uniformly_over_the_empty_cells():
    # With every inner cell taken by a cube, agents can only be on the border.
    full = CubeWorld(4, 4, world_seeds(2, 50), [0, 1] * 3, [0, 1] * 2)
    full.place_randomly()
    for b in range(full.batch):
        agents, cubes = cells_of(full, b)
        assert sorted(cubes) == [(1, 1), (1, 2), (2, 1), (2, 2)]
        assert len(set(agents)) == 6 and all(x in (0, 3) or y in (0, 3) for x, y in agents)
    # On 6x6 with two cubes an agent has 34 empty cells, 20 of them on the border; each
    # cube is on one of the 16 inner cells, uniformly.
    world = CubeWorld(6, 6, world_seeds(3, 4000), [0, 1], [0, 1])
    world.place_randomly()
    on_border = ~world.inner[world.agent_cell]
    assert abs(on_border.mean() - 20 / 34) < 0.03
    counts = np.bincount(world.cube_cell.ravel(), minlength=world.grid.shape[1])[world.inner]
    assert len(counts) == 16 and counts.min() > 0.75 * 500 and counts.max() < 1.25 * 500


def test_a_joining_agent_lands_on_an_empty_cell():
    # One empty cell: every world puts the newcomer there.
    world = CubeWorld.from_map(parse_map("YBY\nByB\nYB.\n"), world_seeds(4, 30))
    agent = world.add_agent(0)
    assert agent == 7
    assert all(cells_of(world, b)[0][agent] == (2, 2) for b in range(world.batch))
    # Several empty cells: the newcomer takes one of them and moves nobody.
    start = parse_map(".Y..\nBy.Y\n.b.B\nY...\n")
    world = CubeWorld.from_map(start, world_seeds(5, 200))
    empty = {(x, y) for y in range(4) for x in range(4)} - {(p.x, p.y) for p in start.agents + start.cubes}
    world.add_agent(1)
    assert_grid_agrees(world)
    landed = set()
    for b in range(world.batch):
        agents, cubes = cells_of(world, b)
        assert agents[:-1] == [(p.x, p.y) for p in start.agents] and cubes == [(p.x, p.y) for p in start.cubes]
        assert agents[-1] in empty
        landed.add(agents[-1])
    assert landed == empty  # 200 worlds, 7 cells: each is taken somewhere


def test_a_leaving_agent_frees_its_cell_for_another_to_walk_in():
    world = world_of("""
        ...
        .YB
        ...
    """)
    world.remove_agent(1)
    assert world.grid[0, world.cell_of(2, 1)] == EMPTY
    step_names(world, "E N")  # agent 1's action is ignored
    assert render_map(world.snapshot()) == "...\n..Y\n...\n"
    assert_grid_agrees(world)


def test_an_absent_agent_neither_fuses_nor_acts():
    # Blue agent 1 would fuse with yellow agent 0; gone, its push counts for nothing and
    # agent 0 pushes both cubes east into the cell it left.
    world = world_of("""
        ......
        .YybB.
        ......
    """)
    world.remove_agent(1)
    result = step_names(world, "E W")
    assert result.fusions.tolist() == [0] and result.rewards.tolist() == [[0.0, 0.0]]
    assert render_map(world.snapshot()) == "......\n..Yyb.\n......\n"
    # An absent agent's action is ignored whatever it is, and present agents keep theirs:
    # agent 0 (gone) stood north of the line; agents 1 and 2 fuse, or do not, by their own actions.
    for absent_action, actions, fused in ((9, "E W", 1), (3, "E N", 0), (1, "E N", 0)):
        world = world_of("""
            ...B..
            .YybB.
            ......
        """)
        world.remove_agent(0)
        act = [absent_action] + [{"N": 0, "E": 1, "S": 2, "W": 3}[a] for a in actions.split()]
        result = world.step(np.array([act]))
        assert result.fusions.tolist() == [fused], (absent_action, actions)
        assert result.rewards.tolist() == [[0.0, 5.0 * fused, 5.0 * fused]]


@pytest.mark.parametrize("seed", range(5))
def test_the_move_order_is_drawn_anew_every_tick(seed):
    """The same contested cell, tick after tick in one world: who takes it changes."""
    contested = parse_map("...\nY.B\n...\n")
    world = CubeWorld.from_map(contested, world_seeds(seed, 1))
    yellow_first = []
    for _ in range(64):
        world.load_map(contested)  # the same situation; the clock runs on
        step_names(world, "E W")
        yellow_first.append(cells_of(world, 0)[0][0] == (1, 1))
    assert 0 < sum(yellow_first) < 64
    assert 12 <= sum(yellow_first) <= 52  # about half: 2.5 standard deviations is 10


def test_cubes_come_back_in_the_order_they_left_within_a_tick():
    """Yellow agent 1 and blue agent 2 fuse; yellow agent 0 steps into the west cube's cell,
    leaving one inner cell empty: the cube that left first (the west one) takes it, the other
    waits.  The west cube has the higher id, so id order would give the other answer."""
    start = parse_map(".Y...\nYybB.\n.....\n")
    world = CubeWorld(5, 3, world_seeds(6, 40), [0, 0, 1], [1, 0])  # cube 0 blue, cube 1 yellow
    world.load_map(start)
    assert world.cube_cell[0].tolist() == [world.cell_of(2, 1), world.cell_of(1, 1)]
    result = world.step(np.array([[2, 1, 3]] * world.batch))  # S, E, W
    assert result.fusions.tolist() == [1] * world.batch
    for b in range(world.batch):
        assert render_map(world.snapshot(b)) == ".....\nYYyB.\n.....\n", b
        assert world.cube_cell[b, 0] == NOT_ON_GRID  # blue waits


def test_cubes_waiting_to_come_back_are_not_perceived():
    world = world_of("""
        ........
        .YybB.y.
        ........
    """, rules=Rules(respawn_delay=3))
    step_names(world, "E W")
    assert world.cube_cell[0].tolist()[:2] == [NOT_ON_GRID, NOT_ON_GRID]
    p = perceive(world)
    # Only the far yellow cube is seen (east of both, near neither); no blue cube at all.
    assert p.cy.tolist() == [[2, 2]] and p.ny.tolist() == [[0, 0]]
    assert p.cb.tolist() == [[0, 0]] and p.nb.tolist() == [[0, 0]]


def test_an_agent_that_left_cannot_leave_again():
    world = world_of("......\n.YybB.\n......\n")
    world.remove_agent(1)
    for absent in (1, 2, -1):
        with pytest.raises(ValueError, match=f"no agent {absent} in the world"):
            world.remove_agent(absent)
    assert world.agent_present.tolist() == [True, False]


def test_a_leaving_agent_frees_its_cell_in_every_world():
    world = CubeWorld(6, 6, world_seeds(4, 3), [0, 1, 0], [0, 1])
    world.place_randomly()
    world.remove_agent(1)
    for b in range(3):
        assert not (world.grid[b] == 1).any() and len(world.snapshot(b).agents) == 2
    assert (world.agent_cell[:, 1] == NOT_ON_GRID).all()


def test_a_world_resized_keeps_its_clock():
    """The draws are keyed by tick: a curriculum's next grid goes on from the tick it came to."""
    world = world_of("......\n.YybB.\n......\n")
    step_names(world, "N S")
    step_names(world, "N S")
    assert world.resized(8, 8, [0, 1]).tick == world.tick == 2
