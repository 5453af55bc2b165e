"""igrl from Python: what the command line does, as functions of typed configs (docs/api.md).

    from orchestrator import api

    trained = api.train(api.TrainConfig(curriculum="paper", then_ticks=4000, batch=8, seed=1))
    api.save_params("p.npz", trained.tables)
    measured = api.evaluate(api.EvaluateConfig(params="p.npz", series=20))

`train` is `igrl train`, `run` is `igrl run` (a world service and one worker process per agent
over zenoh, supervised), `evaluate` is `igrl evaluate`; each config field is the option of the
same name with the same default, and a bad one raises `UsageError` naming that option."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

from agent_worker import params as params_file
from agent_worker.heuristic import heuristic_tables
from agent_worker.params import OutputPathError, PolicyTables
from protocol.seeds import world_seeds
from world_service.rules import Rules, alternating_colours

from .checks import FIXED_TABLES, UsageError, check_grid, check_memory, check_output
from .configs import EvaluateConfig, TrainConfig, ZenohConfig
from .evaluation import Measure, Population
from .evaluation import evaluate as measure_fixed
from .experiment_run import ExperimentConfig, merge_experiments, run_experiment
from .jobs import ParamsNotSaved, Reporter, Training, run, train
from .stats import Interval
from .supervision import Unrecoverable
from .sweep import Share

__all__ = ["TrainConfig", "ZenohConfig", "EvaluateConfig", "Training", "Evaluation", "Reporter", "PolicyTables",
           "Rules", "Interval", "UsageError", "Unrecoverable", "ParamsNotSaved", "train", "run", "evaluate",
           "load_params", "save_params", "ExperimentConfig", "run_experiment", "merge_experiments", "Share"]


@dataclass(frozen=True, eq=False)
class Evaluation:
    """A measure of fixed policies and what was measured."""

    config: EvaluateConfig
    measure: Measure
    policy: str
    """The params file, "random", "heuristic", or "tables" for tables given in memory."""
    learned_in: int = 0
    """Series that play a world the tables learned in (their metadata's world seeds): measured on
    the very worlds of the learning, not on new ones."""

    @property
    def efficiency(self) -> Interval:
        """Fusions per 1000 ticks: the mean over the series and its 95% interval."""
        return self.measure.efficiency

    @property
    def replicas(self) -> int:
        """Independent learned replicas the series drew on (the interval's sample size)."""
        return self.measure.replicas


def evaluate(config: EvaluateConfig, *, on_progress: Callable[[int], None] | None = None) -> Evaluation:
    """`igrl evaluate`: the policies of `config`, fixed, by the Table 2 protocol.
    `on_progress(ticks done)` is called every 100 ticks."""
    width, height = config.width, config.height
    check_grid(width, height, f"--width {width} --height {height}")
    try:
        population = Population(width, height, config.agents, config.cubes, config.series, config.seed, config.rules)
    except ValueError as error:
        raise UsageError(f"--agents {config.agents} --cubes {config.cubes}: {error}") from None
    check_memory(config.series, config.agents, width, height, 0 if config.baseline == "random" else FIXED_TABLES,
                 config.max_memory, "--series, --agents or the grid")
    if config.params is not None:
        tables = config.params if isinstance(config.params, PolicyTables) else load_params(config.params)
        tables.for_roster(alternating_colours(config.agents), 1)  # a file without the colours needed fails now
        policy = "tables" if isinstance(config.params, PolicyTables) else str(config.params)
    else:
        tables = heuristic_tables() if config.baseline == "heuristic" else None
        policy = config.baseline
    learned_in = 0
    if config.params is not None:
        learned = {int(s) for s in tables.meta.get("world_seeds", [])}
        learned_in = sum(int(s) in learned for s in world_seeds(config.seed, config.series))
    measure = measure_fixed(population, tables, config.ticks, on_progress=on_progress)
    return Evaluation(config, measure, policy, learned_in)


def load_params(path: str | os.PathLike) -> PolicyTables:
    """A params file, checked whole (`ParamsFileError` names the file and what is wrong)."""
    return params_file.load(path)


def save_params(path: str | os.PathLike, tables: PolicyTables) -> None:
    """Write tables atomically to a params file, making its folder if need be."""
    try:
        check_output(str(path), "save_params")
    except OutputPathError as error:
        raise UsageError(str(error)) from None
    params_file.save(path, tables)
