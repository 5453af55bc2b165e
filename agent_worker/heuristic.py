"""A hand-written policy over the same local perception as the learners, to say how good
"learned" is.  It is a frozen table (TabularPolicy) built by rules over the 256 reduced
observations, in the frame turned so that the nearest agent of the other colour (the
partner a fusion needs) is north:

1. a cube next to the agent to the north, the other colour's cube north too: push north
   (the pair between the agent and its partner: a fusion if the partner pushes back);
2. a cube next to the agent in a straight direction d, the other colour's cube in the same
   direction beyond it: push d (bring the pair on);
3. a cube next to the agent in a straight direction d, the other cube elsewhere: step
   sideways, away from the other cube's side, to get behind the cube;
4. a cube next to the agent on a diagonal: step so that it stands straight, on the side of
   the other cube;
5. otherwise walk toward the yellow cube; a diagonal sector is walked on its side toward
   the partner.

The rule's action gets probability 0.9, the three others 1/30 each: a deterministic policy
locks up against walls and other agents.  Measured beside the learned policies in every
Table 2 cell (`igrl experiment table2`, docs/results.md).
"""

from __future__ import annotations

import numpy as np

from .learners import TabularPolicy
from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

CHOSEN = 0.9
N, E, S, W = range(4)


def _side(sector: int) -> int:
    """The straight direction of a sector (0 N .. 7 NW); a diagonal goes to its northern side."""
    return sector // 2 if sector % 2 == 0 else {1: N, 7: N, 3: E, 5: W}[sector]


def chosen_action(cy: int, cb: int, ny: int, nb: int) -> int:
    """The rule's action in the turned frame, for the parts of a reduced observation."""
    if (ny and cy == 0 and cb in (0, 1, 7)) or (nb and cb == 0 and cy in (0, 1, 7)):
        return N
    near = [(mine, other) for flag, mine, other in ((ny, cy, cb), (nb, cb, cy)) if flag]
    for mine, other in near:
        if mine % 2 == 0 and other == mine:
            return mine // 2
    for mine, other in near:
        if mine % 2 == 0:
            return (mine // 2 + (3 if (other - mine) % 8 in (1, 2, 3) else 1)) % 4
        clockwise_side, counter_side = ((mine + 1) % 8) // 2, (mine - 1) // 2
        return counter_side if abs((other - mine + 4) % 8 - 4) >= 2 else clockwise_side
    return _side(cy)


def heuristic_table() -> np.ndarray:
    """Logits (256, 4) of the hand-written policy."""
    table = np.full((N_REDUCED_OBSERVATIONS, N_ACTIONS), np.log((1 - CHOSEN) / (N_ACTIONS - 1)))
    for obs in range(N_REDUCED_OBSERVATIONS):
        table[obs, chosen_action(obs >> 5, (obs >> 2) & 7, (obs >> 1) & 1, obs & 1)] = np.log(CHOSEN)
    return table


class Heuristic(TabularPolicy):
    name = "heuristic"

    def __init__(self, n: int, seeds, agent_ids) -> None:
        super().__init__(np.broadcast_to(heuristic_table(), (n, N_REDUCED_OBSERVATIONS, N_ACTIONS)), seeds,
                         agent_ids)
