"""A hand-written policy over the same local perception as the learners, to say how good
"learned" is.  It is a pair of frozen tables over the 256 reduced observations, one per
colour, played by the `frozen` learner like learned tables (`igrl evaluate --heuristic`).

In the reduced frame the nearest agent of the other colour, the partner a fusion needs, is
north.  An agent works on the nearest cube of its own colour ("mine"; the other colour's cube
is "the other"), and brings it between itself and its partner, who does the same with the
other colour's cube from the other side:

1. mine next to the agent in a straight direction d, the other cube in the same direction
   beyond it: push d (the pair goes on toward an agent that can close it);
2. mine next to the agent otherwise: get to its south side, away from the partner: push it
   north when it is north, step east (west) when it is north-east (north-west), south when it
   is east, west or on a southern diagonal, east when it is south;
3. otherwise walk toward mine: north, east or west when it lies that way (a northern
   diagonal toward its side), south when it lies to the south.

The rule's action gets probability 0.9, the three others 1/30 each: a deterministic policy
locks up against walls and other agents.  Measured beside the learned policies in every
Table 2 cell (`igrl experiment table2`, docs/results.md).
"""

from __future__ import annotations

import numpy as np

from protocol.messages import BLUE, YELLOW

from .params import PolicyTables
from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

CHOSEN = 0.9
N, E, S, W = range(4)
NEXT_TO = {0: N, 1: E, 2: S, 3: S, 4: E, 5: S, 6: S, 7: W}
"""Rule 2: the step by the sector of an adjacent own cube."""
TOWARD = {0: N, 1: E, 2: E, 3: S, 4: S, 5: S, 6: W, 7: W}
"""Rule 3: the step by the sector of a distant own cube."""


def chosen_action(mine: int, other: int, mine_near: bool) -> int:
    """The rule's action in the turned frame: sectors 0 (N) .. 7 (NW) of the nearest own and
    other cube, and whether the own cube is in one of the 8 cells around."""
    if mine_near and mine % 2 == 0 and other == mine:
        return mine // 2
    return NEXT_TO[mine] if mine_near else TOWARD[mine]


def heuristic_table(colour: int) -> np.ndarray:
    """Logits (256, 4) of the hand-written policy for agents of `colour`."""
    table = np.full((N_REDUCED_OBSERVATIONS, N_ACTIONS), np.log((1 - CHOSEN) / (N_ACTIONS - 1)))
    for obs in range(N_REDUCED_OBSERVATIONS):
        cy, cb, ny, nb = obs >> 5, (obs >> 2) & 7, (obs >> 1) & 1, obs & 1
        action = chosen_action(cy, cb, bool(ny)) if colour == YELLOW else chosen_action(cb, cy, bool(nb))
        table[obs, action] = np.log(CHOSEN)
    return table


def heuristic_tables() -> PolicyTables:
    """The policy as one replica of a yellow and a blue agent, copied to agents by colour."""
    theta = np.stack([heuristic_table(YELLOW), heuristic_table(BLUE)])[None]
    return PolicyTables(theta, [YELLOW, BLUE], {"learned_by": "hand-written (agent_worker/heuristic.py)"},
                        source="the hand-written heuristic")
