"""orchestrator.api, the command line's work from Python: the README's example run verbatim
against the commands in its comments, and each function against its command."""

from __future__ import annotations

import contextlib
import io
import re
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from orchestrator import api
from tests.orchestrator.igrl_process import igrl_json

README = Path(__file__).parents[2] / "README.md"


def readme_example() -> str:
    section = README.read_text().split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_prints_what_the_commands_in_its_comments_print(tmp_path, monkeypatch):
    code = readme_example()
    commands = [line.lstrip("# ").split() for line in code.splitlines() if line.startswith("# igrl ")]
    assert [c[1] for c in commands] == ["train", "evaluate"]
    monkeypatch.chdir(tmp_path)
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(code, "README.md", "exec"), {})
    learned, fixed = printed.getvalue().splitlines()

    trained = igrl_json(*commands[0][1:], "--quiet", cwd=tmp_path)  # the same job, into the same file
    measured = igrl_json(*commands[1][1:], "--quiet", cwd=tmp_path)
    assert learned == f"learned: {api.Interval(**_interval(trained['final_efficiency']))}"
    assert fixed == (f"fixed on 10x10: {api.Interval(**_interval(measured['efficiency']))} over "
                     f"{measured['replicas']} learned replicas")
    # sensible: the curriculum learns (random agents make about 0.05), and the 8 worlds are 8 replicas
    assert trained["final_efficiency"]["mean"] > 20 and measured["efficiency"]["mean"] > 10
    assert measured["replicas"] == 8 and trained["batch"] == 8


def _interval(data: dict) -> dict:
    low, high = data["ci95"] or (None, None)
    return {"mean": data["mean"], "low": low, "high": high, "n": data["n"]}


def test_train_returns_and_writes_what_igrl_train_writes(tmp_path):
    job = api.TrainConfig(ticks=400, try_ticks=100, width=5, height=5, batch=3, world=2, seed=7, window=200,
                          out=tmp_path / "api.npz", curve_out=tmp_path / "api.json")
    trained = api.train(job)
    cli = igrl_json("train", "--ticks", 400, "--try-ticks", 100, "--size", 5, "--batch", 3, "--world", 2,
                    "--seed", 7, "--window", 200, "--out", tmp_path / "cli.npz", "--quiet")
    on_disk, from_cli = api.load_params(tmp_path / "api.npz"), api.load_params(tmp_path / "cli.npz")
    assert np.array_equal(trained.tables.theta, on_disk.theta) and np.array_equal(on_disk.theta, from_cli.theta)
    assert trained.complete and trained.params == tmp_path / "api.npz" and trained.interrupted_at is None
    assert trained.summary["curve"] == cli["curve"] and trained.summary["world_seeds"] == cli["world_seeds"]
    assert trained.final_efficiency.as_dict() == cli["final_efficiency"]


def test_train_without_out_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    trained = api.train(api.TrainConfig(ticks=200, try_ticks=100, width=5, height=5, batch=2))
    assert trained.params is None and trained.summary["params"] is None and list(tmp_path.iterdir()) == []
    assert trained.tables.theta.shape == (2, 2, 256, 4)


def test_a_reporter_hears_the_job_begin_and_every_try():
    heard = []

    class Listening(api.Reporter):
        def begin(self, total, done_before):
            heard.append(("begin", total, done_before))

        def progress(self, tick, curve, agents):
            heard.append(("try", tick, agents))

    api.train(api.TrainConfig(ticks=300, try_ticks=100, width=5, height=5, batch=1), reporter=Listening())
    assert heard == [("begin", 300, 0), ("try", 100, 2), ("try", 200, 2), ("try", 300, 2)]


def test_stop_ends_the_job_at_the_end_of_the_try_with_a_checkpoint(tmp_path):
    stop = threading.Event()

    class StopAfterFirstTry(api.Reporter):
        def progress(self, tick, curve, agents):
            stop.set()

    job = api.TrainConfig(ticks=400, try_ticks=100, width=5, height=5, batch=2, out=tmp_path / "p.npz")
    stopped = api.train(job, stop=stop, reporter=StopAfterFirstTry())
    assert not stopped.complete and stopped.interrupted_at == 100
    assert api.load_params(tmp_path / "p.npz").meta["complete"] is False
    finished = api.train(replace(job, resume=tmp_path / "p.npz"))
    assert finished.complete and np.array_equal(finished.tables.theta, api.train(replace(job, out=None)).tables.theta)


@pytest.mark.parametrize("baseline", ["random", "heuristic"])
def test_evaluate_a_baseline_as_igrl_evaluate_does(baseline):
    measured = api.evaluate(api.EvaluateConfig(baseline=baseline, width=5, height=5, agents=8, cubes=6, series=6,
                                               ticks=500, seed=3))
    cli = igrl_json("evaluate", f"--{baseline}", "--size", 5, "--agents", 8, "--cubes", 6, "--series", 6,
                    "--ticks", 500, "--seed", 3, "--quiet")
    assert measured.efficiency.mean > 0 and measured.efficiency.as_dict() == cli["efficiency"]
    assert measured.replicas == cli["replicas"]
    assert measured.policy == baseline


def test_the_baselines_play_their_own_policies():
    """Uniform random agents on 10x10 with 2 agents and 2 cubes almost never fuse (docs/results.md:
    0.05 per 1000 ticks); the hand-written policy fuses every few hundred ticks."""
    def measured(baseline: str) -> float:
        return api.evaluate(api.EvaluateConfig(baseline=baseline, agents=2, cubes=2, series=6, ticks=500,
                                               seed=3)).efficiency.mean

    assert measured("random") < 2.0 < 10.0 < measured("heuristic")


def test_run_without_out_is_refused_before_any_process_starts(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(api.UsageError, match="--out: a run over processes writes its parameters and checkpoints"):
        api.run(api.TrainConfig(ticks=200, try_ticks=100))
    assert list(tmp_path.iterdir()) == []


def test_evaluate_takes_tables_in_memory_as_their_file(tmp_path):
    trained = api.train(api.TrainConfig(ticks=200, try_ticks=100, width=5, height=5, batch=2))
    api.save_params(tmp_path / "new" / "p.npz", trained.tables)  # its folder made
    config = {"agents": 2, "cubes": 2, "series": 4, "ticks": 100}
    in_memory = api.evaluate(api.EvaluateConfig(params=trained.tables, **config))
    from_file = api.evaluate(api.EvaluateConfig(params=tmp_path / "new" / "p.npz", **config))
    assert in_memory.efficiency == from_file.efficiency and in_memory.policy == "tables"
    assert from_file.policy == str(tmp_path / "new" / "p.npz")
    # docs/api.md: `learned_in` counts the series that play a world the tables learned in (worlds 0
    # and 1 of seed 0 here); the default seed plays none of them
    assert in_memory.learned_in == 0
    assert api.evaluate(api.EvaluateConfig(params=trained.tables, **{**config, "series": 3}, seed=0)).learned_in == 2


@pytest.mark.parametrize("config, message", [
    (lambda: api.TrainConfig(ticks=150, try_ticks=100), "--ticks 150 is not a whole number of tries of 100"),
    (lambda: api.TrainConfig(then_ticks=100), "--then-ticks goes with --curriculum"),
    (lambda: api.TrainConfig(width=2, height=8), "--width 2 --height 8: the grid is 2x8"),
    (lambda: api.TrainConfig(learner="sarsa"), "unknown learner 'sarsa'"),
    (lambda: api.TrainConfig(ticks=1000, window=5000), "--window 5000 is longer than the run"),
])
def test_train_refuses_a_bad_config_naming_the_option(config, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        api.train(config())


def test_evaluate_config_wants_one_policy():
    with pytest.raises(ValueError, match="exactly one of params and baseline"):
        api.EvaluateConfig()
    with pytest.raises(ValueError, match="exactly one of params and baseline"):
        api.EvaluateConfig(params="p.npz", baseline="random")
    with pytest.raises(ValueError, match="baseline 'best': expected one of random, heuristic"):
        api.EvaluateConfig(baseline="best")


def test_a_grid_under_three_cells_a_side_is_refused_either_way():
    for width, height in ((2, 5), (5, 2)):
        with pytest.raises(api.UsageError, match="at least 3x3"):
            api.train(api.TrainConfig(ticks=10, width=width, height=height))


def test_evaluate_measures_its_series_in_the_worlds_of_its_seed():
    """`series` worlds, world b of them world_seed(seed, b): as `igrl evaluate --series --seed`."""
    config = api.EvaluateConfig(baseline="random", series=3, seed=1000, ticks=200, width=6, height=6)
    measured = api.evaluate(config)
    assert measured.measure.efficiency.n == 3
    cli = igrl_json("evaluate", "--random", "--series", "3", "--seed", "1000", "--ticks", "200", "--size", "6",
                    "--quiet")
    assert cli["efficiency"]["mean"] == measured.measure.efficiency.mean and cli["efficiency"]["n"] == 3
