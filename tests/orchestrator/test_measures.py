"""Measured numbers, exactly: scripted policies on small maps whose fusions can be counted
by hand, through the command line; replica seeds; and learning that beats random play."""

from __future__ import annotations

import numpy as np
import pytest

from agent_worker.params import PolicyTables, save
from agent_worker.registry import LearnerSpec
from orchestrator.curriculum import Curriculum, Experiment
from orchestrator.evaluation import Population, evaluate
from orchestrator.inprocess import InProcessRuntime
from orchestrator.training import RunConfig, train_in_process
from protocol.seeds import world_seeds
from tests.orchestrator.igrl_process import igrl_json, raw_table, towards_partner_tables
from world_service.maps import parse_map
from world_service.rules import E, N, S, W

# Both agents move toward each other.  From these rows, that is a fusion after 1, 2 and 3
# ticks: the cubes lie between them, each agent walks (no one is in its way) and pushes.
ONE_TICK = "......\n.YybB.\n......\n"
TWO_TICKS = "........\n.Y.yb.B.\n........\n"
THREE_TICKS = "........\nY..yb..B\n........\n"


def test_the_training_curve_counts_fusions_per_window_exactly(tmp_path):
    """Windows of 6 ticks: 6 one-tick tries (6 fusions), 3 two-tick tries (3), 2 three-tick
    tries (2): 1000, 500 and 333.33 fusions per 1000 ticks in both worlds, so the interval
    is a point."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("".join(f"[[experiment]]\nticks = {n}\ntries = {6 // n}\nmap = '''\n{m}'''\n"
                                  for n, m in ((1, ONE_TICK), (2, TWO_TICKS), (3, THREE_TICKS))))
    start = towards_partner_tables(tmp_path / "toward.npz")
    summary = igrl_json("train", "--curriculum", curriculum, "--learner", "frozen", "--start", start, "--window", 6,
                        "--batch", 2, "--out", tmp_path / "p.npz", "--quiet")
    third = 2 * 1000 / 6
    assert summary["curve"] == {"window": 6, "ticks": [6, 12, 18], "efficiency": [
        {"mean": 1000.0, "ci95": [1000.0, 1000.0], "n": 2},
        {"mean": 500.0, "ci95": [500.0, 500.0], "n": 2},
        {"mean": third, "ci95": [third, third], "n": 2}]}
    assert summary["final_efficiency"] == summary["curve"]["efficiency"][-1]
    assert [(e["first_tick"], e["tries"], e["ticks_per_try"]) for e in summary["experiments"]] == [
        (0, 6, 1), (6, 3, 2), (12, 2, 3)]
    one = igrl_json("train", "--curriculum", curriculum, "--learner", "frozen", "--start", start, "--window", 9,
                    "--batch", 1, "--out", tmp_path / "one.npz", "--quiet")
    # Windows straddle experiments: 6 + 1.5 tries of two ticks (7 fusions), then 1.5 + 2 tries.
    assert one["curve"]["efficiency"] == [{"mean": 7 * 1000 / 9, "ci95": None, "n": 1},
                                          {"mean": 4 * 1000 / 9, "ci95": None, "n": 1}]


def pushing_or_still(replicas: int) -> PolicyTables:
    """Tables over raw observations.  On a 4x3 grid full of agents with both cubes on its
    two inner cells, only the agents at (0, 1) and (3, 1) see both cubes due east or due
    west.  'Push' (even replicas): those push toward the cubes, every other agent away
    from them, off the grid, so nothing ever moves; 'still' (odd): every agent north."""
    def push(oa, cy, cb, ny, nb):
        away = np.where(np.isin(cy, (3, 4, 5)), N, S)  # cubes to the south: go north, else south
        return np.where((cy == 2) & (cb == 2), E, np.where((cy == 6) & (cb == 6), W, away))

    tables = [raw_table(push) if r % 2 == 0 else raw_table(lambda *parts: np.full(len(parts[0]), N))
              for r in range(replicas)]
    theta = np.stack([np.stack([t, t]) for t in tables])  # (replicas, yellow and blue, 1024, 4)
    return PolicyTables(theta, [0, 1], {"scripted": "push or still"})


def test_evaluate_groups_series_by_learned_replica_and_clips_at_zero(tmp_path):
    """With any two agents fusing, the 'push' replica fuses every tick (1000 per 1000 ticks)
    whatever the placement, 'still' never.  Four series on two replicas: series 0 and 2
    push, 1 and 3 are still; the interval is over the two replicas' means (1000 and 0):
    500 +- t(1) * 707.1 / sqrt(2) = 500 +- 12.7062047 * 500, clipped at 0."""
    save(tmp_path / "two.npz", pushing_or_still(2))
    out = igrl_json("evaluate", "--params", tmp_path / "two.npz", "--width", 4, "--height", 3, "--agents", 10,
                    "--cubes", 2, "--series", 4, "--ticks", 25, "--any-colour-fusion", "--seed", 9)
    assert (out["series"], out["replicas"]) == (4, 2)
    assert out["efficiency"] == {"mean": 500.0, "ci95": [0.0, pytest.approx(500.0 + 12.7062047 * 500.0)], "n": 2}
    # One replica per series: four independent samples 1000, 0, 1000, 0.
    save(tmp_path / "four.npz", pushing_or_still(4))
    out = igrl_json("evaluate", "--params", tmp_path / "four.npz", "--width", 4, "--height", 3, "--agents", 10,
                    "--cubes", 2, "--series", 4, "--ticks", 25, "--any-colour-fusion")
    half = 3.18244631 * np.std([1000, 0, 1000, 0], ddof=1) / 2
    assert out["replicas"] == 4 and out["efficiency"]["n"] == 4 and out["efficiency"]["mean"] == 500.0
    assert np.allclose(out["efficiency"]["ci95"], [0.0, 500.0 + half])
    # More replicas than series: each series its own replica, and no more replicas than series are told.
    out = igrl_json("evaluate", "--params", tmp_path / "four.npz", "--width", 4, "--height", 3, "--agents", 10,
                    "--cubes", 2, "--series", 2, "--ticks", 25, "--any-colour-fusion")
    assert (out["series"], out["replicas"], out["efficiency"]["n"]) == (2, 2, 2)


def test_replicas_play_different_world_seeds_and_one_can_be_rerun_alone(tmp_path):
    batch = igrl_json("train", "--ticks", 40, "--try-ticks", 20, "--size", 5, "--batch", 3, "--seed", 5,
                      "--out", tmp_path / "b.npz", "--quiet")
    seeds = batch["world_seeds"]
    assert seeds == [int(s) for s in world_seeds(5, 3)] and len(set(seeds)) == 3
    alone = igrl_json("train", "--ticks", 40, "--try-ticks", 20, "--size", 5, "--replica", 2, "--seed", 5,
                      "--out", tmp_path / "r.npz", "--quiet")
    assert alone["world_seeds"] == seeds[2:] and alone["first_world"] == 2 and alone["batch"] == 1
    other = igrl_json("train", "--ticks", 40, "--try-ticks", 20, "--size", 5, "--batch", 3, "--seed", 6,
                      "--out", tmp_path / "o.npz", "--quiet")
    assert not set(other["world_seeds"]) & set(seeds)


def fusions_per_try(tables, start, ticks=6, tries=20, seed=99):
    """Fusions per try of fixed policies (None: uniform random) from a map, over 8 worlds."""
    runtime = InProcessRuntime(world_seeds(seed, 8))
    runtime.configure(start.width, start.height, [c.colour for c in start.cubes])
    colours = [p.colour for p in start.agents]
    theta = None if tables is None else tables.for_roster(colours, 8)  # world r plays replica r mod 4
    for i, colour in enumerate(colours):
        spec = LearnerSpec("random") if tables is None else LearnerSpec("frozen")
        runtime.add_agent(colour, spec, None if theta is None else theta[:, i])
    return sum(runtime.run_try(ticks, start).sum() for _ in range(tries)) / (8 * tries)


def test_a_short_curriculum_learns_to_beat_random_play_by_far():
    """The paper's first two situations, 80 tries each on 4 worlds, then the pairs measured
    fixed from the second one (the yellow agent a step back): random pairs fuse about once
    in 150 tries, learned ones more than once a try."""
    one_step_back = parse_map(".......\nY.ybB..\n.......\n")
    experiments = (Experiment(6, 80, 6, 3, parse_map(ONE_TICK), "one push each", (0, 1), (0, 1)),
                   Experiment(6, 80, 7, 3, one_step_back, "yellow a step back", (0, 1), (0, 1)))
    learned = train_in_process(RunConfig(Curriculum(experiments), seed=21, batch=4, window=480))
    random = fusions_per_try(None, one_step_back)
    trained = fusions_per_try(learned.tables, one_step_back)
    assert random < 0.1 and trained > 0.8 and trained > 10 * random, (random, trained)


def test_an_experiments_n_counts_the_samples_of_its_interval():
    """docs/cli.md, experiment JSON: `n` is the seeds, or with one seed that seed's learned replicas."""
    from orchestrator.experiments import over_seeds
    from orchestrator.stats import Interval

    one = over_seeds([Interval(10.0, 8.0, 12.0, 32)])
    assert one["n"] == 32 and one["ci95"] == [8.0, 12.0]
    three = over_seeds([Interval(10.0, 8.0, 12.0, 32), Interval(11.0, 9.0, 13.0, 32), Interval(12.0, 9.0, 15.0, 32)])
    assert three["n"] == 3 and three["per_seed"] == [10.0, 11.0, 12.0]


def test_with_one_learned_replica_the_interval_is_over_the_series():
    from orchestrator.evaluation import Population, evaluate
    from world_service.rules import Rules

    population = Population(4, 3, 10, 2, series=3, seed=9, rules=Rules(fusion_needs_both_agent_colours=False))
    measured = evaluate(population, pushing_or_still(1), ticks=25)  # the 'push' replica: 1000 in every series
    assert measured.replicas == 1 and measured.efficiency.n == 3
    assert (measured.efficiency.mean, measured.efficiency.low, measured.efficiency.high) == (1000.0, 1000.0, 1000.0)


def test_a_series_is_one_try_from_one_random_placement():
    """Played in chunks of 100 ticks, a series is placed once: its fusions are those of one try
    of all its ticks."""
    from orchestrator.evaluation import Population, evaluate
    from world_service.rules import Rules, alternating_colours

    rules = Rules(fusion_needs_both_agent_colours=False)
    measured = evaluate(Population(5, 4, 6, 2, series=8, seed=4, rules=rules), None, ticks=250)
    runtime = InProcessRuntime(world_seeds(4, 8), rules=rules)
    runtime.configure(5, 4, alternating_colours(2))
    for colour in alternating_colours(6):
        runtime.add_agent(colour, LearnerSpec("random"))
    fusions = runtime.run_try(250, None).sum(axis=1)
    assert fusions.sum() > 0 and (measured.per_series * 250 / 1000).tolist() == fusions.tolist()


def test_a_population_without_cubes_is_measured_at_zero_fusions():
    """`igrl evaluate --cubes 0`: no cube, no fusion, and no refusal."""
    population = Population(6, 6, 2, 0, 4, 1)
    assert evaluate(population, None, 50).efficiency.mean == 0.0
    with pytest.raises(ValueError, match="no negative cube count"):
        Population(6, 6, 2, -1, 4, 1)
