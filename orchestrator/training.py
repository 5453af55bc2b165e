"""One training run, written once for both runtimes: the curriculum loop, the learning
curve, growth of the group by cloning, checkpoints and the run's metadata.

    config = RunConfig(curriculum, seed=1, batch=32)
    result = train(config)                       # in-process; train(config, OverZenoh(...)) over processes

The loop gives every experiment its grid and cubes, grows the group where the curriculum
says so (new agents copy learned agents of their colour, round robin), and plays the
tries.  Every `checkpoint_every` ticks, at the end of a try, and when `stop` is set, it
writes a checkpoint: a params file whose metadata says where the run stands.  At a try's
end the world holds nothing a new try does not reset, so a run resumed from a checkpoint
(`resume=`) follows exactly the trajectory of the uninterrupted one.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agent_worker import params as params_file
from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA
from agent_worker.params import PolicyTables
from agent_worker.registry import LearnerSpec
from protocol.provenance import provenance
from protocol.seeds import derived_seed, world_seeds
from world_service.rules import Rules

from .auto_curriculum import Teacher
from .curriculum import Curriculum, Experiment
from .runtime import Runtime, RuntimeFactory, in_process
from .stats import Interval, mean_interval

DEFAULT_LEARNER = LearnerSpec("olpomdp", {"alpha": DEFAULT_ALPHA, "beta": DEFAULT_BETA})
DEFAULT_TRY_TICKS = 1000
"""Ticks per try of random placement: as long as a Table 2 series (tuned, docs/results.md)."""


@dataclass(frozen=True)
class RunConfig:
    """Everything that decides a training run's trajectory, and where it writes."""

    curriculum: Curriculum
    seed: int = 0
    """Run seed: world b gets the world seed protocol.seeds.world_seed(seed, first_world + b)."""
    batch: int = 32
    """Independent worlds learning side by side (the multi-process runtime runs one)."""
    first_world: int = 0
    """Index of the first world of the run seed to play (rerun one world of a batch alone)."""
    learner: LearnerSpec = DEFAULT_LEARNER
    rules: Rules = field(default_factory=Rules)
    window: int = 1000
    """Ticks per point of the learning curve."""
    start: PolicyTables | None = None
    """Tables the first agents start from (copied by colour), instead of the learner's own."""
    checkpoint: Path | None = None
    """Where checkpoints go (atomically replaced); None: no checkpoints."""
    checkpoint_every: int = 10_000
    """Ticks between checkpoints (taken at the end of a try)."""

    def world_seeds(self) -> np.ndarray:
        return world_seeds(self.seed, self.batch, self.first_world)

    def identity(self) -> dict:
        """What must match for a checkpoint to be resumed by this config."""
        return {
            "seed": self.seed, "batch": self.batch, "first_world": self.first_world,
            "learner": self.learner.as_dict(), "rules": self.rules.as_dict(), "window": self.window,
            "experiments": [e.as_dict() for e in self.curriculum.experiments],
        }


@dataclass
class Curve:
    """Efficiency (fusions per 1000 ticks) per window of ticks, mean and interval over worlds."""

    window: int
    batch: int
    ticks: list[int] = field(default_factory=list)
    efficiency: list[Interval] = field(default_factory=list)
    _counted: np.ndarray | None = None
    _in_window: int = 0
    _elapsed: int = 0

    def __post_init__(self) -> None:
        if self._counted is None:
            self._counted = np.zeros(self.batch, dtype=np.int64)

    def record(self, fusions: np.ndarray) -> None:
        """Fusions per world and tick, (batch, ticks), in order."""
        done = 0
        while done < fusions.shape[1]:
            take = min(fusions.shape[1] - done, self.window - self._in_window)
            self._counted += fusions[:, done:done + take].sum(axis=1)
            self._in_window += take
            self._elapsed += take
            done += take
            if self._in_window == self.window:
                self.ticks.append(self._elapsed)
                self.efficiency.append(mean_interval(self._counted * 1000.0 / self.window))
                self._counted[:] = 0
                self._in_window = 0

    def as_dict(self) -> dict:
        # copies: a checkpoint held in memory (what a rewind resumes) must not grow with the curve
        return {"window": self.window, "ticks": list(self.ticks), "efficiency": [e.as_dict() for e in self.efficiency]}

    def state(self) -> dict:
        """Everything needed to continue the curve after a resume."""
        return {**self.as_dict(), "counted": self._counted.tolist(), "in_window": self._in_window,
                "elapsed": self._elapsed}

    @classmethod
    def from_state(cls, state: dict, batch: int) -> Curve:
        efficiency = [Interval(e["mean"], *(e["ci95"] or (None, None)), e["n"]) for e in state["efficiency"]]
        return cls(state["window"], batch, list(state["ticks"]), efficiency,
                   np.asarray(state["counted"], dtype=np.int64), state["in_window"], state["elapsed"])


@dataclass
class TrainResult:
    tables: PolicyTables
    curve: Curve
    experiments: list[dict] = field(default_factory=list)
    """Name, first tick and length of each experiment of the curriculum."""
    complete: bool = True
    auto: dict[int, list[dict]] = field(default_factory=dict)
    """The starts each automatic experiment (by index) chose, with their measured success."""


class Interrupted(Exception):
    """The run stopped early, on request, after writing `result` (a checkpoint) at `tick`."""

    def __init__(self, result: TrainResult, tick: int) -> None:
        super().__init__(f"interrupted at tick {tick}")
        self.result, self.tick = result, tick


@dataclass
class _Position:
    experiment: int = 0
    tries_done: int = 0
    tick: int = 0


def run_curriculum(
    config: RunConfig,
    runtime: Runtime,
    resume: PolicyTables | None = None,
    stop: threading.Event | None = None,
    on_progress: Callable[[int, Curve], None] | None = None,
    on_checkpoint_error: Callable[[OSError], None] | None = None,
    on_checkpoint: Callable[[PolicyTables], None] | None = None,
) -> TrainResult:
    """Play the curriculum of `config` on `runtime` (already holding no agent).

    A checkpoint that cannot be written (a full disk) raises, unless `on_checkpoint_error`
    is given: then it is told, the last good checkpoint stays in place and the run goes on.
    `on_checkpoint` gets every checkpoint taken, written or not (what a rewind resumes)."""
    curve = Curve(config.window, runtime.batch)
    position = _Position()
    experiments = _experiment_starts(config.curriculum)
    lineage: dict[int, dict] = {}
    auto: dict[int, list[dict]] = {}
    teachers: dict[int, Teacher] = {}

    def teacher_of(index: int) -> Teacher | None:
        """The automatic experiment's teacher (rebuilt from its record on a resume), or None."""
        e = config.curriculum.experiments[index]
        if e.auto is not None and index not in teachers:
            teachers[index] = Teacher.replayed(e.auto, e.agent_colours, e.cube_colours,
                                               derived_seed(config.seed, 16, index), config.rules, auto.get(index, []))
            auto[index] = teachers[index].record
        return teachers.get(index)

    if resume is None:
        first = config.curriculum.experiments[0]
        runtime.configure(first.width, first.height, first.cube_colours)
        roster = first.agent_colours
        if first.auto is not None:  # ids in the first start's reading order, as its map in a file gives them
            roster = tuple(p.colour for p in teacher_of(0).start(0).agents)
        start = None
        if config.start is not None:
            start = config.start.for_roster(roster, runtime.batch)
        for i, colour in enumerate(roster):
            info = {"started_from": config.start.source} if start is not None else {}
            agent = runtime.add_agent(colour, config.learner, None if start is None else start[:, i], info)
            lineage[agent] = info
    else:
        state = resume.meta["resume"]
        _check_resumable(state["identity"], config.identity())
        position = _Position(state["experiment"], state["tries_done"], state["tick"])
        auto = {int(i): record for i, record in copy.deepcopy(resume.meta.get("auto", {})).items()}
        curve = Curve.from_state(state["curve"], runtime.batch)
        e = config.curriculum.experiments[position.experiment]
        runtime.configure(e.width, e.height, e.cube_colours, tick=position.tick)
        next_id = 0
        for i, agent_info in enumerate(state["agents"]):
            colour = int(resume.colours[i])
            while next_id < agent_info.get("id", next_id):  # an agent that left before the checkpoint
                next_id = runtime.skip_agent(colour) + 1
            learner = LearnerSpec.from_dict(agent_info["learner"]) if "learner" in agent_info else config.learner
            agent = runtime.add_agent(colour, learner, resume.theta[:, i], agent_info["lineage"])
            if agent != agent_info.get("id", agent):
                raise ValueError(f"resuming: agent {agent_info['id']} of the checkpoint came back as agent {agent}")
            lineage[agent], next_id = agent_info["lineage"], agent + 1

    def tables(complete: bool) -> PolicyTables:
        ids = sorted(runtime.agents)
        theta = np.stack([runtime.params(a) for a in ids], axis=1)
        colours = [runtime.agents[a] for a in ids]
        meta = {
            "learned_by": config.learner.name, "learner": config.learner.as_dict(),
            "seed": config.seed, "world_seeds": [int(s) for s in runtime.seeds],
            "batch": runtime.batch, "rules": config.rules.as_dict(), "experiments": experiments,
            "ticks": position.tick, "complete": complete,
            "agents": [{"id": a, "colour": runtime.agents[a], "lineage": lineage.get(a, {"attached_by": "hand"}),
                        "learner": runtime.learner_of(a).as_dict()} for a in ids],
            "provenance": provenance(),
        }
        if auto:
            meta["auto"] = copy.deepcopy({str(i): record for i, record in auto.items()})  # the records grow on
        if not complete:
            meta["resume"] = {
                "experiment": position.experiment, "tries_done": position.tries_done, "tick": position.tick,
                "curve": curve.state(), "identity": config.identity(),
                "agents": meta["agents"],
            }
        return PolicyTables(theta, colours, meta)

    def checkpoint() -> TrainResult:
        result = TrainResult(tables(complete=False), curve, experiments, complete=False, auto=auto)
        if on_checkpoint is not None:
            on_checkpoint(result.tables)
        if config.checkpoint is not None:
            try:
                params_file.save(config.checkpoint, result.tables)
            except OSError as error:
                if on_checkpoint_error is None:
                    raise
                on_checkpoint_error(error)
        return result

    last_checkpoint = position.tick
    first_index = position.experiment
    for index in range(first_index, len(config.curriculum.experiments)):
        experiment = config.curriculum.experiments[index]
        position.experiment = index
        if index != first_index:
            runtime.configure(experiment.width, experiment.height, experiment.cube_colours)
        if position.tries_done == 0:
            _grow(runtime, config.learner, experiment, lineage, position.tick)
        teacher, configured_for = teacher_of(index), None
        while position.tries_done < experiment.tries:
            start = experiment.start
            if teacher is not None:
                start = teacher.start(position.tick)
                if start is not configured_for:  # cube ids in the start's reading order, as a map experiment has them
                    runtime.configure(experiment.width, experiment.height, tuple(p.colour for p in start.cubes))
                    configured_for = start
            fusions = runtime.run_try(experiment.ticks, start)
            if teacher is not None:
                teacher.measured(fusions)
            curve.record(fusions)
            position.tries_done += 1
            position.tick += experiment.ticks
            if on_progress is not None:
                on_progress(position.tick, curve)
            if stop is not None and stop.is_set():
                raise Interrupted(checkpoint(), position.tick)
            if config.checkpoint is not None and position.tick - last_checkpoint >= config.checkpoint_every:
                checkpoint()
                last_checkpoint = position.tick
        position.tries_done = 0
    return TrainResult(tables(complete=True), curve, experiments, auto=auto)


def _experiment_starts(curriculum: Curriculum) -> list[dict]:
    starts, tick = [], 0
    for e in curriculum.experiments:
        starts.append({**e.as_dict(), "first_tick": tick})
        tick += e.total_ticks
    return starts


def _grow(runtime: Runtime, learner: LearnerSpec, experiment: Experiment, lineage: dict[int, dict],
          tick: int) -> None:
    """Add the agents the experiment has beyond the group: each copies a learned agent of
    its colour, round robin over those present before the growth."""
    present = runtime.agents
    by_colour: dict[int, list[int]] = {}
    for agent in sorted(present):
        by_colour.setdefault(present[agent], []).append(agent)
    sources = {c: list(ids) for c, ids in by_colour.items()}
    for colour in experiment.agent_colours:
        have = by_colour.setdefault(colour, [])
        wanted = sum(1 for c in experiment.agent_colours if c == colour)
        if len(have) >= wanted:
            continue
        source = sources[colour][len(have) % len(sources[colour])]
        info = {"cloned_from": source, "at_tick": tick, "experiment": experiment.name or "unnamed"}
        agent = runtime.add_agent(colour, learner, runtime.params(source), info)
        lineage[agent] = info
        have.append(agent)


def _check_resumable(saved: dict, current: dict) -> None:
    """A checkpoint continues only the run that wrote it."""
    differ = [k for k in sorted(set(saved) | set(current)) if saved.get(k) != current.get(k)]
    if differ:
        raise ValueError(f"the checkpoint was written by another run: its {', '.join(differ)} differ from "
                         "this command's; resume with the options of the run that wrote it")


def train(config: RunConfig, runtimes: RuntimeFactory = in_process, **options) -> TrainResult:
    """`run_curriculum` on a fresh runtime of `config.batch` worlds, closed afterwards."""
    runtime = runtimes(config.seed, config.batch, config.first_world, config.rules)
    try:
        return run_curriculum(config, runtime, **options)
    finally:
        runtime.close()


def train_in_process(config: RunConfig, **options) -> TrainResult:
    return train(config, in_process, **options)
