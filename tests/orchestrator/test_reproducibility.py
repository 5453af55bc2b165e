"""Same seed, same trajectory: replica b of a batch is the batch-of-one run with its world
seed, and an agent alone, fed its own perceptions and rewards, makes the same draws."""

import numpy as np

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep
from orchestrator.curriculum import Curriculum, load_curriculum
from orchestrator.inprocess import InProcessRuntime
from orchestrator.training import RunConfig, train_in_process
from protocol.seeds import world_seed, world_seeds
from world_service.maps import parse_map

SEED = 77
LEARNER = LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.8})
# Two pairs each one push from a fusion, so that random policies fuse and learn too.
NEAR_FUSION = parse_map("""
.......
.YybB..
.......
.BbyY..
.......
.......
.......
""")


def four_agents(seeds, colours=(0, 1, 0, 1), learner=LEARNER) -> InProcessRuntime:
    runtime = InProcessRuntime(seeds)
    runtime.configure(7, 7, [0, 1, 0, 1])
    for colour in colours:
        runtime.add_agent(colour, learner)
    return runtime


def trajectory(seeds, tries=6, ticks=40):
    """Snapshots of every world after every tick, and the final tables, of a learning run."""
    runtime = four_agents(seeds)
    frames = []
    for i in range(tries):
        runtime.begin_try(NEAR_FUSION if i % 2 == 0 else None)
        for _ in range(ticks):
            runtime.tick_once()
            frames.append([runtime.world.snapshot(b) for b in range(runtime.batch)])
    return frames, np.stack([runtime.params(a) for a in range(4)], axis=1)


def test_each_replica_of_a_batch_is_the_run_of_one_with_its_seed():
    seeds = world_seeds(SEED, 5)
    batched_frames, batched_theta = trajectory(seeds)
    fusions = 0
    for b, seed in enumerate(seeds):
        frames, theta = trajectory([seed])
        assert [f[0] for f in frames] == [f[b] for f in batched_frames]
        assert np.array_equal(theta[0], batched_theta[b])
        fusions += np.abs(theta[0]).sum() > 0
    assert fusions > 0  # some learning happened, so the tables were really compared


def test_the_same_seed_gives_the_same_training_run():
    curriculum = load_curriculum("paper")
    short = Curriculum(curriculum.experiments[:2])
    a = train_in_process(RunConfig(short, seed=5, batch=3))
    b = train_in_process(RunConfig(short, seed=5, batch=3))
    c = train_in_process(RunConfig(short, seed=6, batch=3))
    assert np.array_equal(a.tables.theta, b.tables.theta)
    assert not np.array_equal(a.tables.theta, c.tables.theta)
    assert [e.mean for e in a.curve.efficiency] == [e.mean for e in b.curve.efficiency]
    assert a.tables.meta["world_seeds"] == [int(s) for s in world_seeds(5, 3)]


def test_runs_with_different_seeds_share_no_world():
    a, b = set(world_seeds(1, 1000).tolist()), set(world_seeds(7, 1000).tolist())
    assert len(a) == len(b) == 1000 and not a & b
    assert world_seed(7, 3) == int(world_seeds(7, 5)[3]) == int(world_seeds(7, 2, first=3)[0])


def test_world_b_of_a_run_can_be_rerun_alone():
    curriculum = Curriculum(load_curriculum("paper").experiments[:2])
    batch = train_in_process(RunConfig(curriculum, seed=9, batch=4))
    alone = train_in_process(RunConfig(curriculum, seed=9, batch=1, first_world=2))
    assert np.array_equal(alone.tables.theta[0], batch.tables.theta[2])


class Recorder:
    """An agent-side step that records what it was given and what it answered."""

    def __init__(self, step: AgentStep) -> None:
        self.step, self.learner, self.seen = step, step.learner, []

    def __call__(self, raw, reward, new_try, tick):
        actions = self.step(raw, reward, new_try, tick)
        self.seen.append((tick, raw.copy(), reward.copy(), new_try, actions.copy()))
        return actions

    def finish(self, reward):
        self.seen.append(("finish", reward.copy()))
        self.step.finish(reward)


def test_an_agent_alone_fed_its_own_perceptions_reproduces_its_batched_self():
    """What a worker process does: one table, its own perceptions and rewards."""
    seeds = world_seeds(SEED, 3)
    runtime = four_agents(seeds, colours=(0, 1, 1, 0), learner=LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.9}))
    recorder = runtime.steps[1] = Recorder(runtime.steps[1])
    for i in range(20):
        runtime.run_try(50, NEAR_FUSION if i % 2 == 0 else None)
    batched = runtime.params(1)
    b = 1
    alone = AgentStep(make_learner(LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.9}), 1, seeds[b], 1))
    rewarded = 0.0
    for record in recorder.seen:
        if record[0] == "finish":
            alone.finish(record[1][b:b + 1])
            continue
        tick, raw, reward, new_try, actions = record
        assert alone(raw[b:b + 1], reward[b:b + 1], new_try, tick)[0] == actions[b]
        rewarded += reward[b]
    assert np.array_equal(alone.learner.get_params()[0], batched[b])
    assert rewarded > 0
