"""Training and measuring policies in-process, on batches of independent worlds."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from agent_worker.learners import Olpomdp, TabularPolicy, UniformRandom
from agent_worker.params import PolicyTables
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS
from protocol.seeds import world_seeds
from world_service.engine import CubeWorld
from world_service.rules import Rules, alternating_colours, fits

from .curriculum import Curriculum
from .inprocess import BatchedRun, learner_seeds
from .progress import Progress
from .stats import Interval, mean_interval

DEFAULT_ALPHA = 0.3
DEFAULT_BETA = 0.8


@dataclass(frozen=True)
class Population:
    """A batch of random-placement worlds of one size and roster."""

    width: int = 8
    height: int = 8
    agents: int = 2
    cubes: int = 2
    batch: int = 64
    seed: int = 0
    """World b of the batch runs with world seed `protocol.seeds.world_seed(seed, b)`."""
    rules: Rules = field(default_factory=Rules)

    def world(self) -> CubeWorld:
        if self.agents < 1 or self.cubes < 0 or self.batch < 1:
            raise ValueError("need at least one agent, no negative cube count and a batch of at least one")
        if not fits(self.width, self.height, self.agents, self.cubes):
            raise ValueError(
                f"{self.agents} agents and {self.cubes} cubes do not fit a {self.width}x{self.height} grid"
            )
        seeds = world_seeds(self.seed, self.batch)
        return CubeWorld(self.width, self.height, seeds, alternating_colours(self.agents),
                         alternating_colours(self.cubes), self.rules)


@dataclass
class Curve:
    """Efficiency (fusions per 1000 ticks) per window of ticks, over the batch."""

    window: int
    ticks: list[int] = field(default_factory=list)
    efficiency: list[Interval] = field(default_factory=list)

    def as_dict(self) -> dict:
        return {"window": self.window, "ticks": self.ticks, "efficiency": [e.as_dict() for e in self.efficiency]}


@dataclass
class TrainResult:
    tables: PolicyTables
    curve: Curve
    experiments: list[dict] = field(default_factory=list)
    """Name, first tick and length of each experiment of the curriculum."""


def train(
    curriculum: Curriculum,
    batch: int = 64,
    seed: int = 0,
    alpha: float = DEFAULT_ALPHA,
    beta: float = DEFAULT_BETA,
    rules: Rules = Rules(),
    window: int = 1000,
    start_tables: PolicyTables | None = None,
    progress: bool = True,
) -> TrainResult:
    """OLPOMDP in every agent of `batch` independent worlds (world b has world seed world_seed(seed, b)),
    through the curriculum's experiments; the learners carry over from one to the next."""
    if batch < 1 or window < 1:
        raise ValueError("batch and window must be positive")
    seeds = world_seeds(seed, batch)
    colours = np.asarray(curriculum.agent_colours, dtype=np.int8)
    n = batch * len(colours)
    if start_tables is None:
        theta = np.zeros((n, N_REDUCED_OBSERVATIONS, N_ACTIONS))
    else:
        theta = start_tables.for_roster(colours, batch).reshape(n, N_REDUCED_OBSERVATIONS, N_ACTIONS)
    learner = Olpomdp(theta, *learner_seeds(seeds, len(colours)), alpha, beta)
    curve = Curve(window)
    counted = np.zeros(batch, dtype=np.int64)
    elapsed = 0
    meter = Progress("train", curriculum.total_ticks, progress)

    def record(fusions: np.ndarray) -> None:
        nonlocal elapsed
        counted[:] += fusions
        elapsed += 1
        if elapsed % window == 0:
            curve.ticks.append(elapsed)
            curve.efficiency.append(mean_interval(counted * 1000.0 / window))
            counted[:] = 0
            meter.update(elapsed)

    experiments = []
    for experiment in curriculum.experiments:
        world = CubeWorld(experiment.width, experiment.height, seeds, colours, curriculum.cube_colours, rules)
        world.tick = elapsed
        experiments.append({"name": experiment.name, "first_tick": elapsed, "ticks": experiment.total_ticks})
        run = BatchedRun(world, learner)
        for _ in range(experiment.tries):
            run.run_try(experiment.ticks, experiment.start, on_tick=record)
    meter.close()
    meta = {
        "learned_by": "olpomdp",
        "alpha": alpha,
        "beta": beta,
        "batch": batch,
        "seed": seed,
        "rules": asdict(rules),
        "experiments": experiments,
    }
    tables = PolicyTables(learner.theta.reshape(batch, len(colours), N_REDUCED_OBSERVATIONS, N_ACTIONS), colours, meta)
    return TrainResult(tables, curve, experiments)


def evaluate(population: Population, tables: PolicyTables | None, ticks: int = 1000, progress: bool = True) -> Interval:
    """Fixed policies (uniform random when `tables` is None): one series of `ticks` ticks
    from a random placement per world of the batch; efficiency = fusions per 1000 ticks."""
    world = population.world()
    seeds, ids = learner_seeds(world.seeds, world.n_agents)
    if tables is None:
        policy: TabularPolicy = UniformRandom(len(seeds), seeds, ids)
    else:
        theta = tables.for_roster(world.agent_colour, world.batch)
        policy = TabularPolicy(theta.reshape(len(seeds), N_REDUCED_OBSERVATIONS, N_ACTIONS), seeds, ids)
    meter = Progress("evaluate", ticks, progress)
    done = 0

    def count(_: np.ndarray) -> None:
        nonlocal done
        done += 1
        meter.update(done)

    fusions = BatchedRun(world, policy).run_try(ticks, on_tick=count)
    meter.close()
    return mean_interval(fusions * 1000.0 / ticks)
