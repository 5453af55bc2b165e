"""The automatic curriculum (orchestrator/auto_curriculum.py) as a kind of experiment: read and
written in the curriculum format, its starts a function of the run seed and of the success
measured, its recorded choices replaying as a plain curriculum, resumed where it stopped, grown
by cloning after it, and learning: a quick 2a2c run beats raw learning for the same ticks."""

from __future__ import annotations

import threading
import tomllib

import numpy as np
import pytest

from orchestrator import api
from orchestrator.auto_curriculum import AutoSettings, Teacher
from orchestrator.curriculum import (
    CurriculumError,
    chosen,
    load_curriculum,
    parse_curriculum,
    random_placement,
    to_toml,
)
from orchestrator.evaluation import Population, evaluate
from orchestrator.jobs import auto_paths
from orchestrator.runtime import in_process
from orchestrator.training import Interrupted, RunConfig, run_curriculum, train
from world_service.maps import parse_map, render_map


def auto(tries: int, agents: int = 2, cubes: int = 2, then: int = 0, grown: int = 0, **settings) -> dict:
    experiments = [{"ticks": 20, "tries": tries, "auto": {"width": 8, "height": 8, **settings},
                    "agents": agents, "cubes": cubes}]
    if then:
        experiments.append({"ticks": 100, "tries": then, "random": {"width": 8, "height": 8},
                            **({"agents": grown} if grown else {})})
    return {"version": 1, "experiment": experiments}


def test_the_shipped_auto_curriculum_reads_and_writes_back():
    curriculum = load_curriculum("auto", 4, 4)
    first = curriculum.experiments[0]
    assert first.auto is not None and (first.width, first.height, first.ticks) == (8, 8, 20)
    assert len(first.agent_colours) == 4 and len(first.cube_colours) == 4
    assert curriculum.total_ticks == 60_000  # the paper curriculum's budget
    again = parse_curriculum(tomllib.loads(to_toml(curriculum)), "again")
    assert again.experiments == curriculum.experiments


@pytest.mark.parametrize("table, message", [
    ({"width": 8}, "needs 'height'"),
    ({"width": 8, "height": 8, "walks": 2}, "unknown key(s) walks"),
    ({"width": 8, "height": 8, "low": 0.9, "high": 0.5}, "is above 'high'"),
    ({"width": 8, "height": 8, "walk": 0}, "must be a positive integer"),
    ({"width": 3, "height": 8}, "auto grid 3x8; a start next to a fusion needs at least 4x3"),
    ({"width": 4, "height": 2}, "auto grid 4x2"),
])
def test_bad_auto_tables_are_refused_by_name(table, message):
    with pytest.raises(CurriculumError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_curriculum({"experiment": [{"ticks": 20, "tries": 4, "auto": table, "agents": 2, "cubes": 2}]}, "f")


def test_the_smallest_auto_grid_is_4x3():
    experiment = {"ticks": 20, "tries": 4, "auto": {"width": 4, "height": 3}, "agents": 2, "cubes": 2}
    (auto,) = parse_curriculum({"experiment": [experiment]}, "f").experiments
    assert (auto.auto.width, auto.auto.height) == (4, 3)


def test_an_auto_experiment_needs_a_cube_and_an_agent_of_each_colour():
    with pytest.raises(CurriculumError, match="an agent and a cube of each colour"):
        parse_curriculum(auto(4, agents=2, cubes=1), "f")


def test_the_starts_begin_next_to_a_fusion_and_move_back_as_the_learners_succeed():
    result = train(RunConfig(parse_curriculum(auto(300, walk=5), "f"), seed=2, batch=8))
    record = result.auto[0]
    assert sum(len(e["tries"]) for e in record) == 300
    first = parse_map(record[0]["map"])
    assert record[0]["origin"] == "seed" and record[0]["depth"] == 0
    cubes = sorted((c.x, c.y) for c in first.cubes)  # side by side, an agent behind each
    assert abs(cubes[0][0] - cubes[1][0]) + abs(cubes[0][1] - cubes[1][1]) == 1
    assert max(e["depth"] for e in record) >= 20
    assert {e["origin"] for e in record} == {"seed", "walk", "replay"}
    depths = [e["depth"] for e in record]
    assert np.mean(depths[-20:]) > np.mean(depths[:20]) + 10  # further back as they succeed
    assert all(e["depth"] % 5 == 0 for e in record)  # whole walks of 5 ticks


def test_the_same_seed_gives_the_same_choices_and_another_seed_others():
    config = RunConfig(parse_curriculum(auto(40), "f"), seed=5, batch=4)
    a, b = train(config), train(config)
    assert a.auto == b.auto and np.array_equal(a.tables.theta, b.tables.theta)
    other = train(RunConfig(config.curriculum, seed=6, batch=4))
    assert [e["map"] for e in other.auto[0]] != [e["map"] for e in a.auto[0]]


@pytest.mark.parametrize("seed", [1, 5])  # 5: the first start has its blue agent first in reading order
def test_the_recorded_choices_replay_as_a_plain_curriculum(seed):
    curriculum = parse_curriculum(auto(40, then=4), "f")
    played = train(RunConfig(curriculum, seed=seed, batch=4))
    replay = parse_curriculum(tomllib.loads(to_toml(chosen(curriculum, played.auto))), "chosen")
    assert all(e.auto is None for e in replay.experiments)
    again = train(RunConfig(replay, seed=seed, batch=4))
    assert np.array_equal(played.tables.theta, again.tables.theta)
    assert [e.mean for e in played.curve.efficiency] == [e.mean for e in again.curve.efficiency]


def test_a_run_stopped_in_the_middle_of_a_start_resumes_to_the_same_tables():
    config = RunConfig(parse_curriculum(auto(40, then=2), "f"), seed=3, batch=4, window=100)
    whole = train(config)
    stop = threading.Event()
    runtime = in_process(config.seed, config.batch, 0, config.rules)
    with pytest.raises(Interrupted) as stopped:
        run_curriculum(config, runtime, stop=stop, on_progress=lambda tick, _: tick == 340 and stop.set())
    runtime.close()
    assert stopped.value.tick == 340  # the second try of a start
    resumed = train(config, resume=stopped.value.result.tables)
    assert np.array_equal(whole.tables.theta, resumed.tables.theta)
    assert resumed.auto == whole.auto


def test_the_group_grows_by_cloning_after_it_for_any_group():
    result = train(RunConfig(parse_curriculum(auto(12, agents=4, cubes=4, then=1, grown=6), "f"), seed=1, batch=2))
    agents = result.tables.meta["agents"]
    assert len(agents) == 6 and [a["lineage"].get("cloned_from") for a in agents[4:]] == [0, 1]
    assert all(len(parse_map(e["map"]).agents) == 4 and len(parse_map(e["map"]).cubes) == 4 for e in result.auto[0])


def test_a_quick_2a2c_run_beats_raw_learning_for_the_same_ticks():
    """6,000 ticks on 8x8, 8 worlds, run seed 2, measured fixed on 32 series of 500 ticks of 8x8."""
    population = Population(8, 8, 2, 2, 32, 1000)
    learned = train(RunConfig(parse_curriculum(auto(300, walk=5), "f"), seed=2, batch=8)).tables
    raw = train(RunConfig(random_placement(8, 8, 2, 2, 1000, 6), seed=2, batch=8)).tables
    with_auto, without = evaluate(population, learned, 500).efficiency, evaluate(population, raw, 500).efficiency
    assert (with_auto.mean, without.mean) == (pytest.approx(3.4375), 0.0)
    assert with_auto.low > without.high


def test_igrl_train_writes_the_choices_and_their_figure_beside_the_params(tmp_path):
    out = tmp_path / "auto.npz"
    job = api.TrainConfig(curriculum="auto", then_ticks=0, batch=2, seed=4, out=out, curve_out=tmp_path / "c.json")
    trained = api.train(job)
    toml, picture = auto_paths(out)
    assert trained.summary["auto"]["0"] == trained.result.auto[0] and toml.is_file()
    pytest.importorskip("matplotlib")
    assert picture.read_bytes()[:4] == b"\x89PNG"
    replayed = api.train(api.TrainConfig(curriculum=str(toml), batch=2, seed=4))
    assert np.array_equal(trained.tables.theta, replayed.tables.theta)


def test_a_start_next_to_a_fusion_on_a_three_row_grid_lies_along_a_row():
    """On a grid of 3 rows a column has no room for an agent behind each cube: every first start
    (whatever the seed draws) lies along the middle row, its objects on the grid."""
    for seed in range(24):
        first = Teacher(AutoSettings(8, 3), (0, 1), (0, 1), seed).start(0)
        assert {c.y for c in first.cubes} == {1} and all(0 <= a.y < 3 and 0 <= a.x < 8 for a in first.agents)


def second_round(first_fused: int) -> list[str]:
    """The starts of round 2 once round 1's first start fused in `first_fused` of its 4 worlds
    (success first_fused / 4), the others in none."""
    teacher = Teacher(AutoSettings(8, 8, tries_per_start=1, new_starts=4, old_starts=0, low=0.25, high=0.75),
                      (0, 1), (0, 1), 7)
    starts = []
    for i in range(8):
        starts.append(render_map(teacher.start(i * 20)))
        fused = first_fused if i == 0 else 0
        teacher.measured(np.array([[1]] * fused + [[0]] * (4 - fused)))  # (worlds, ticks) fusions
    assert [e["round"] for e in teacher.record] == [0] * 4 + [1] * 4
    return starts[4:]


def test_a_start_measured_at_either_end_of_low_high_is_one_to_move_back_from():
    """docs/curriculum.md: the starts kept to move back from are those whose success lies in
    [low, high], both ends included; with none there, the round's starts come from the same sources."""
    inside = second_round(2)  # success 0.5
    assert second_round(1) == inside and second_round(3) == inside  # 0.25 and 0.75, the ends
    assert second_round(0) != inside
