"""One agent's side of a tick, the same in the in-process runner and in a worker process.

The world tells an agent, at each tick t: its raw perception s_t (0..1023), the reward
r_t of the previous tick, and whether a try begins.  The agent answers with a world action:

    step = AgentStep(learner)
    action = step(raw, reward, new_try, tick)   # observe r_t, maybe begin a try, act on s_t
    ...
    step.finish(reward)                         # the last tick's reward, when no tick follows

A reward is observed only if this step acted before (a joining agent's first reward is
nothing of its own).  The symmetry reduction belongs here, not to the world: a learner whose
`observation` is "reduced" gets the 256 reduced observations and its action is turned back
into the world's frame; one that wants "raw" gets the raw index and answers in the world's
frame.  A learner with `act_raw` (igrl's compiled ones) takes the reduction's tables and
does all of it in one call; the result is the same (tests/agent_worker/test_step.py).
Everything is batched over the learner's N rows (one per world in-process, one in a worker).
"""

from __future__ import annotations

import numpy as np

from .learners import Learner
from .symmetry import REDUCED_OF_RAW, TURNS_OF_RAW, reduce, world_action


class AgentStep:
    def __init__(self, learner: Learner) -> None:
        if learner.observation not in ("reduced", "raw"):
            raise ValueError(f"learner {learner.name!r} wants {learner.observation!r} observations; "
                             "expected 'reduced' or 'raw'")
        self.learner = learner
        self.acted = False  # an action is waiting for its reward
        self._act_raw = getattr(learner, "act_raw", None)

    def __call__(self, raw: np.ndarray, reward: np.ndarray, new_try: bool, tick: int) -> np.ndarray:
        """World actions (N,) for raw perceptions (N,), after observing `reward` (N,)."""
        self.finish(reward)
        if new_try:
            self.learner.begin_try(tick)
        if self.learner.observation == "raw":
            actions = self.learner.act(np.asarray(raw), tick)
        elif self._act_raw is not None:  # the learner applies the reduction's tables itself
            actions = self._act_raw(raw, tick, REDUCED_OF_RAW, TURNS_OF_RAW)
        else:
            reduced, turns = reduce(raw)
            actions = world_action(self.learner.act(reduced, tick), turns)
        self.acted = True
        return actions

    def finish(self, reward: np.ndarray) -> None:
        """Observe the reward of the last action, if one is waiting."""
        if self.acted:
            self.learner.observe(reward)
            self.acted = False
