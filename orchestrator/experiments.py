"""The paper's experiments: Table 2, Figures 2 to 4, the alpha/beta search.  Each is a list
of independent units (`units`) over its `Settings` (seeds, and a `Scale`: the full setting,
or a quick one that runs in under a minute), each unit played into plain data by `play` and
the pieces joined by `assemble`; `orchestrator.sweep` plays the units (in one process, over
several, or one share of them) and `orchestrator.experiment_run` writes the folder and draws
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
from dataclasses import asdict, dataclass, replace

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
from .training import DEFAULT_LEARNER, DEFAULT_TRY_TICKS, Curve, RunConfig, TrainResult, train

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

def paper_curriculum(scale: Scale) -> Curriculum:
    """The reconstructed paper curriculum (tries scaled), then 8x8 learning."""
    scaled = _scaled(load_curriculum("paper"), scale)
    return scaled.then(scale.try_ticks, scale.then_ticks // scale.try_ticks) if scale.then_ticks else scaled


def auto_curriculum(scale: Scale, cubes: int) -> Curriculum:
    """The shipped automatic curriculum (`--curriculum auto`) for 2 agents and `cubes` cubes, its
    tries scaled as the paper curriculum's: as many ticks as the paper curriculum alone."""
    return _scaled(load_curriculum("auto", 2, cubes), scale)


def _scaled(curriculum: Curriculum, scale: Scale) -> Curriculum:
    return Curriculum(tuple(replace(e, tries=max(1, e.tries // scale.curriculum_scale))
                            for e in curriculum.experiments), curriculum.source)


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
                   batch: int, rules: Rules = Rules(), runtimes: RuntimeFactory = in_process,
                   phase: int = 3) -> TrainResult:
    """Learning in a group on 10x10 random placement, from scratch or from copies of `start`
    (`phase` names the run seed's phase: 3, or 6 for the groups grown from the automatic curriculum)."""
    curriculum = random_placement(10, 10, agents, cubes, scale.try_ticks, ticks // scale.try_ticks)
    config = RunConfig(curriculum, derived_seed(seed, phase, agents, cubes, start is not None), batch,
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


# ---------------------------------------------------------------- units of work
#
# Each experiment is a list of units, each a pure function of its key (its run seeds are derived
# from the key), so that units run in any order, in any process or on any machine, and give the
# same pieces; `assemble` joins the pieces, in the order of the seeds, into the experiment's
# result.  `orchestrator.sweep` runs the units (one after another, over processes, or one share
# of them) and joins them.

NAMES = ("table2", "fig2", "fig3", "fig4", "tune")
GRIDS = ("fixed-2a2c", "random", "heuristic", "learned-in-group")
AUTO_GRID = "auto"
"""Table 2's grid of the automatic curriculum (Settings.with_auto): pairs through `auto_curriculum`
with the cell's cubes, grown to the cell's group and learning in it as learned-in-group does."""


@dataclass(frozen=True)
class Settings:
    """What an experiment is: its name, its seeds, its budgets, and tune's grid."""

    name: str
    seeds: tuple[int, ...]
    scale: Scale
    alphas: tuple[float, ...] = ()
    betas: tuple[float, ...] = ()
    quick: bool = False
    """`scale` is the quick setting (a record for the results; the units do not read it)."""
    with_auto: bool = False
    """Also the automatic curriculum, as units of their own: table2's grid AUTO_GRID, fig2's curve "auto"."""

    @property
    def grids(self) -> tuple[str, ...]:
        return GRIDS + ((AUTO_GRID,) if self.with_auto else ())


@dataclass(frozen=True)
class Unit:
    """One independent piece of an experiment's work."""

    key: tuple
    """What it plays, as JSON scalars: (seed, agents, cubes) for a Table 2 cell..."""
    cost: float
    """Its agent-ticks of play, an estimate for progress and for sharing the work out."""
    label: str


Memo = dict
"""Learned 2a2c tables by (seed, curriculum_only), and by (seed, AUTO_GRID, cubes) the pairs of the automatic
curriculum, within one process: every unit of a seed needs them."""


def units(settings: Settings) -> list[Unit]:
    """The units of an experiment, in the order one process plays them."""
    s, name = settings.scale, settings.name
    pair = 2 * paper_curriculum(s).total_ticks * s.train_batch  # agent-ticks of one 2a2c learning
    measure_cost = s.series * s.series_ticks
    if name == "table2":
        cells = [Unit((seed, a, c), a * (4 * measure_cost + s.group_ticks(a) * s.group_batch),
                      f"seed {seed}: {a} agents, {c} cubes") for seed in settings.seeds for a, c in s.cells]
        auto_pair = 2 * auto_curriculum(s, 2).total_ticks * s.train_batch
        return cells + [Unit((seed, a, c, AUTO_GRID), auto_pair + a * (measure_cost + s.group_ticks(a) * s.group_batch),
                             f"seed {seed}: {a} agents, {c} cubes, {AUTO_GRID}")
                        for seed in settings.seeds for a, c in s.cells if settings.with_auto]
    if name == "fig2":
        return [Unit((seed, curve), pair, f"seed {seed}: {curve}") for seed in settings.seeds
                for curve in ("incremental", "raw") + (("auto",) if settings.with_auto else ())]
    if name in ("fig3", "fig4"):
        labels = ("scratch", "cloned") if name == "fig4" else ("scratch",)
        return [Unit((seed, a, c, label), a * s.curve_ticks * s.curve_batch, f"seed {seed}: {a}a{c}c {label}")
                for seed in settings.seeds for a, c in s.groups for label in labels]
    if name == "tune":
        return [Unit((alpha, beta, seed), pair + 2 * measure_cost, f"alpha {alpha:g}, beta {beta:g}, seed {seed}")
                for alpha in settings.alphas for beta in settings.betas for seed in settings.seeds]
    raise ValueError(f"no experiment {name!r}")


def play(settings: Settings, key: tuple, runtimes: RuntimeFactory = in_process, memo: Memo | None = None) -> dict:
    """The piece of one unit: plain data (JSON), the same wherever it is played."""
    s, memo = settings.scale, {} if memo is None else memo

    def learned(seed: int, curriculum_only: bool = False) -> PolicyTables:
        if (seed, curriculum_only) not in memo:
            memo[seed, curriculum_only] = learn_2a2c(seed, s, curriculum_only=curriculum_only,
                                                     runtimes=runtimes).tables
        return memo[seed, curriculum_only]

    if settings.name == "table2" and len(key) == 4:
        seed, agents, cubes, _ = key
        if (seed, AUTO_GRID, cubes) not in memo:
            config = RunConfig(auto_curriculum(s, cubes), derived_seed(seed, 5, cubes), s.train_batch,
                               window=s.window)
            memo[seed, AUTO_GRID, cubes] = train(config, runtimes).tables
        grown = learn_in_group(seed, s, agents, cubes, memo[seed, AUTO_GRID, cubes], s.group_ticks(agents),
                               s.group_batch, runtimes=runtimes, phase=6).tables
        return {AUTO_GRID: asdict(measure(seed, s, agents, cubes, grown, runtimes))}
    if settings.name == "table2":
        seed, agents, cubes = key
        grown = learn_in_group(seed, s, agents, cubes, learned(seed, curriculum_only=True), s.group_ticks(agents),
                               s.group_batch, runtimes=runtimes).tables
        fixed = {"fixed-2a2c": learned(seed), "random": None, "heuristic": heuristic_tables(),
                 "learned-in-group": grown}
        return {grid: asdict(measure(seed, s, agents, cubes, fixed[grid], runtimes)) for grid in GRIDS}
    if settings.name == "fig2":
        seed, curve = key
        return _curve_piece(train(_fig2_config(seed, s, curve), runtimes).curve)
    if settings.name in ("fig3", "fig4"):
        seed, agents, cubes, label = key
        start = learned(seed) if label == "cloned" else None
        return _curve_piece(learn_in_group(seed, s, agents, cubes, start, s.curve_ticks, s.curve_batch,
                                           runtimes=runtimes).curve)
    alpha, beta, seed = key
    spec = LearnerSpec("olpomdp", {"alpha": alpha, "beta": beta})
    return asdict(measure(seed, s, 2, 2, learn_2a2c(seed, s, spec, runtimes=runtimes).tables, runtimes))


def assemble(settings: Settings, pieces: dict[tuple, dict]) -> dict:
    """The experiment's result from the pieces of all its units."""
    s, seeds, name = settings.scale, settings.seeds, settings.name
    if name == "table2":
        def piece(seed: int, a: int, c: int, grid: str) -> Interval:
            return Interval(**pieces[(seed, a, c) + ((AUTO_GRID,) if grid == AUTO_GRID else ())][grid])

        cells = [{"grid": grid, "agents": a, "cubes": c,
                  **over_seeds([piece(seed, a, c, grid) for seed in seeds]),
                  "paper": PAPER_TABLE2[(a, c)], "seeds": list(seeds)} for grid in settings.grids for a, c in s.cells]
        auto = {"auto_2a_ticks": auto_curriculum(s, 2).total_ticks} if settings.with_auto else {}
        return {"experiment": "table2", "cells": cells,
                "budgets": {"2a2c_ticks": paper_curriculum(s).total_ticks,
                            "grown_from_ticks": paper_curriculum(replace(s, then_ticks=0)).total_ticks,
                            "group_agent_ticks": s.group_agent_ticks,
                            "group_ticks": {str(a): s.group_ticks(a) for a in sorted({a for a, _ in s.cells})},
                            "series": s.series, "series_ticks": s.series_ticks, **auto}}
    if name == "fig2":
        total = paper_curriculum(s).total_ticks
        curriculum_ticks = total - s.then_ticks
        points = (_curve_points([pieces[seed, "incremental"] for seed in seeds], "incremental", curriculum_ticks)
                  + _curve_points([pieces[seed, "raw"] for seed in seeds], "raw"))
        if settings.with_auto:
            points += _curve_points([pieces[seed, "auto"] for seed in seeds], "auto", auto_curriculum(s, 2).total_ticks)
        return {"experiment": "fig2", "points": points, "curriculum_ticks": curriculum_ticks, "ticks": total,
                "seeds": list(seeds)}
    if name in ("fig3", "fig4"):
        labels = ("scratch", "cloned") if name == "fig4" else ("scratch",)
        points = [p for a, c in s.groups for label in labels
                  for p in _curve_points([pieces[seed, a, c, label] for seed in seeds], f"{a}a{c}c {label}")]
        return {"experiment": name, "points": points, "ticks": s.curve_ticks, "seeds": list(seeds)}
    rows = [{"alpha": alpha, "beta": beta,
             **over_seeds([Interval(**pieces[alpha, beta, seed]) for seed in seeds]), "seeds": list(seeds)}
            for alpha in settings.alphas for beta in settings.betas]
    return {"experiment": "tune", "rows": rows, "ticks": paper_curriculum(s).total_ticks}


def run(settings: Settings, runtimes: RuntimeFactory = in_process) -> dict:
    """An experiment played in this process, one unit after another."""
    memo: Memo = {}
    return assemble(settings, {u.key: play(settings, u.key, runtimes, memo) for u in units(settings)})


def _fig2_config(seed: int, scale: Scale, curve: str) -> RunConfig:
    """fig2's runs of a seed: the curriculum then 8x8 learning, or 8x8 from scratch for as
    many ticks in all, in tries as long as the curriculum's last ones if they fit, or the
    automatic curriculum then the same 8x8 learning."""
    incremental = paper_curriculum(scale)
    if curve == "incremental":
        return RunConfig(incremental, derived_seed(seed, 4), scale.train_batch, window=scale.window)
    if curve == "auto":
        auto = auto_curriculum(scale, 2).then(scale.try_ticks, scale.then_ticks // scale.try_ticks)
        return RunConfig(auto, derived_seed(seed, 4), scale.train_batch, window=scale.window)
    total = incremental.total_ticks
    try_ticks = math.gcd(total, scale.try_ticks)
    return RunConfig(random_placement(8, 8, 2, 2, try_ticks, total // try_ticks), derived_seed(seed, 4),
                     scale.train_batch, window=scale.window)


def _curve_piece(curve: Curve) -> dict:
    return {"ticks": list(curve.ticks), "efficiency": [asdict(e) for e in curve.efficiency]}


def _curve_points(curves: list[dict], label: str, after: int = 0) -> list[dict]:
    """One point per window, over seeds: each curve is one seed's piece (means over its worlds)."""
    return [{"curve": label, "tick": tick, **over_seeds([Interval(**c["efficiency"][i]) for c in curves])}
            for i, tick in enumerate(curves[0]["ticks"]) if tick > after]
