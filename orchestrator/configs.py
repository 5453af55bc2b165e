"""The typed configs of what the command line does (docs/api.md): a job of learning (`igrl train`,
`igrl run`), the processes of a run over zenoh, a measure of fixed policies.

A field is the option of the same name (`then_ticks` is `--then-ticks`) with the same default;
the checks made before any work (`orchestrator.job_setup`, `orchestrator.api.evaluate`) name a
field by its option, so a script and the command line get the same refusals."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field

from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA
from agent_worker.params import PolicyTables
from world_service.rules import Rules

from .checks import DEFAULT_MEMORY_LIMIT_GB
from .supervision import DEFAULT_MAX_RESTARTS

DEFAULT_BATCH = 32
DEFAULT_WINDOW = 1000
DEFAULT_EVALUATION_SEED = 1000
"""`igrl evaluate`'s run seed by default: not the 0 of `igrl train` and `igrl run`, so that a default
measure plays other worlds than a default run learned in."""
BASELINES = ("random", "heuristic")

Path_ = str | os.PathLike


@dataclass(frozen=True)
class TrainConfig:
    """A job of learning, as `igrl train` and `igrl run` take it: what to learn, and where to write."""

    curriculum: str | None = None
    """A curriculum file, or the name of a shipped one (paper, paper-grow, auto); None: `ticks` of
    learning from random placement."""
    ticks: int = 100_000
    """Without a curriculum: ticks of learning."""
    then_ticks: int = 0
    """With a curriculum: ticks of random placement on its last grid afterwards."""
    try_ticks: int | None = None
    """Ticks per try of random placement (None: 1000, or the whole run when it is shorter)."""
    width: int = 8
    height: int = 8
    agents: int = 2
    """Agents alternating yellow, blue, yellow... (an odd number has one more yellow); a
    curriculum with maps brings its own."""
    cubes: int = 2
    """Cubes, alternating yellow, blue... like the agents."""
    learner: str = "olpomdp"
    alpha: float = DEFAULT_ALPHA
    beta: float = DEFAULT_BETA
    learner_config: Mapping | None = None
    """Options of the learner (instead of `alpha` and `beta`)."""
    start: Path_ | None = None
    """A params file whose tables the first agents start from (copied by colour)."""
    window: int | None = None
    """Ticks per point of the learning curve (None: 1000, or the whole run when it is shorter)."""
    seed: int = 0
    """Run seed: world b plays the world seed key(seed, WORLD, b) (protocol/seeds.py)."""
    batch: int = DEFAULT_BATCH
    """Independent worlds learning side by side."""
    world: int = 0
    """The first world of the run seed to play: the batch plays worlds world .. world + batch - 1."""
    rules: Rules = field(default_factory=Rules)
    max_memory: float = DEFAULT_MEMORY_LIMIT_GB
    """Refuse a job estimated to need more memory than this, in GB."""
    out: Path_ | None = None
    """The params file to write, also the checkpoint while running (None: nothing written, no
    checkpoint)."""
    curve_out: Path_ | None = None
    """The learning curve and summary as JSON; beside it the curve as a PNG when matplotlib is there."""
    checkpoint_every: int = 10_000
    """Ticks between checkpoints written to `out` (at the end of a try)."""
    resume: Path_ | None = None
    """The checkpoint of the interrupted job to continue (its `out`)."""
    tensorboard: Path_ | None = None
    """A folder for TensorBoard scalars, one point per curve window (the `tracking` extra)."""


@dataclass(frozen=True)
class ZenohConfig:
    """The processes of a run over zenoh (`igrl run`): a world service and one worker per agent."""

    run_id: str = "main"
    """The run's id: every zenoh key is under igrl/RUN_ID."""
    listen: str | None = None
    """Where the world service listens (None: tcp/127.0.0.1:7447, or a free loopback port when taken)."""
    deadline: float = 2.0
    """Seconds an agent has to answer a tick."""
    max_misses: int = 3
    """Deadlines missed in a row before an agent is detached."""
    run_dir: Path_ | None = None
    """Logs, the workers' checkpoints, the journal (None: OUT.run beside the job's `out`)."""
    view: bool = False
    """The world publishes the whole grid (igrl watch)."""
    max_restarts: int = DEFAULT_MAX_RESTARTS
    """Deaths of the world or a worker survived by restarting every process and rewinding."""
    local_link: bool = True
    """The world offers its workers a local link for their ticks and actions (False: all over zenoh)."""


@dataclass(frozen=True, eq=False)
class EvaluateConfig:
    """A measure of fixed policies by the Table 2 protocol, as `igrl evaluate` takes it: `series`
    series of `ticks` ticks, each from a new random placement in world r of `seed`."""

    params: Path_ | PolicyTables | None = None
    """Learned tables, or a params file of them (copied by colour, replica r to series r mod R)."""
    baseline: str | None = None
    """Instead of `params`: "random" (uniform random policies) or "heuristic" (agent_worker/heuristic.py)."""
    width: int = 10
    height: int = 10
    agents: int = 2
    """Agents alternating yellow, blue, yellow... (an odd number has one more yellow)."""
    cubes: int = 2
    series: int = 100
    ticks: int = 1000
    seed: int = DEFAULT_EVALUATION_SEED
    """The run seed of the series' worlds (series r plays world r)."""
    rules: Rules = field(default_factory=Rules)
    max_memory: float = DEFAULT_MEMORY_LIMIT_GB

    def __post_init__(self) -> None:
        if (self.params is None) == (self.baseline is None):
            raise ValueError("give exactly one of params and baseline")
        if self.baseline is not None and self.baseline not in BASELINES:
            raise ValueError(f"baseline {self.baseline!r}: expected one of {', '.join(BASELINES)}")
