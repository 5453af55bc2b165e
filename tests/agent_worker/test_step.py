"""The one agent-side step: its fast path (the learner applies the reduction's tables in one
compiled call) gives exactly the generic path (reduce, act in the turned frame, turn back)."""

import numpy as np
import pytest

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep


class Generic:
    """A learner seen without its fast path."""

    def __init__(self, learner) -> None:
        self._learner = learner

    def __getattr__(self, name):
        if name == "act_raw":
            raise AttributeError(name)
        return getattr(self._learner, name)


@pytest.mark.parametrize("name", ["olpomdp", "frozen", "random", "qlearning"])
def test_the_fast_path_is_the_generic_path(name):
    rng = np.random.default_rng(len(name))
    n, seeds = 64, np.arange(64) * 7
    start = rng.normal(size=(n, 256, 4))
    fast = AgentStep(make_learner(LearnerSpec(name), n, seeds, 3, start))
    slow = AgentStep(Generic(make_learner(LearnerSpec(name), n, seeds, 3, start)))
    assert fast._act_raw is not None and slow._act_raw is None
    for tick in range(300):
        raw = rng.integers(0, 1024, n)
        reward = rng.choice([0.0, 0.0, 5.0], n)
        assert np.array_equal(fast(raw, reward, tick % 50 == 0, tick), slow(raw, reward, tick % 50 == 0, tick))
    assert np.array_equal(fast.learner.get_params(), slow.learner.get_params())


def test_raw_observations_out_of_range_are_refused_on_both_paths():
    for step in (AgentStep(make_learner(LearnerSpec("olpomdp"), 2, [1, 2], 0)),
                 AgentStep(Generic(make_learner(LearnerSpec("olpomdp"), 2, [1, 2], 0)))):
        with pytest.raises(ValueError, match="0..1023"):
            step(np.array([5, 1024]), np.zeros(2), True, 0)
        with pytest.raises(ValueError, match="0..1023"):
            step(np.array([-1, 3]), np.zeros(2), True, 0)
