"""The one agent-side step: its fast path (the learner applies the reduction's tables in one
compiled call) gives exactly the generic path (reduce, act in the turned frame, turn back)."""

import numpy as np
import pytest

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep
from agent_worker.symmetry import N_ACTIONS, REDUCED_OF_RAW, TURNS_OF_RAW
from protocol.observations import N_RAW_OBSERVATIONS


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


def test_a_new_try_begins_after_the_reward_of_the_last_action_of_the_try_before():
    """A try's first tick carries the reward of the last action of the try before (no flush between
    tries in-process): it is observed first, with that try's trace, and only then does the new try
    begin (OLPOMDP's trace reset), as a flush then a new try would have it."""
    spec, raw, zero, reward = LearnerSpec("olpomdp"), np.array([5, 700]), np.zeros(2), np.array([5.0, 5.0])
    step, by_hand = (AgentStep(make_learner(spec, 2, [1, 2], 0)) for _ in range(2))
    for s in (step, by_hand):
        s(raw, zero, True, 0)
        s(raw, zero, False, 1)
    acted = step(raw, reward, True, 2)
    by_hand.finish(reward)  # the reward of tick 1's action, then the try
    by_hand.learner.begin_try(2)
    assert np.array_equal(acted, by_hand(raw, zero, False, 2))
    assert np.array_equal(step.learner.get_params(), by_hand.learner.get_params())
    by_hand_late = AgentStep(make_learner(spec, 2, [1, 2], 0))  # the other order learns otherwise
    by_hand_late(raw, zero, True, 0)
    by_hand_late(raw, zero, False, 1)
    by_hand_late.learner.begin_try(2)
    by_hand_late.finish(reward)
    assert not np.array_equal(step.learner.get_params(), by_hand_late.learner.get_params())


def test_a_table_over_raw_observations_is_handed_the_raw_observation():
    """A table of 1024 rows is over raw observations: the step gives it the raw index, unreduced,
    and takes its action in the world's frame, unturned."""
    raw = int(np.flatnonzero((TURNS_OF_RAW != 0) & (REDUCED_OF_RAW != np.arange(N_RAW_OBSERVATIONS)))[0])
    theta = np.zeros((1, N_RAW_OBSERVATIONS, N_ACTIONS))
    theta[0, raw, 3] = 50.0  # west, by far
    step = AgentStep(make_learner(LearnerSpec("frozen"), 1, [1], 0, theta))
    assert step.learner.observation == "raw"
    assert [int(step(np.array([raw]), np.zeros(1), tick == 0, tick)[0]) for tick in range(20)] == [3] * 20


def test_a_learner_that_wants_observations_of_another_kind_is_refused():
    learner = make_learner(LearnerSpec("olpomdp"), 1, [1], 0)
    learner.observation = "pixels"
    with pytest.raises(ValueError, match="wants 'pixels' observations; expected 'reduced' or 'raw'"):
        AgentStep(learner)


def test_a_reward_is_observed_once_however_often_it_is_handed_over():
    """A flush's reward-only tick, then the next tick, hand the same reward over twice: the step
    observes it once (the world's `owed` does the same on its side)."""
    seeds = np.array([3], dtype=np.uint64)
    once, twice = (AgentStep(make_learner(LearnerSpec("olpomdp"), 1, seeds, 0)) for _ in range(2))
    for step in (once, twice):
        step(np.array([100]), np.zeros(1), True, 0)
    once.finish(np.array([5.0]))
    twice.finish(np.array([5.0]))
    twice.finish(np.array([5.0]))
    assert np.abs(once.learner.get_params()).sum() > 0
    assert np.array_equal(once.learner.get_params(), twice.learner.get_params())
