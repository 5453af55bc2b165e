"""The hand-written policy: its rules read as documented, per colour, and it plays well."""

import numpy as np

from agent_worker.heuristic import CHOSEN, E, N, S, W, chosen_action, heuristic_table, heuristic_tables
from orchestrator.evaluation import Population, evaluate


def reduced(cy: int, cb: int, ny: int, nb: int) -> int:
    return ((cy * 8 + cb) * 2 + ny) * 2 + nb


def test_the_rules_as_documented():
    assert chosen_action(0, 0, True) == N  # mine north, the other beyond: push toward the partner
    assert chosen_action(2, 2, True) == E  # the pair lies east: push it on
    assert chosen_action(6, 6, True) == W
    # a diagonal pair is no straight line to push along: rule 2, get to the south side
    assert [chosen_action(m, m, True) for m in (1, 3, 5, 7)] == [E, S, S, W]
    assert chosen_action(2, 0, True) == S  # mine east, the other elsewhere: get south of it
    assert chosen_action(1, 0, True) == E and chosen_action(7, 0, True) == W
    assert chosen_action(4, 0, True) == E
    assert chosen_action(3, 0, True) == S and chosen_action(5, 0, True) == S
    assert [chosen_action(m, 0, False) for m in range(8)] == [N, E, E, S, S, S, W, W]


def test_each_colour_works_on_its_own_cubes():
    yellow, blue = heuristic_table(0), heuristic_table(1)
    # a yellow cube next to the agent to the east, the blue one far to the south
    obs = reduced(2, 4, 1, 0)
    assert yellow[obs].argmax() == S  # the yellow agent gets behind its cube
    assert blue[obs].argmax() == S  # the blue agent walks toward its distant cube (south)
    obs = reduced(0, 2, 0, 1)  # the blue cube adjacent east, the yellow one far north
    assert yellow[obs].argmax() == N and blue[obs].argmax() == S
    for table in (yellow, blue):
        pi = np.exp(table) / np.exp(table).sum(axis=1, keepdims=True)
        assert np.allclose(pi.max(axis=1), CHOSEN) and np.allclose(np.sort(pi, axis=1)[:, 0], (1 - CHOSEN) / 3)
    tables = heuristic_tables()
    assert tables.theta.shape == (1, 2, 256, 4) and tables.colours.tolist() == [0, 1]


def test_it_plays_far_above_random_in_a_crowded_cell():
    population = Population(10, 10, 8, 8, 10, 3)
    heuristic = evaluate(population, heuristic_tables()).efficiency.mean
    random = evaluate(population, None).efficiency.mean
    assert heuristic > 20 and random < 2, (heuristic, random)
