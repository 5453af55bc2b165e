"""Scenario tests: one for every rule and option of spec section 2."""

import numpy as np
import pytest

from protocol.seeds import world_seeds
from tests.helpers import step_names, world_of
from world_service.engine import CubeWorld
from world_service.maps import parse_map, render_map
from world_service.perception import perceive
from world_service.rules import Rules, fits, parse_action

SIX_BY_THREE = """
    ......
    .YybB.
    ......
"""


def rendered(world, b=0):
    return render_map(world.snapshot(b))


def test_one_move_fusion_rewards_both_and_respawns_on_the_freed_inner_cells():
    for seed in range(20):
        world = world_of(SIX_BY_THREE, seed)
        result = step_names(world, "E W")
        assert result.rewards.tolist() == [[5.0, 5.0]]
        assert result.fusions.tolist() == [1]
        # Fused agents do not act; the only empty inner cells are the cubes' own.
        assert rendered(world) in ("......\n.YybB.\n......\n", "......\n.YbyB.\n......\n")


def test_both_respawn_orders_are_seen():
    seen = {rendered(step_and_return(seed)) for seed in range(40)}
    assert seen == {"......\n.YybB.\n......\n", "......\n.YbyB.\n......\n"}


def step_and_return(seed):
    world = world_of(SIX_BY_THREE, seed)
    step_names(world, "E W")
    return world


def test_fusion_reward_option():
    world = world_of(SIX_BY_THREE, rules=Rules(fusion_reward=2.5))
    assert step_names(world, "E W").rewards.tolist() == [[2.5, 2.5]]


def test_no_fusion_when_one_agent_does_not_push():
    world = world_of(SIX_BY_THREE)
    result = step_names(world, "E N")
    assert result.fusions.tolist() == [0]
    assert result.rewards.tolist() == [[0.0, 0.0]]


def test_same_colour_cubes_do_not_fuse():
    world = world_of("""
        ......
        .YyyB.
        ......
    """)
    assert step_names(world, "E W").fusions.tolist() == [0]


SAME_COLOUR_AGENTS = """
    ......
    .YybY.
    ......
"""


def test_same_colour_agents_do_not_fuse_by_default():
    world = world_of(SAME_COLOUR_AGENTS)
    assert step_names(world, "E W").fusions.tolist() == [0]
    assert rendered(world) == SAME_COLOUR_AGENTS.replace(" ", "").lstrip("\n")


def test_same_colour_agents_fuse_with_the_option_off():
    world = world_of(SAME_COLOUR_AGENTS, rules=Rules(fusion_needs_both_agent_colours=False))
    result = step_names(world, "E W")
    assert result.fusions.tolist() == [1]
    assert result.rewards.tolist() == [[5.0, 5.0]]


CROSS = """
    ...Y..
    ...y..
    .YybB.
    ...B..
    ......
"""  # agents 0 (3,0) S, 1 (1,2) E, 2 (4,2) W, 3 (3,3) N: two candidates share the blue cube


def test_conflicting_candidates_take_exactly_one_each_about_half_the_time():
    vertical = 0
    trials = 400
    for seed in range(trials):
        world = world_of(CROSS, seed)
        result = step_names(world, "S E W N")
        assert result.fusions.tolist() == [1]
        rewards = result.rewards[0].tolist()
        assert rewards in ([5.0, 0.0, 0.0, 5.0], [0.0, 5.0, 5.0, 0.0])
        vertical += rewards[0] == 5.0
    assert abs(vertical / trials - 0.5) < 0.1


def test_two_fusions_in_one_tick_when_they_share_nothing():
    world = world_of("""
        ......
        .YybB.
        .BbyY.
        ......
    """)
    result = step_names(world, "E W E W")
    assert result.fusions.tolist() == [2]
    assert result.rewards.tolist() == [[5.0] * 4]


def test_fused_agents_can_still_be_pushed():
    # Agents 1 and 2 fuse; agent 0 then pushes agent 1 east into the freed cell.
    world = world_of("""
        .......
        YYybB..
        .......
    """)
    result = step_names(world, "E E W")
    assert result.fusions.tolist() == [1]
    assert result.rewards.tolist() == [[0.0, 5.0, 5.0]]
    snap = world.snapshot()
    assert [(a.x, a.y) for a in snap.agents] == [(1, 1), (2, 1), (4, 1)]


def test_pushing_a_run_of_several_objects():
    world = world_of("""
        .......
        .Yyby..
        .......
    """)
    step_names(world, "E")
    assert rendered(world) == ".......\n..Yyby.\n.......\n"


def test_a_run_with_an_agent_in_it_and_the_same_outcome_in_either_order():
    # Agent 0 first: it pushes agent 1 and both cubes, then agent 1's push would put b on the
    # border and fails.  Agent 1 first: it pushes the cubes, then agent 0 steps in.  Same end.
    for seed in range(20):
        world = world_of("""
            .......
            .YYyb..
            .......
        """, seed)
        step_names(world, "E E")
        assert rendered(world) == ".......\n..YYyb.\n.......\n"


def test_a_cube_stops_at_the_border():
    world = world_of("""
        .....
        ..Yb.
        .....
    """)
    step_names(world, "E")
    assert rendered(world) == ".....\n..Yb.\n.....\n"


def test_a_cube_deeper_in_the_run_stops_the_whole_run():
    world = world_of("""
        .....
        .Yyb.
        .....
    """)
    step_names(world, "E")  # b would land on x = 4, a border cell
    assert rendered(world) == ".....\n.Yyb.\n.....\n"
    step_names(world, "W")  # and the agent can still walk away
    assert rendered(world) == ".....\nY.yb.\n.....\n"


def test_agents_walk_on_border_cells_but_never_off_the_grid():
    world = world_of("""
        ...
        ...
        ..Y
    """)
    step_names(world, "E")
    assert rendered(world) == "...\n...\n..Y\n"
    step_names(world, "N")
    assert rendered(world) == "...\n..Y\n...\n"


def test_a_push_off_the_grid_moves_nothing():
    grid = """
        ....
        ..YB
        ....
    """
    world = world_of(grid)
    step_names(world, "E E")  # both pushes would put blue off the grid
    assert rendered(world) == "....\n..YB\n....\n"
    # Yellow first: its push fails, then blue goes north.  Blue first: yellow then steps east.
    outcomes = set()
    for seed in range(40):
        world = world_of(grid, seed)
        step_names(world, "E N")
        outcomes.add(rendered(world))
    assert outcomes == {"...B\n..Y.\n....\n", "...B\n...Y\n....\n"}


# Agents 2 and 3 fuse; agents 0 and 1 step into the two freed inner cells: the 5x3 grid's
# three inner cells are then full, so the cubes must wait.
CROWDED = """
    .YB..
    YybB.
    .....
"""


def test_respawn_waits_when_no_inner_cell_is_empty_then_lands_on_empty_inner_cells():
    for seed in range(10):
        world = world_of(CROWDED, seed)
        result = step_names(world, "S S E W")
        assert result.fusions.tolist() == [1]
        assert rendered(world) == ".....\nYYBB.\n.....\n"
        p = perceive(world)
        assert p.cy.tolist() == [[0, 0, 0, 0]] and p.ny.tolist() == [[0, 0, 0, 0]]
        step_names(world, "N N W E")
        snap = world.snapshot()
        assert len(snap.cubes) == 2
        agent_cells = {(a.x, a.y) for a in snap.agents}
        for cube in snap.cubes:
            assert 1 <= cube.x <= 3 and cube.y == 1 and (cube.x, cube.y) not in agent_cells


def test_respawn_delay_option():
    world = world_of(SIX_BY_THREE, rules=Rules(respawn_delay=2))
    step_names(world, "E W")
    assert len(world.snapshot().cubes) == 0
    step_names(world, "N N")
    assert len(world.snapshot().cubes) == 0
    step_names(world, "S S")
    snap = world.snapshot()
    assert len(snap.cubes) == 2
    assert all(world.inner[world.cell_of(c.x, c.y)] for c in snap.cubes)


def test_the_random_move_order_decides_who_takes_a_contested_cell():
    # Both want (1,1); the second mover pushes the first back where it came from.
    first_wins = 0
    trials = 400
    for seed in range(trials):
        world = world_of("""
            ...
            Y.B
            ...
        """, seed)
        step_names(world, "E W")
        snap = world.snapshot()
        assert {(a.x, a.y) for a in snap.agents} in ({(0, 1), (1, 1)}, {(1, 1), (2, 1)})
        first_wins += (snap.agents[0].x, snap.agents[0].y) == (1, 1)
    assert abs(first_wins / trials - 0.5) < 0.1


def test_pushed_agents_act_from_where_they_were_pushed():
    # If agent 0 goes first it pushes agent 1 to (3,1); agent 1 then moves north from there.
    outcomes = set()
    for seed in range(60):
        world = world_of("""
            .....
            .YB..
            .....
        """, seed)
        step_names(world, "E N")
        snap = world.snapshot()
        outcomes.add(((snap.agents[0].x, snap.agents[0].y), (snap.agents[1].x, snap.agents[1].y)))
    assert outcomes == {((2, 1), (3, 0)), ((2, 1), (2, 0))}


def test_object_counts_stay_constant_and_cubes_stay_inner_over_random_play():
    world = world_of("""
        ........
        .Y..b...
        ...y..B.
        ..B..y..
        .b...Y..
        ........
    """, seed=5)
    rng = np.random.default_rng(0)
    for _ in range(300):
        step_names(world, " ".join(rng.choice(list("NESW"), world.n_agents)))
        snap = world.snapshot()
        assert len(snap.agents) == 4
        assert len(snap.cubes) == 4  # with inner cells to spare, fused cubes are back within the tick
        held = world.grid[0][world.grid[0] >= 0]  # what the grid itself holds, not the records
        assert sorted(held.tolist()) == [0, 1, 2, 3] + [(1 << 20) + k for k in range(4)]
        assert all(world.inner[world.cell_of(c.x, c.y)] for c in snap.cubes)
        cells = [(o.x, o.y) for o in snap.agents + snap.cubes]
        assert len(set(cells)) == len(cells)


def test_agents_join_and_leave_between_ticks():
    world = world_of(SIX_BY_THREE)
    joined = world.add_agent(0, world.cell_of(0, 0))
    assert joined == 2
    assert rendered(world) == "Y.....\n.YybB.\n......\n"
    step_names(world, "N N E")
    assert (world.snapshot().agents[2].x, world.snapshot().agents[2].y) == (1, 0)
    world.remove_agent(1)
    snap = world.snapshot()
    assert len(snap.agents) == 2
    result = step_names(world, "N N N")  # the absent agent's action is ignored
    assert result.rewards.shape == (1, 3) and result.rewards[0, 1] == 0.0
    assert perceive(world).raw[0, 1] == -1
    random_joiner = world.add_agent(1)
    assert world.agent_present.tolist() == [True, False, True, True]
    assert len(world.snapshot().agents) == 3 and random_joiner == 3


def test_bad_actions_are_refused_and_change_nothing():
    world = world_of(SIX_BY_THREE)
    with pytest.raises(ValueError, match="actions must be 0"):
        world.step(np.array([[1, 7]]))
    with pytest.raises(ValueError):
        world.step(np.array([[1, 3, 2]]))  # one action too many
    assert rendered(world) == SIX_BY_THREE.replace(" ", "").lstrip("\n") and world.tick == 0


def test_random_placement_fits_a_grid_filled_to_its_last_cell_and_no_more():
    """`fits`: cubes on inner cells only, and every object on a cell of its own; a grid filled
    to its last cell is placed, one object more is refused."""
    assert fits(3, 3, 8, 1) and not fits(3, 3, 9, 1) and not fits(3, 3, 7, 2)
    assert fits(4, 4, 12, 4) and not fits(4, 4, 11, 5)
    world = CubeWorld(3, 3, world_seeds(4, 20), [0, 1] * 4, [0])
    world.place_randomly()
    for b in range(20):
        assert "." not in rendered(world, b).replace("\n", "")  # every cell taken
        assert rendered(world, b)[5] == "y"  # the cube on the one inner cell: row 1, column 1


@pytest.mark.parametrize("data, message", [
    ({"fusion_reward": True}, "rule fusion_reward must be a float, got True"),
    ({"respawn_delay": False}, "rule respawn_delay must be a int, got False"),
    ({"respawn_delay": 1.5}, "rule respawn_delay must be a int, got 1.5"),
    ({"fusion_needs_both_agent_colours": 1}, "rule fusion_needs_both_agent_colours must be a bool, got 1"),
    ({"respawn_delay": -1}, "respawn_delay must be >= 0, got -1"),
    ({"fusion_delay": 2}, "unknown rule fusion_delay; the rules are fusion_needs_both_agent_colours, fusion_reward, "
                          "respawn_delay"),
])
def test_rules_as_data_refuse_a_wrong_type_by_name_booleans_not_numbers(data, message):
    with pytest.raises(ValueError) as refused:
        Rules.from_dict(data)
    assert str(refused.value) == message
    assert Rules.from_dict({"fusion_reward": 2, "respawn_delay": 3}) == Rules(fusion_reward=2, respawn_delay=3)


def test_a_resized_world_keeps_its_rules_seeds_tick_and_agents():
    rules = Rules(fusion_needs_both_agent_colours=False, fusion_reward=2.5, respawn_delay=3)
    world = CubeWorld(5, 5, world_seeds(6, 1), [0, 1, 0], [0, 1], rules)
    world.tick = 40
    world.remove_agent(1)
    bigger = world.resized(6, 3, [0, 1])
    assert bigger.rules == rules and bigger.tick == 40 and bigger.agent_present.tolist() == [True, False, True]
    assert bigger.seeds.tolist() == world.seeds.tolist()
    bigger.load_map(parse_map("......\n.YybY.\n......\n"))  # any two agents fuse, for 2.5 each
    assert step_names(bigger, "E W W").rewards.tolist()[0] == [2.5, 0.0, 2.5]


def test_a_map_of_another_size_than_the_world_is_refused_by_both_sides():
    world = CubeWorld(6, 3, world_seeds(6, 1), [0, 1], [0, 1])
    for text, size in (("......\n.YybB.\n......\n......\n", "6x4"), (".......\n.YybB..\n.......\n", "7x3")):
        with pytest.raises(ValueError, match=f"map is {size}, the world 6x3"):
            world.load_map(parse_map(text))


def test_an_action_is_named_by_its_letter_in_either_case_or_its_index():
    """`igrl perceive --actions n,E,2`: the names of docs/rules.md, in either case, or 0..3."""
    assert [parse_action(a) for a in ("N", "e", " s ", "w", "0", "3")] == [0, 1, 2, 3, 0, 3]
    for bad in ("north", "4", "", "x"):
        with pytest.raises(ValueError, match="expected one of N, E, S, W"):
            parse_action(bad)
