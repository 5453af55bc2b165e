"""The runner's wiring, seen from a recording learner: when tries begin, what each learner
is shown, what the world is told, and whose row a reward reaches, with four agents of both
colours (with two, a swap of agents is invisible) and two worlds (a swap of worlds too)."""

from __future__ import annotations

import numpy as np
import pytest

from agent_worker import registry
from agent_worker.registry import LearnerSpec
from agent_worker.symmetry import REDUCED_OF_RAW, TURNS_OF_RAW
from orchestrator.curriculum import Curriculum, Experiment
from orchestrator.inprocess import InProcessRuntime
from orchestrator.training import RunConfig, run_curriculum
from protocol.seeds import world_seeds
from world_service.maps import parse_map
from world_service.perception import perceive
from world_service.rules import E, N, W

# Four agents whose nearest agent of the other colour lies N, E, S, W of one of them: the
# symmetry reduction turns each frame differently.
TURNED = parse_map("""
..Y...
...B..
..y...
.Y.b..
.B....
......
""")
# Two pairs, each one push from a fusion: agents 0 (yellow) and 1 (blue) on row 1, agents
# 2 (blue) and 3 (yellow) on row 3.
TWO_PAIRS = parse_map("""
........
.YybB...
........
.BbyY...
........
""")


class Recording:
    """A learner that logs every call and plays a script: act returns script(agent, tick, observations)."""

    name = "recording"
    observation = "reduced"

    def __init__(self, n, agent, params, log, script):
        self.n, self.agent, self.log, self.script = n, agent, log, script
        self.params = np.zeros((n, 256, 4)) if params is None else np.array(params)

    def begin_try(self, tick):
        self.log.append(("begin_try", self.agent, tick))

    def act(self, observations, tick):
        actions = np.asarray(self.script(self.agent, tick, observations), dtype=np.int64)
        self.log.append(("act", self.agent, tick, np.array(observations), actions.copy()))
        return actions

    def observe(self, rewards):
        self.log.append(("observe", self.agent, np.array(rewards)))

    def get_params(self):
        return self.params.copy()

    def set_params(self, params):
        self.params = np.array(params)

    def config(self):
        return {}


@pytest.fixture
def recording(monkeypatch):
    """Register the recording learner; returns (log, set_script)."""
    log, script = [], {"play": lambda agent, tick, obs: np.full(len(obs), N)}

    def make(n, seeds, agent_ids, params):
        return Recording(n, int(np.atleast_1d(agent_ids)[0]), params, log,
                         lambda *a: script["play"](*a))

    monkeypatch.setitem(registry.BUILTIN, "recording", make)
    return log, lambda play: script.update(play=play)


def calls(log, kind, agent):
    return [entry for entry in log if entry[0] == kind and entry[1] == agent]


def test_each_try_begins_once_at_its_first_tick_for_every_agent_grown_ones_included(recording):
    log, _ = recording
    experiments = (
        Experiment(3, 2, 6, 6, TURNED, "map", (0, 1, 0, 1), (0, 1)),
        Experiment(5, 2, 8, 8, None, "grown", (0, 1, 0, 1, 0, 1), (0, 1)),
    )
    config = RunConfig(Curriculum(experiments), seed=4, batch=2, learner=LearnerSpec("recording"), window=4)
    result = run_curriculum(config, InProcessRuntime(config.world_seeds(), config.rules))
    assert result.tables.theta.shape[1] == 6
    for agent in range(6):
        starts = [0, 3, 6, 11] if agent < 4 else [6, 11]
        assert [tick for _, _, tick in calls(log, "begin_try", agent)] == starts, agent
        assert [entry[2] for entry in calls(log, "act", agent)] == list(range(starts[0], 16))
        # Every action's reward is observed once, before the next try's reset and the next action.
        mine = [entry[0] for entry in log if entry[1] == agent]
        assert mine == [kind for tick in range(starts[0], 16)
                        for kind in (("begin_try",) if tick in starts else ()) + ("act", "observe")], agent


def test_the_learner_sees_the_reduced_observation_and_the_world_gets_its_action_turned_back(recording):
    log, play = recording
    play(lambda agent, tick, obs: np.full(len(obs), (agent + tick) % 4))  # a' varies by agent and tick
    runtime = InProcessRuntime(world_seeds(3, 2))
    runtime.configure(6, 6, [0, 1])
    for colour in (0, 1, 0, 1):
        runtime.add_agent(colour, LearnerSpec("recording"))
    runtime.begin_try(TURNED)
    assert sorted(perceive(runtime.world).oa[0].tolist()) == [0, 1, 2, 3]  # four different turns
    seen = []
    real_step = runtime.world.step

    def step(actions):
        seen.append((perceive(runtime.world).raw.copy(), np.array(actions)))
        return real_step(actions)

    runtime.world.step = step
    for _ in range(12):
        runtime.tick_once()
    for tick, (raw, actions) in enumerate(seen):
        for agent in range(4):
            _, _, when, observations, turned = calls(log, "act", agent)[tick]
            assert when == tick
            assert observations.tolist() == REDUCED_OF_RAW[raw[:, agent]].tolist()
            assert actions[:, agent].tolist() == ((turned + TURNS_OF_RAW[raw[:, agent]]) % 4).tolist()


def test_rewards_reach_the_fusing_agents_rows_in_their_own_world(recording):
    """World 0: agents 0 and 1 fuse; world 1: agents 2 and 3; the others walk away."""
    log, play = recording
    runtime = InProcessRuntime(world_seeds(8, 2))
    runtime.configure(8, 5, [0, 1, 1, 0])
    for colour in (0, 1, 1, 0):
        runtime.add_agent(colour, LearnerSpec("recording"))
    runtime.begin_try(TWO_PAIRS)
    turns = TURNS_OF_RAW[perceive(runtime.world).raw[0]]
    fuse = {0: E, 1: W, 2: E, 3: W}
    away = {0: W, 1: E, 2: W, 3: E}
    fusing = {0: (0, 1), 1: (2, 3)}  # world -> its fusing agents
    scripted = {agent: np.array([(fuse if agent in fusing[b] else away)[agent] for b in (0, 1)]) for agent in range(4)}

    def play_it(agent, tick, obs):  # world actions wanted, turned into each agent's frame
        return ((scripted[agent] if tick == 0 else away[agent]) - turns[agent]) % 4

    play(play_it)
    fusions = runtime.run_try(1, TWO_PAIRS)
    assert fusions.tolist() == [[1], [1]]
    runtime.run_try(1, TWO_PAIRS)  # walking away: no fusion, no reward
    for agent in range(4):
        runtime.params(agent)  # the last reward is observed
        rewards = [entry[2].tolist() for entry in calls(log, "observe", agent)]
        expected = [5.0 if agent in fusing[b] else 0.0 for b in (0, 1)]
        assert rewards == [expected, [0.0, 0.0]], agent
