"""Same seed, same trajectory: replica b of a batch is the batch-of-one run with its seed,
and an agent alone, fed its own perceptions and rewards, makes the same draws."""

import numpy as np

from agent_worker.learners import Olpomdp
from agent_worker.symmetry import reduce, world_action
from orchestrator.curriculum import load_curriculum
from orchestrator.experiments import train
from orchestrator.inprocess import BatchedRun, learner_seeds
from world_service.engine import CubeWorld
from world_service.maps import parse_map
from world_service.perception import perceive

SEED = 77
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


def trajectory(seeds, tries=6, ticks=40):
    """Snapshots of every world after every tick, and the final tables, of a learning run."""
    world = CubeWorld(7, 7, seeds, [0, 1, 0, 1], [0, 1, 0, 1])
    seeds, ids = learner_seeds(world.seeds, world.n_agents)
    learner = Olpomdp(np.zeros((world.batch * 4, 256, 4)), seeds, ids, alpha=1.0, beta=0.8)
    run = BatchedRun(world, learner)
    frames = []
    for i in range(tries):
        start = NEAR_FUSION if i % 2 == 0 else None
        run.run_try(ticks, start, on_tick=lambda f: frames.append([world.snapshot(b) for b in range(world.batch)]))
    return frames, learner.theta.reshape(world.batch, 4, 256, 4)


def test_each_replica_of_a_batch_is_the_run_of_one_with_its_seed():
    seeds = SEED + np.arange(5)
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
    short = type(curriculum)(curriculum.experiments[:2], curriculum.agent_colours, curriculum.cube_colours)
    a = train(short, batch=3, seed=5, progress=False)
    b = train(short, batch=3, seed=5, progress=False)
    c = train(short, batch=3, seed=6, progress=False)
    assert np.array_equal(a.tables.theta, b.tables.theta)
    assert not np.array_equal(a.tables.theta, c.tables.theta)
    assert [e.mean for e in a.curve.efficiency] == [e.mean for e in b.curve.efficiency]


def test_an_agent_alone_fed_its_own_perceptions_reproduces_its_batched_self():
    """What a worker process will do: one table, its own observations and rewards."""
    world = CubeWorld(7, 7, SEED + np.arange(3), [0, 1, 1, 0], [0, 1, 1, 0])
    learner = Olpomdp(np.zeros((12, 256, 4)), *learner_seeds(world.seeds, world.n_agents), alpha=1.0, beta=0.9)
    seen = []  # per tick: (tick, raw perceptions, world actions, rewards)
    for i in range(20):
        if i % 2:
            world.place_randomly()
        else:
            world.load_map(NEAR_FUSION)
        learner.begin_try(world.tick)
        for _ in range(50):
            raw = perceive(world).raw
            reduced, turns = reduce(raw.ravel())
            actions = world_action(learner.act(reduced, world.tick), turns).reshape(3, 4)
            tick = world.tick
            result = world.step(actions)
            learner.observe(result.rewards.ravel())
            seen.append((tick, raw, actions, result.rewards))
    b, agent = 1, 1
    alone = Olpomdp(np.zeros((1, 256, 4)), world.seeds[b], agent, alpha=1.0, beta=0.9)
    for i, (tick, raw, actions, rewards) in enumerate(seen):
        if i % 50 == 0:
            alone.begin_try(tick)
        reduced, turns = reduce(raw[b, agent : agent + 1])
        assert world_action(alone.act(reduced, tick), turns)[0] == actions[b, agent]
        alone.observe(rewards[b, agent : agent + 1])
    assert np.array_equal(alone.theta[0], learner.theta[b * 4 + agent])
    assert sum(r[b, agent] for *_, r in seen) > 0
