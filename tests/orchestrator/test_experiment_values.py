"""The experiments on values (issue 17, point 3): the run seeds of their phases, the worlds and
series each Table 2 cell is measured over, and the Student t quantiles of their intervals,
checked against the documented rules and against references computed here, not only
against another runtime that shares the same code.

The quick experiments run in this process (`orchestrator.cli.main`) with a runtime factory
that records every runtime made: its run seed, world seeds, roster, cubes and ticks played."""

from __future__ import annotations

import contextlib
import io
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pytest

from orchestrator import experiments as ex
from orchestrator import stats, sweep
from orchestrator.cli import main
from orchestrator.runtime import in_process

MASK = 2**64 - 1
GOLDEN, M1, M2 = 0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB
WORLD, DERIVED = 0, 7  # protocol.draws.Stream: the world seeds of a run, the run seeds of an experiment's phases


def mix(x: int) -> int:
    """SplitMix64's finaliser, as protocol/draws.py's docstring writes it (for another language)."""
    x ^= x >> 30
    x = (x * M1) & MASK
    x ^= x >> 27
    x = (x * M2) & MASK
    return x ^ (x >> 31)


def key(seed: int, *counters: int) -> int:
    """key(s, c1, c2, ...) = mix(...mix(mix(s + GOLDEN) + c1 * GOLDEN + GOLDEN)...), mod 2**64."""
    h = mix((seed + GOLDEN) & MASK)
    for c in counters:
        h = mix((h + c * GOLDEN + GOLDEN) & MASK)
    return h


# ---------------------------------------------------------------- recording the runtimes


@dataclass
class Played:
    """One runtime an experiment made, and what it played."""

    seed: int
    batch: int
    first_world: int
    world_seeds: list[int]
    learners: list[str] = field(default_factory=list)
    colours: list[int] = field(default_factory=list)
    grids: list[tuple[int, int, int]] = field(default_factory=list)
    """(width, height, cubes) of every configure."""
    ticks: int = 0

    @property
    def measures(self) -> bool:
        """Fixed policies (Table 2's protocol, orchestrator.evaluation): nothing learns."""
        return bool(self.learners) and set(self.learners) <= {"frozen", "random"}


class Recorded:
    """A runtime that notes what is asked of it; otherwise the runtime."""

    def __init__(self, inner, played: Played) -> None:
        self.inner, self.played = inner, played

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def configure(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        self.played.grids.append((width, height, len(cube_colours)))
        self.inner.configure(width, height, cube_colours, tick)

    def add_agent(self, colour: int, learner, params=None, lineage=None) -> int:
        self.played.learners.append(learner.name)
        self.played.colours.append(colour)
        return self.inner.add_agent(colour, learner, params, lineage)

    def run_try(self, ticks: int, start, place: bool = True):
        fusions = self.inner.run_try(ticks, start, place)
        self.played.ticks += fusions.shape[1]
        return fusions


class Recording:
    """A RuntimeFactory (orchestrator.runtime): in-process runtimes, each one recorded."""

    def __init__(self) -> None:
        self.played: list[Played] = []

    def __call__(self, seed: int, batch: int, first_world: int, rules):
        runtime = in_process(seed, batch, first_world, rules)
        self.played.append(Played(seed, batch, first_world, [int(s) for s in runtime.seeds]))
        return Recorded(runtime, self.played[-1])


def run_quick(name: str, seeds: str, out: Path, monkeypatch: pytest.MonkeyPatch, *more: str
              ) -> tuple[dict, list[Played]]:
    """`igrl experiment NAME --quick --seeds SEEDS --json --jobs 1 MORE`, in this process, and every runtime it made."""
    recording = Recording()
    monkeypatch.setattr(sweep, "in_process", recording)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        status = main(["experiment", name, "--quick", "--seeds", seeds, "--json", "--quiet", "--jobs", "1",
                       "--out", str(out), *more])
    assert status == 0
    result = json.loads(printed.getvalue())
    assert json.loads((out / "results.json").read_text())["cells" if name == "table2" else "points"] == \
        result["cells" if name == "table2" else "points"]
    return result, recording.played


@pytest.fixture(scope="module")
def table2_two_seeds(tmp_path_factory) -> tuple[dict, list[Played]]:
    with pytest.MonkeyPatch.context() as monkeypatch:
        return run_quick("table2", "1,2", tmp_path_factory.mktemp("table2"), monkeypatch)


# ---------------------------------------------------------------- seeds


def test_every_phase_of_table2_plays_run_seeds_derived_from_the_experiments_seed_and_its_name(table2_two_seeds):
    """docs/results.md ("each seed is a whole independent replication ... derives every phase's
    run seed from the experiment's seed and the phase's name"), orchestrator/experiments.py:
    per seed S, the 2a2c learning and the curriculum alone play key(S, DERIVED, 1) (the same
    run seed, docs/results.md), each group's learning key(S, DERIVED, 3, agents, cubes, 1),
    each cell's four measures key(S, DERIVED, 2, agents, cubes); world b of a run seed R plays
    key(R, WORLD, b) (protocol/seeds.py).  Computed here from the documented hash."""
    result, played = table2_two_seeds
    scale, cells = ex.QUICK, ex.QUICK.cells
    expected = []
    for s in (1, 2):
        expected += [(key(s, DERIVED, 1), scale.train_batch, "learns")] * 2
        for agents, cubes in cells:
            expected.append((key(s, DERIVED, 3, agents, cubes, 1), scale.group_batch, "learns"))
            expected += [(key(s, DERIVED, 2, agents, cubes), scale.series, "measures")] * 4
    got = [(p.seed, p.batch, "measures" if p.measures else "learns") for p in played]
    assert sorted(got) == sorted(expected)
    for p in played:
        assert p.first_world == 0 and p.world_seeds == [key(p.seed, WORLD, b) for b in range(p.batch)]
    # distinct: every phase but the documented pair (2a2c, the curriculum alone) has a run seed of its own
    phases = {(p.seed, p.measures) for p in played}
    assert len({seed for seed, _ in phases}) == len(phases) == 2 * (1 + 2 * len(cells))
    assert all(p.seed not in (1, 2) for p in played)  # never the experiment's seed itself


def test_the_automatic_grid_learns_each_number_of_cubes_on_a_run_seed_of_its_own(tmp_path, monkeypatch):
    """--with-auto: the pairs of the automatic curriculum for c cubes learn on key(S, DERIVED, 5, c),
    a run seed for each number of cubes; no two learning phases share one but the documented pair."""
    _, played = run_quick("table2", "1", tmp_path / "t", monkeypatch, "--with-auto")
    cubes = sorted({c for _, c in ex.QUICK.cells})
    pairs = {key(1, DERIVED, 5, c) for c in cubes}
    assert sorted(p.seed for p in played if p.seed in pairs) == sorted(pairs)
    learning = [p.seed for p in played if not p.measures]
    assert len(set(learning)) == len(learning) - 1  # the 2a2c learning and the curriculum alone: key(S, DERIVED, 1)


def test_table2_measures_on_worlds_of_their_own(table2_two_seeds):
    """docs/results.md, Table 2: "Each seed measures its own worlds for every cell": the
    measuring worlds' seeds are distinct from every learning world's, and from those of the
    other cells and seeds (the four grids of one cell share theirs)."""
    _, played = table2_two_seeds
    learning = {w for p in played if not p.measures for w in p.world_seeds}
    measuring: dict[int, list[int]] = {}
    for p in played:
        if p.measures:
            measuring.setdefault(p.seed, p.world_seeds)
            assert p.world_seeds == measuring[p.seed]
    every = [w for worlds in measuring.values() for w in worlds]
    assert len(every) == len(set(every)) == 2 * len(ex.QUICK.cells) * ex.QUICK.series
    assert not set(every) & learning


def test_each_table2_cell_is_measured_over_the_stated_series_and_worlds(table2_two_seeds):
    """docs/results.md: a Table 2 cell is 10x10, `series` series of `series_ticks` ticks
    (results.json `budgets`), each from a new random placement, with the cell's agents (half
    of each colour) and cubes: one world per series, in each of the four grids, for each seed;
    `n` is the seeds and `per_seed` one mean per seed (docs/cli.md)."""
    result, played = table2_two_seeds
    budgets = result["budgets"]
    assert (budgets["series"], budgets["series_ticks"]) == (ex.QUICK.series, ex.QUICK.series_ticks)
    # the groups grow from the curriculum alone; fixed-2a2c's pairs learned 8x8 after it too
    assert 0 < budgets["grown_from_ticks"] == budgets["2a2c_ticks"] - ex.QUICK.then_ticks
    for cell in result["cells"]:
        agents, cubes = cell["agents"], cell["cubes"]
        measures = [p for p in played if p.measures and p.grids == [(10, 10, cubes)] and len(p.colours) == agents]
        assert len(measures) == 4 * 2  # the four grids, two seeds
        for p in measures:
            assert p.batch == budgets["series"] and p.ticks == budgets["series_ticks"]
            assert sorted(p.colours) == sorted([0, 1] * (agents // 2))
        random = [p for p in measures if p.learners == ["random"] * agents]
        assert len(random) == 2  # one random grid per seed, the rest fixed tables
        assert cell["n"] == 2 and len(cell["per_seed"]) == 2 and cell["seeds"] == [1, 2]
        assert cell["mean"] == pytest.approx(np.mean(cell["per_seed"]), abs=1e-12)


def test_with_one_seed_n_is_the_replicas_and_each_seed_is_its_own_replication(table2_two_seeds, tmp_path,
                                                                             monkeypatch):
    """docs/cli.md (`n`: with one seed, learned replicas) and docs/results.md (each seed a whole
    independent replication): seed 2 alone gives the per-seed means of seeds 1,2 for seed 2;
    its n is the 2a2c pairs (fixed-2a2c), the group's worlds (learned-in-group), the series
    (random; heuristic, one table per colour: one replica)."""
    two, _ = table2_two_seeds
    one, _ = run_quick("table2", "2", tmp_path / "one", monkeypatch)
    n = {"fixed-2a2c": ex.QUICK.train_batch, "learned-in-group": ex.QUICK.group_batch,
         "random": ex.QUICK.series, "heuristic": ex.QUICK.series}
    together = {(c["grid"], c["agents"], c["cubes"]): c for c in two["cells"]}
    for cell in one["cells"]:
        assert cell["n"] == n[cell["grid"]], cell
        assert cell["per_seed"] == [together[cell["grid"], cell["agents"], cell["cubes"]]["per_seed"][1]]


def test_every_phase_of_fig4_plays_a_run_seed_of_its_own(tmp_path, monkeypatch):
    """orchestrator/experiments.py: the 2a2c learning key(S, DERIVED, 1), each group from
    scratch key(S, DERIVED, 3, agents, cubes, 0) and cloned key(S, DERIVED, 3, agents, cubes, 1):
    distinct run seeds, so no two share a world."""
    _, played = run_quick("fig4", "3", tmp_path / "fig4", monkeypatch)
    expected = [(key(3, DERIVED, 1), ex.QUICK.train_batch)]
    for agents, cubes in ex.QUICK.groups:
        expected += [(key(3, DERIVED, 3, agents, cubes, cloned), ex.QUICK.curve_batch) for cloned in (0, 1)]
    assert sorted((p.seed, p.batch) for p in played) == sorted(expected)
    worlds = [w for p in played for w in p.world_seeds]
    assert len(worlds) == len(set(worlds))
    # the cloned groups start from the whole 2a2c learning, the curriculum and 8x8 after it (docs/results.md)
    (pairs,) = [p for p in played if p.seed == key(3, DERIVED, 1)]
    assert pairs.ticks == ex.paper_curriculum(ex.QUICK).total_ticks > ex.paper_curriculum(
        replace(ex.QUICK, then_ticks=0)).total_ticks


# ---------------------------------------------------------------- intervals

T975 = {  # Student's t, 0.975 quantile (two-sided 95%), by degrees of freedom; standard tables
    1: 12.7062047, 2: 4.30265273, 3: 3.18244631, 4: 2.77644511, 5: 2.57058184, 6: 2.44691185,
    7: 2.36462425, 8: 2.30600414, 9: 2.26215716, 10: 2.22813885, 11: 2.20098516, 12: 2.17881283,
    13: 2.16036866, 14: 2.14478669, 15: 2.13144955, 16: 2.11990530, 17: 2.10981558, 18: 2.10092204,
    19: 2.09302405, 20: 2.08596345, 21: 2.07961384, 22: 2.07387307, 23: 2.06865761, 24: 2.06389856,
    25: 2.05953855, 26: 2.05552944, 27: 2.05183052, 28: 2.04840714, 29: 2.04522964, 30: 2.04227246,
    31: 2.03951345, 40: 2.02107539, 60: 2.00029782, 99: 1.98421695, 120: 1.97993041,
    1001: 1.96233671, 2000: 1.96115083, 100000: 1.95998771,  # past 1000: the expansion in 1/df
}


def t_cdf(t: float, df: int) -> float:
    """P(T < t) for t > 0, by Gauss-Legendre quadrature of the t density over [0, t] (400 nodes:
    the density is analytic near the real axis, so this is exact to rounding)."""
    x, w = np.polynomial.legendre.leggauss(400)
    xs, ws = 0.5 * t * (x + 1.0), 0.5 * t * w
    c = math.exp(math.lgamma((df + 1) / 2) - math.lgamma(df / 2)) / math.sqrt(df * math.pi)
    return 0.5 + float(np.sum(ws * c * (1.0 + xs * xs / df) ** (-(df + 1) / 2)))


def used_degrees_of_freedom() -> set[int]:
    """The degrees of freedom the experiments' intervals use in the full setting (a sample of n
    values has n - 1): 10 seeds; with one seed, 32 pairs, 100 series, 8 and 16 group worlds;
    training curves over 32 worlds."""
    full = ex.FULL
    return {10 - 1, full.train_batch - 1, full.series - 1, full.group_batch - 1, full.curve_batch - 1}


def test_the_reference_quantiles_are_the_0975_quantiles():
    """The table above, checked by an independent computation: the t distribution's CDF at each
    value is 0.975 (to 2e-9, which the 9 digits allow at every df)."""
    for df, t in T975.items():
        assert abs(t_cdf(t, df) - 0.975) < 2e-9, df
    assert used_degrees_of_freedom() <= set(T975)


@pytest.mark.parametrize("df", sorted(T975))
def test_t_quantiles_of_the_intervals_equal_the_reference(df):
    """docs/cli.md, "Intervals": a mean's 95% Student-t interval, mean +- t(0.975, n - 1) s / sqrt(n)
    (orchestrator/stats.py) with the quantile to 1e-6, at every df the experiments use and more."""
    assert stats.t_quantile(df) == pytest.approx(T975[df], abs=1e-6)


def test_an_interval_is_the_student_t_interval(table2_two_seeds):
    """The intervals in results.json, recomputed from their per-seed means with the reference
    quantile (df 1: two seeds), low clipped at 0 (docs/cli.md, "Intervals")."""
    result, _ = table2_two_seeds
    for cell in result["cells"]:
        x = np.asarray(cell["per_seed"])
        half = T975[len(x) - 1] * x.std(ddof=1) / math.sqrt(len(x))
        assert cell["ci95"] == pytest.approx([max(0.0, x.mean() - half), x.mean() + half], rel=1e-7, abs=1e-9)
    for n, df in ((32, 31), (100, 99), (8, 7), (16, 15), (10, 9)):
        x = np.random.default_rng(n).normal(50, 5, size=n)
        interval = stats.mean_interval(x)
        half = T975[df] * x.std(ddof=1) / math.sqrt(n)
        assert (interval.low, interval.high, interval.n) == (pytest.approx(x.mean() - half, rel=1e-9),
                                                             pytest.approx(x.mean() + half, rel=1e-9), n)


def test_a_groups_learning_budget_is_shared_out_by_agent_as_documented():
    """docs/results.md: 1,600,000 agent-ticks per world: 800,000 ticks for 2 agents, 400,000 for 4,
    200,000 for 8, 100,000 for 16 and 80,000 for 20; whole tries, at least one."""
    assert [ex.FULL.group_ticks(a) for a in ex.AGENTS] == [800_000, 400_000, 200_000, 100_000, 80_000]
    assert ex.QUICK.group_ticks(8) == 2000 and ex.QUICK.group_ticks(20) == 1000  # 16,000 / 20 = 800: one try of 1000
