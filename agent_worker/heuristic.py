"""A hand-written policy over the same local perception as the learners: the ceiling that
says how good "learned" is.  It is a frozen table (TabularPolicy) built by rules over the
256 reduced observations, in the frame turned so that the nearest agent of the other
colour is north (the partner a fusion needs on the far side of the cubes):

1. a cube next to the agent in a straight direction d, with a cube of the other colour seen
   in the same direction beyond it: push d (the pair lies ahead; toward the partner it fuses);
2. a cube next to the agent in a straight direction d, the other colour's cube seen on a
   diagonal next to d: push d as well (it brings the two in line);
3. otherwise: walk toward the nearer-looking cube pair: the sector both cubes share, or the
   yellow cube's; a diagonal sector is walked on its side toward the partner (north).

Each rule's action gets probability 3/4, the other three 1/12 each: a deterministic policy
locks up against walls and other agents.
"""

from __future__ import annotations

import numpy as np

from .learners import TabularPolicy
from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

CHOSEN = 0.75


def _toward(sector: int) -> int:
    """The straight direction of a sector (0 N .. 7 NW); a diagonal goes to its northern side
    (NE -> N, NW -> N, SE -> E, SW -> W)."""
    if sector % 2 == 0:
        return sector // 2
    return {1: 0, 7: 0, 3: 1, 5: 3}[sector]


def chosen_action(cy: int, cb: int, ny: int, nb: int) -> int:
    """The rule's action in the turned frame, for reduced observation parts."""
    for near, mine, other in ((ny, cy, cb), (nb, cb, cy)):
        if near and mine % 2 == 0:
            if other == mine or other in ((mine + 1) % 8, (mine - 1) % 8):
                return mine // 2
    if cy == cb:
        return _toward(cy)
    return _toward(cy if not nb else cb)


def heuristic_table() -> np.ndarray:
    """Logits (256, 4) of the hand-written policy."""
    table = np.full((N_REDUCED_OBSERVATIONS, N_ACTIONS), np.log((1 - CHOSEN) / (N_ACTIONS - 1)))
    for obs in range(N_REDUCED_OBSERVATIONS):
        cy, cb, ny, nb = obs >> 5, (obs >> 2) & 7, (obs >> 1) & 1, obs & 1
        table[obs, chosen_action(cy, cb, ny, nb)] = np.log(CHOSEN)
    return table


class Heuristic(TabularPolicy):
    name = "heuristic"

    def __init__(self, n: int, seeds, agent_ids) -> None:
        super().__init__(np.broadcast_to(heuristic_table(), (n, N_REDUCED_OBSERVATIONS, N_ACTIONS)), seeds,
                         agent_ids)
