"""The paper's experiments: Table 2, Figures 2 to 4, the alpha/beta search.  Each is a
function of seeds and a `Scale` (the full setting, or a quick one that runs in under a
minute) returning plain data; `orchestrator.commands.experiment` writes it out and draws
the figures.  Every learning run and every measure is played on a runtime made by
`runtimes` (`orchestrator.runtime`): in-process by default, or over world and worker
processes (`orchestrator.zenoh_runtime.OverZenoh`), with the same numbers.

Every phase of an experiment plays its own worlds: run seeds are derived from the
experiment's seed and the phase's name (`protocol.seeds.derived_seed`), so the 2a2c learning,
the measure of each cell and the learning in each group share no world.  With several
seeds, a point's interval is taken over the seeds (each seed a whole independent replication,
learning included); with one, over that seed's independent learned replicas.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from agent_worker.heuristic import heuristic_tables
from agent_worker.params import PolicyTables
from agent_worker.registry import LearnerSpec
from protocol.seeds import derived_seed
from world_service.rules import Rules

from .curriculum import Curriculum, load_curriculum, random_placement
from .evaluation import Population, evaluate
from .runtime import RuntimeFactory, in_process
from .stats import Interval, mean_interval
from .training import DEFAULT_LEARNER, DEFAULT_TRY_TICKS, RunConfig, TrainResult, train

AGENTS = (2, 4, 8, 16, 20)
CUBES = (2, 4, 6, 8, 10)
PAPER_TABLE2 = {  # (agents, cubes) -> fusions per 1000 ticks, the paper's Table 2
    (a, c): v for c, row in zip(CUBES, (
        (40.4, 30.0, 20.0, 12.7, 11.0),
        (7.6, 17.1, 17.5, 13.9, 12.9),
        (3.4, 11.2, 14.7, 15.7, 16.5),
        (1.9, 8.6, 13.5, 15.9, 18.0),
        (1.6, 6.7, 11.0, 17.7, 20.6),
    )) for a, v in zip(AGENTS, row)
}
GROUPS = ((2, 2), (4, 4), (8, 4), (8, 8), (16, 8), (20, 10))  # Figures 3 and 4


@dataclass(frozen=True)
class Scale:
    """The budgets of a setting."""

    curriculum_scale: int
    """The paper curriculum's tries divided by this (1: the paper's 60,000 ticks)."""
    then_ticks: int
    """2a2c learning in the 8x8 world after the curriculum."""
    train_batch: int
    """Independent 2a2c pairs learned per seed."""
    series: int
    series_ticks: int
    group_agent_ticks: int
    """Learning in each group on 10x10 before it is measured fixed (Table 2's third grid), in
    agent-ticks per world: a group of a agents learns group_agent_ticks / a ticks (whole tries),
    so that sparse groups, whose rewards are rare, learn longer than crowded ones."""
    curve_ticks: int
    """Learning in each group on 10x10 for its curve (Figures 3 and 4)."""
    group_batch: int
    """Worlds learning side by side in each group of Table 2's third grid."""
    curve_batch: int
    """Worlds learning side by side in each group of Figures 3 and 4."""
    cells: tuple[tuple[int, int], ...]
    groups: tuple[tuple[int, int], ...]
    window: int
    """Ticks per point of a learning curve."""
    try_ticks: int = DEFAULT_TRY_TICKS
    """Ticks per try of random placement (after the curriculum, in groups, from scratch)."""

    def group_ticks(self, agents: int) -> int:
        """Ticks of learning in a group of `agents` for Table 2's third grid (whole tries)."""
        return max(1, self.group_agent_ticks // agents // self.try_ticks) * self.try_ticks


FULL = Scale(1, 140_000, 32, 100, 1000, 1_600_000, 100_000, 8, 16,
             tuple((a, c) for c in CUBES for a in AGENTS), GROUPS, 1000)
QUICK = Scale(10, 4_000, 8, 20, 500, 16_000, 2_000, 4, 4, ((2, 2), (8, 4), (20, 10)), ((4, 4), (8, 4)), 500)

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


def paper_curriculum(scale: Scale) -> Curriculum:
    """The reconstructed paper curriculum (tries scaled), then 8x8 learning."""
    paper = load_curriculum("paper")
    scaled = Curriculum(tuple(replace(e, tries=max(1, e.tries // scale.curriculum_scale))
                              for e in paper.experiments), paper.source)
    return scaled.then(scale.try_ticks, scale.then_ticks // scale.try_ticks) if scale.then_ticks else scaled


def learn_2a2c(seed: int, scale: Scale, learner: LearnerSpec = DEFAULT_LEARNER,
               rules: Rules = Rules(), curriculum_only: bool = False,
               runtimes: RuntimeFactory = in_process) -> TrainResult:
    """The 2a2c policies of one seed: `train_batch` pairs through the curriculum and then
    `then_ticks` on 8x8 (with `curriculum_only`, the curriculum alone, same run seed)."""
    curriculum = paper_curriculum(replace(scale, then_ticks=0) if curriculum_only else scale)
    config = RunConfig(curriculum, derived_seed(seed, 1), scale.train_batch, learner=learner, rules=rules,
                       window=scale.window)
    return train(config, runtimes)


def learn_in_group(seed: int, scale: Scale, agents: int, cubes: int, start: PolicyTables | None, ticks: int,
                   batch: int, rules: Rules = Rules(), runtimes: RuntimeFactory = in_process) -> TrainResult:
    """Learning in a group on 10x10 random placement, from scratch or from copies of `start`."""
    curriculum = random_placement(10, 10, agents, cubes, scale.try_ticks, ticks // scale.try_ticks)
    config = RunConfig(curriculum, derived_seed(seed, 3, agents, cubes, start is not None), batch,
                       rules=rules, window=scale.window, start=start)
    return train(config, runtimes)


def measure(seed: int, scale: Scale, agents: int, cubes: int, tables: PolicyTables | None,
            runtimes: RuntimeFactory = in_process) -> Interval:
    """Fusions per 1000 ticks of fixed tables (None: random policies) in a Table 2 cell
    (interval over the tables' replicas, or over the series with one)."""
    population = Population(10, 10, agents, cubes, scale.series, derived_seed(seed, 2, agents, cubes))
    return evaluate(population, tables, scale.series_ticks, runtimes=runtimes).efficiency


def over_seeds(values: list[Interval]) -> dict:
    """Mean and interval over seeds; with one seed, that seed's own interval (over replicas),
    `n` the samples of the interval either way."""
    interval = values[0] if len(values) == 1 else mean_interval([v.mean for v in values])
    ci = None if interval.low is None else [interval.low, interval.high]
    return {"mean": float(np.mean([v.mean for v in values])), "ci95": ci, "n": interval.n,
            "per_seed": [v.mean for v in values]}


# ---------------------------------------------------------------- Table 2


def table2(seeds: list[int], scale: Scale, progress: Progress = _quiet, runtimes: RuntimeFactory = in_process) -> dict:
    """Four grids over the Table 2 cells: the 2a2c policies fixed, random policies, a
    hand-written policy of the same perception (the ceiling), and policies learned further in
    each group then fixed.  The groups grow by cloning from the 2a2c pairs as the curriculum
    leaves them: the later 8x8 learning makes them better at 2a2c but worse with more cubes,
    where the sparse groups, whose fusions are rare, could not make up for it (docs/results.md)."""
    grids = {"fixed-2a2c": {}, "random": {}, "heuristic": {}, "learned-in-group": {}}
    heuristic = heuristic_tables()
    for seed in seeds:
        progress(f"seed {seed}: learning 2a2c policies ({paper_curriculum(scale).total_ticks} ticks)")
        learned = learn_2a2c(seed, scale, runtimes=runtimes).tables
        progress(f"seed {seed}: the same pairs, the curriculum alone")
        curriculum_learned = learn_2a2c(seed, scale, curriculum_only=True, runtimes=runtimes).tables
        for agents, cubes in scale.cells:
            progress(f"seed {seed}: {agents} agents, {cubes} cubes")
            cell = (agents, cubes)
            for grid, tables in (("fixed-2a2c", learned), ("random", None), ("heuristic", heuristic)):
                grids[grid].setdefault(cell, []).append(measure(seed, scale, agents, cubes, tables, runtimes))
            grown = learn_in_group(seed, scale, agents, cubes, curriculum_learned, scale.group_ticks(agents),
                                   scale.group_batch, runtimes=runtimes).tables
            grids["learned-in-group"].setdefault(cell, []).append(measure(seed, scale, agents, cubes, grown,
                                                                          runtimes))
    cells = []
    for grid, values in grids.items():
        for (agents, cubes), per_seed in values.items():
            cells.append({"grid": grid, "agents": agents, "cubes": cubes, **over_seeds(per_seed),
                          "paper": PAPER_TABLE2[(agents, cubes)], "seeds": list(seeds)})
    return {"experiment": "table2", "cells": cells,
            "budgets": {"2a2c_ticks": paper_curriculum(scale).total_ticks,
                        "grown_from_ticks": paper_curriculum(replace(scale, then_ticks=0)).total_ticks,
                        "group_agent_ticks": scale.group_agent_ticks,
                        "group_ticks": {str(a): scale.group_ticks(a) for a in sorted({a for a, _ in scale.cells})},
                        "series": scale.series, "series_ticks": scale.series_ticks}}


# ---------------------------------------------------------------- curves


def _curve_points(curves: list, label: str, after: int = 0) -> list[dict]:
    """One point per window, over seeds: each curve is one seed's Curve (mean over its worlds)."""
    return [{"curve": label, "tick": tick, **over_seeds([c.efficiency[i] for c in curves])}
            for i, tick in enumerate(curves[0].ticks) if tick > after]


def fig2(seeds: list[int], scale: Scale, progress: Progress = _quiet, runtimes: RuntimeFactory = in_process) -> dict:
    """2 agents, 2 cubes, 8x8: the curriculum then learning on 8x8, against learning on 8x8
    from scratch for as many ticks in all."""
    incremental = paper_curriculum(scale)
    curriculum_ticks = incremental.total_ticks - scale.then_ticks
    total = incremental.total_ticks
    curves = {"incremental": [], "raw": []}
    for seed in seeds:
        progress(f"seed {seed}: curriculum then 8x8 ({total} ticks)")
        config = RunConfig(incremental, derived_seed(seed, 4), scale.train_batch, window=scale.window)
        curves["incremental"].append(train(config, runtimes).curve)
        progress(f"seed {seed}: 8x8 from scratch ({total} ticks)")
        try_ticks = math.gcd(total, scale.try_ticks)  # tries as long as the curriculum's last ones, if they fit
        raw = RunConfig(random_placement(8, 8, 2, 2, try_ticks, total // try_ticks), derived_seed(seed, 4),
                        scale.train_batch,
                        window=scale.window)
        curves["raw"].append(train(raw, runtimes).curve)
    points = (_curve_points(curves["incremental"], "incremental", after=curriculum_ticks)
              + _curve_points(curves["raw"], "raw"))
    return {"experiment": "fig2", "points": points, "curriculum_ticks": curriculum_ticks, "ticks": total,
            "seeds": list(seeds)}


def groups(seeds: list[int], scale: Scale, cloned: bool, scratch: bool, progress: Progress = _quiet,
           runtimes: RuntimeFactory = in_process) -> dict:
    """Efficiency while learning in larger groups on 10x10: from scratch and/or from copies
    of the 2a2c policies (the paper's Figures 3 and 4)."""
    curves: dict[str, list] = {}
    for seed in seeds:
        learned = None
        if cloned:
            progress(f"seed {seed}: learning 2a2c policies")
            learned = learn_2a2c(seed, scale, runtimes=runtimes).tables
        for agents, cubes in scale.groups:
            for start, label in ((None, "scratch"), (learned, "cloned")):
                if (label == "scratch" and not scratch) or (label == "cloned" and not cloned):
                    continue
                progress(f"seed {seed}: {agents}a{cubes}c from {label} ({scale.curve_ticks} ticks)")
                curve = learn_in_group(seed, scale, agents, cubes, start, scale.curve_ticks, scale.curve_batch,
                                       runtimes=runtimes).curve
                curves.setdefault(f"{agents}a{cubes}c {label}", []).append(curve)
    points = [p for label, cs in curves.items() for p in _curve_points(cs, label)]
    return {"experiment": "groups", "points": points, "ticks": scale.curve_ticks, "seeds": list(seeds)}


# ---------------------------------------------------------------- tuning


def tune(seeds: list[int], scale: Scale, alphas: list[float], betas: list[float],
         progress: Progress = _quiet, runtimes: RuntimeFactory = in_process) -> dict:
    """OLPOMDP's alpha and beta: 2a2c learned through the curriculum, measured fixed in the
    Table 2 setting (10x10, 2 agents, 2 cubes)."""
    rows = []
    for alpha in alphas:
        for beta in betas:
            spec = LearnerSpec("olpomdp", {"alpha": alpha, "beta": beta})
            per_seed = []
            for seed in seeds:
                progress(f"alpha {alpha:g}, beta {beta:g}, seed {seed}")
                learned = learn_2a2c(seed, scale, spec, runtimes=runtimes).tables
                per_seed.append(measure(seed, scale, 2, 2, learned, runtimes))
            rows.append({"alpha": alpha, "beta": beta, **over_seeds(per_seed), "seeds": list(seeds)})
    return {"experiment": "tune", "rows": rows, "ticks": paper_curriculum(scale).total_ticks}
