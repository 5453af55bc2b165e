"""Same seed, same trajectory: replica b of a batch is the batch-of-one run with its world
seed, and an agent alone, fed its own perceptions and rewards, makes the same draws."""

from dataclasses import replace

import numpy as np

from agent_worker.registry import LearnerSpec, make_learner
from agent_worker.step import AgentStep
from agent_worker.symmetry import reduce
from orchestrator.curriculum import Curriculum, load_curriculum
from orchestrator.inprocess import InProcessRuntime
from orchestrator.training import RunConfig, train_in_process
from protocol.seeds import world_seed, world_seeds
from tests.orchestrator.igrl_process import SURE
from world_service.maps import parse_map
from world_service.perception import perceive
from world_service.rules import E, W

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


def pushing_at_the_start(colours) -> list[np.ndarray]:
    """Tables for agents of these colours that, from NEAR_FUSION, surely push their pair of
    cubes (a preference of SURE in the row each one sees there) and are uniform elsewhere:
    both pairs fuse at the first tick of every try from NEAR_FUSION, whatever the draws."""
    probe = InProcessRuntime([0])
    probe.configure(7, 7, [0, 1, 0, 1])
    for colour in colours:
        probe.add_agent(colour, LearnerSpec("random"))
    probe.begin_try(NEAR_FUSION)
    reduced, turns = reduce(perceive(probe.world).raw[0])
    tables = []
    for agent in range(len(colours)):
        x = int(probe.world.cell_x[probe.world.agent_cell[0, agent]])
        push = E if x == 1 else W  # the west agent of a pair pushes east, the east one west
        table = np.zeros((1, 256, 4))
        table[0, reduced[agent], (push - turns[agent]) % 4] = SURE
        tables.append(table)
    return tables


def four_agents(seeds, colours=(0, 1, 0, 1), learner=LEARNER) -> InProcessRuntime:
    runtime = InProcessRuntime(seeds)
    runtime.configure(7, 7, [0, 1, 0, 1])
    for colour, table in zip(colours, pushing_at_the_start(colours)):
        runtime.add_agent(colour, learner, np.repeat(table, len(runtime.seeds), axis=0))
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
    start = np.stack([t[0] for t in pushing_at_the_start((0, 1, 0, 1))])
    for b, seed in enumerate(seeds):
        frames, theta = trajectory([seed])
        assert [f[0] for f in frames] == [f[b] for f in batched_frames]
        assert np.array_equal(theta[0], batched_theta[b])
        # The scripted fusions of every NEAR_FUSION try rewarded every agent: the tables
        # learned, so they were really compared.
        assert not np.array_equal(theta[0], start)


def short_paper(tries=(60, 40)) -> Curriculum:
    """The paper's first two experiments, with fewer tries."""
    return Curriculum(tuple(replace(e, tries=n) for e, n in zip(load_curriculum("paper").experiments, tries)))


def test_the_same_seed_gives_the_same_training_run():
    short = short_paper()
    a = train_in_process(RunConfig(short, seed=5, batch=3))
    b = train_in_process(RunConfig(short, seed=5, batch=3))
    c = train_in_process(RunConfig(short, seed=6, batch=3))
    assert np.array_equal(a.tables.theta, b.tables.theta)
    # Random pairs from one push of a fusion fuse about once in three tries: hundreds of
    # fusions, each credited to a seed's own draws, make the tables differ.
    assert not np.array_equal(a.tables.theta, c.tables.theta)
    assert [e.mean for e in a.curve.efficiency] == [e.mean for e in b.curve.efficiency]
    assert a.tables.meta["world_seeds"] == [int(s) for s in world_seeds(5, 3)]


def test_runs_with_different_seeds_share_no_world():
    a, b = set(world_seeds(1, 1000).tolist()), set(world_seeds(7, 1000).tolist())
    assert len(a) == len(b) == 1000 and not a & b
    assert world_seed(7, 3) == int(world_seeds(7, 5)[3]) == int(world_seeds(7, 2, first=3)[0])


def test_world_b_of_a_run_can_be_rerun_alone():
    curriculum = short_paper()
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
    colours = (0, 1, 1, 0)
    runtime = four_agents(seeds, colours=colours, learner=LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.9}))
    recorder = runtime.steps[1] = Recorder(runtime.steps[1])
    for i in range(20):
        runtime.run_try(50, NEAR_FUSION if i % 2 == 0 else None)
    batched = runtime.params(1)
    b = 1
    alone = AgentStep(make_learner(LearnerSpec("olpomdp", {"alpha": 1.0, "beta": 0.9}), 1, seeds[b], 1,
                                   pushing_at_the_start(colours)[1]))
    rewarded = 0.0
    for record in recorder.seen:
        if record[0] == "finish":
            alone.finish(record[1][b:b + 1])
            continue
        tick, raw, reward, new_try, actions = record
        assert alone(raw[b:b + 1], reward[b:b + 1], new_try, tick)[0] == actions[b]
        rewarded += reward[b]
    assert np.array_equal(alone.learner.get_params()[0], batched[b])
    assert rewarded >= 10 * 5.0  # the scripted fusion of each of the 10 NEAR_FUSION tries, at least


def test_an_agent_after_a_gap_in_the_ids_draws_as_its_id_says():
    """Draws are keyed by agent id (docs/rules.md): agent 2, after id 1 was given up, acts as a
    learner of agent 2 built alone does, not as one of the runtime's second agent."""
    seeds = world_seeds(4, 2)
    spec = LearnerSpec("olpomdp")
    runtime = InProcessRuntime(seeds)
    runtime.configure(6, 6, [0, 1])
    runtime.add_agent(0, spec)
    runtime.skip_agent(1)
    assert runtime.add_agent(0, spec) == 2
    runtime.begin_try(None)  # the id given up holds no cell: two agents placed, not three
    assert runtime.world.agent_present.tolist() == [True, False, True] and sorted(runtime.agents) == [0, 2]
    assert int((runtime.world.agent_cell[0] >= 0).sum()) == 2
    alone, second = make_learner(spec, 2, seeds, 2), make_learner(spec, 2, seeds, 1)
    observations = np.array([5, 9])
    ours = [runtime.learner(2).act(observations, t).tolist() for t in range(40)]
    assert ours == [alone.act(observations, t).tolist() for t in range(40)]
    assert ours != [second.act(observations, t).tolist() for t in range(40)]
    runtime.close()
