"""Rough edges of train, run and evaluate (issue 15, point 5), each as a user meets it: an odd
number of agents, raw learning that ends near zero, evaluate's default seed, one name for a
world index and for a run id, singular and plural."""

from __future__ import annotations

import argparse
import io
import json
import os
import socket
import subprocess
import time

import numpy as np
import pytest

from agent_worker.params import load
from orchestrator.cli import build_parser
from orchestrator.commands.services import wants_colour
from orchestrator.progress import Progress
from protocol import provenance
from protocol.arguments import int_in, json_object
from protocol.seeds import world_seed
from protocol.session import free_loopback_endpoint
from tests.helpers import workers_ends
from tests.orchestrator.igrl_process import igrl, igrl_json
from world_service.engine import CubeWorld
from world_service.maps import parse_map, render_map

TINY = ("--ticks", 200, "--try-ticks", 100, "--size", 5)
HINT = ("hint: learning from random placement alone rarely finds a first fusion; the curriculum is what learns "
        "(--curriculum paper --then-ticks 20000 ends near 50 fusions per 1000 ticks, docs/curriculum.md)")


def test_an_odd_number_of_agents_alternates_colours_one_more_yellow(tmp_path):
    igrl("train", *TINY, "--agents", 3, "--cubes", 3, "--batch", 1, "--out", tmp_path / "p.npz", "--quiet")
    tables = load(tmp_path / "p.npz")
    assert tables.colours.tolist() == [0, 1, 0]  # yellow, blue, yellow
    assert tables.meta["experiments"][0]["agents"] == 3
    measured = igrl_json("evaluate", "--params", tmp_path / "p.npz", "--agents", 5, "--series", 2, "--ticks", 100,
                         "--quiet")
    assert measured["agents"] == 5
    for command in ("train", "run", "evaluate"):
        assert "one more yellow when odd" in " ".join(igrl(command, "--help").stdout.split()), command


def test_raw_learning_that_ends_near_zero_hints_at_the_curriculum(tmp_path):
    proc = igrl("train", "--ticks", 2000, "--size", 8, "--batch", 2, "--out", tmp_path / "p.npz")
    assert proc.stderr.strip().splitlines()[-1] == f"igrl train: {HINT}"
    assert "0.00" in proc.stdout
    quiet = igrl("train", "--ticks", 2000, "--size", 8, "--batch", 2, "--out", tmp_path / "q.npz", "--quiet")
    assert quiet.stderr == ""


def test_no_hint_where_the_curriculum_was_used_or_learning_went_well(tmp_path):
    (tmp_path / "c.toml").write_text("[[experiment]]\nticks = 10\ntries = 20\nmap = '''\n......\n.YybB.\n......\n'''\n")
    proc = igrl("train", "--curriculum", tmp_path / "c.toml", "--batch", 2, "--out", tmp_path / "p.npz")
    assert "hint" not in proc.stderr
    # raw learning on a grid where fusions come easily: two agents of any colour fuse, 4x4 crowded
    easy = igrl("train", "--ticks", 2000, "--size", 4, "--agents", 6, "--cubes", 4, "--any-colour-fusion", "--batch",
                2, "--out", tmp_path / "e.npz", "--json")
    summary = json.loads(easy.stdout)
    assert summary["final_efficiency"]["mean"] >= 1.0 and "hint" not in easy.stderr


def test_evaluate_measures_by_default_on_other_worlds_than_train_learned_in(tmp_path):
    igrl("train", *TINY, "--batch", 4, "--out", tmp_path / "p.npz", "--quiet")  # train's default seed, 0
    default = igrl("evaluate", "--params", tmp_path / "p.npz", "--series", 8, "--ticks", 100, "--json", "--quiet")
    data = json.loads(default.stdout)
    assert data["seed"] == 1000 and default.stderr == ""
    assert "(default: 1000)" in " ".join(igrl("evaluate", "--help").stdout.split())
    same = igrl("evaluate", "--params", tmp_path / "p.npz", "--series", 8, "--ticks", 100, "--seed", 0, "--quiet")
    assert same.stderr == (f"igrl evaluate: warning: 4 of the 8 series play worlds {tmp_path / 'p.npz'} learned in "
                           "(--seed 0); give another --seed to measure on new worlds\n")
    baseline = igrl("evaluate", "--random", "--series", 8, "--ticks", 100, "--seed", 0, "--quiet")
    assert baseline.stderr == ""  # no tables, no worlds learned in


def test_a_world_index_is_world_in_train_as_in_run(tmp_path):
    summary = igrl_json("train", *TINY, "--world", 2, "--batch", 3, "--seed", 5, "--out", tmp_path / "p.npz",
                        "--quiet")
    assert summary["first_world"] == 2 and summary["world_seeds"] == [world_seed(5, b) for b in (2, 3, 4)]
    alone = igrl_json("train", *TINY, "--replica", 3, "--seed", 5, "--out", tmp_path / "r.npz", "--quiet")
    assert alone["batch"] == 1 and alone["world_seeds"] == [world_seed(5, 3)]  # the old spelling, kept
    assert "--replica" not in igrl("train", "--help").stdout
    both = igrl("train", *TINY, "--replica", 3, "--world", 3, "--out", tmp_path / "x.npz", check=False)
    assert both.returncode == 2 and "--replica" in both.stderr and "--world" in both.stderr
    assert igrl("run", "--help").stdout.count("--world W") >= 1


def test_run_takes_run_for_its_run_id():
    parsed = build_parser().parse_args(["run", "--run", "alias", "--out", "p.npz"])
    assert parsed.run_id == "alias"
    assert build_parser().parse_args(["run", "--run-id", "name", "--out", "p.npz"]).run_id == "name"


def test_counts_are_singular_or_plural(tmp_path):
    one = igrl("train", *TINY, "--agents", 1, "--batch", 1, "--out", tmp_path / "one.npz", "--quiet").stdout
    assert one.startswith("train: 1 world x 1 agent, 200 ticks (1 experiment) in ")
    (tmp_path / "c.toml").write_text("[[experiment]]\nticks = 10\ntries = 2\nmap = '''\n......\n.YybB.\n......\n'''\n"
                                     "[[experiment]]\nticks = 100\ntries = 1\nrandom = { width = 6, height = 6 }\n")
    two = igrl("train", "--curriculum", tmp_path / "c.toml", "--batch", 2, "--out", tmp_path / "two.npz",
               "--quiet").stdout
    assert two.startswith("train: 2 worlds x 2 agents, 120 ticks (2 experiments) in ") and "(s)" not in two


def test_attach_and_watch_take_the_run_as_run_or_as_the_word_after_them():
    """One name for the run id: RUN or --run RUN on attach and watch, as on world, worker and run."""
    from orchestrator.commands.services import run_of

    parser = build_parser()
    for command in (["watch"], ["attach", "--colour", "yellow"]):
        assert run_of(parser.parse_args([*command, "r1"])) == "r1"
        assert run_of(parser.parse_args([*command, "--run", "r1"])) == "r1"
        assert run_of(parser.parse_args([*command, "r1", "--run", "r1"])) == "r1"
    refused = igrl("watch", "--once", check=False)
    assert refused.returncode == 2 and "the run's id is required: RUN, or --run RUN" in refused.stderr
    refused = igrl("watch", "a", "--run", "b", "--once", check=False)
    assert refused.returncode == 2 and "two run ids" in refused.stderr


def test_step_plays_world_0_of_the_run_seed():
    """docs/cli.md: `igrl step --seed S` plays world 0 of run seed S, as world 0 of `igrl train
    --seed S` would: the fusion's cubes reappear where that world's draws put them."""
    text = "......\n.YybB.\n......\n"
    for seed in (5, 6):
        out = igrl_json("step", "-", "--actions", "E,W", "--seed", seed, stdin=text)
        world = CubeWorld.from_map(parse_map(text), [world_seed(seed)])
        world.step(np.array([[1, 3]]))  # E, W
        assert out["world_seed"] == world_seed(seed) != seed
        assert out["fusions"] == 1 and out["map"] == render_map(world.snapshot())


def test_a_run_whose_world_cannot_start_ends_with_status_1_and_the_worlds_error(tmp_path):
    """A failure of a run's machinery (a process that exits, does not answer) is status 1, not a
    usage error's 2; the line shows what the process said."""
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = igrl("run", *TINY, "--out", tmp_path / "p.npz", "--listen", f"tcp/127.0.0.1:{port}", "--quiet",
                    check=False)
    assert proc.returncode == 1 and proc.stderr.startswith("igrl run: error: the world service exited (status 2)")
    assert "Address already in use" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize("option, transport", [((), "over the local link,"), (("--no-local-link",), "over zenoh,")])
def test_igrl_runs_workers_play_over_the_local_link_unless_no_local_link(tmp_path, option, transport):
    igrl("run", *TINY, "--out", tmp_path / "p.npz", "--listen", free_loopback_endpoint(), "--quiet", *option)
    ends = workers_ends(tmp_path / "p.npz.run")
    assert len(ends) == 2 and all(transport in line for line in ends), ends


class Stream:
    def __init__(self, tty: bool) -> None:
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_the_grid_is_coloured_on_a_terminal_unless_no_color_is_set():
    assert wants_colour("auto", Stream(True), {}) and not wants_colour("auto", Stream(False), {})
    assert not wants_colour("auto", Stream(True), {"NO_COLOR": "1"})  # https://no-color.org
    assert wants_colour("auto", Stream(True), {"NO_COLOR": ""})  # set but empty: not set
    assert wants_colour("always", Stream(False), {"NO_COLOR": "1"}) and not wants_colour("never", Stream(True), {})


def test_progress_is_a_line_every_ten_seconds_in_a_log_and_nothing_when_quiet():
    """docs/cli.md: a run prints its progress on standard error (in a log, a line every ten
    seconds after the first two); --quiet prints none."""
    log, quiet = io.StringIO(), io.StringIO()
    shown, hidden = Progress("run x", 100, stream=log), Progress("run x", 100, enabled=False, stream=quiet)
    for progress in (shown, hidden):
        progress.start = progress.last = time.monotonic() - 11.0  # eleven seconds in
        progress.update(50)
        progress.update(60)  # at once again: not ten seconds since the line before
    assert log.getvalue().startswith("run x: 50/100 (50%), ") and log.getvalue().count("\n") == 1
    assert quiet.getvalue() == ""


def test_progress_of_a_resumed_run_times_only_the_work_of_this_process():
    """600 of 1000 ticks done by the run before the resume, 100 more here in 10 s: 10 ticks a
    second, so 300 left take 30 s (not 1.5 s, as 700 in 10 s would say)."""
    log = io.StringIO()
    progress = Progress("run x", 1000, stream=log, done_before=600)
    progress.start = progress.last = time.monotonic() - 10.0
    progress.update(700)
    assert log.getvalue().startswith("run x: 700/1000 (70%), 30 s left")


def test_a_json_option_takes_an_object_and_nothing_else():
    """`--rules`, `--learner-config`: a JSON object; an array, a number, a string or null is
    refused by what it is, not taken for an object."""
    assert json_object('{"alpha": 0.3}') == {"alpha": 0.3} and json_object("{}") == {}
    for bad in ("[1, 2]", "3", '"alpha"', "null", "{"):
        with pytest.raises(argparse.ArgumentTypeError):
            json_object(bad)


def test_ranges_of_options_include_both_ends():
    """protocol/arguments.py: an option's range is closed (`--seed` up to 2^64 - 1, `--batch` up to
    its maximum), and one past either end is refused."""
    check = int_in(1, 10)
    assert (check("1"), check("10")) == (1, 10)
    for bad in ("0", "11"):
        with pytest.raises(argparse.ArgumentTypeError):
            check(bad)
    assert igrl_json("step", "-", "--actions", "E,W", "--seed", 2**64 - 1, stdin="......\n.YybB.\n......\n")["seed"] \
        == 2**64 - 1


def test_a_window_as_long_as_the_run_is_one_point_of_the_curve(tmp_path):
    """--window at most the run's ticks: the whole run is one window, one point."""
    done = igrl_json("train", "--ticks", "1000", "--window", "1000", "--batch", "2", "--quiet",
                     "--out", tmp_path / "p.npz")
    assert done["curve"]["window"] == 1000 and done["curve"]["ticks"] == [1000]


def test_max_memory_is_in_gigabytes(tmp_path):
    """2 learning agents need about 104 KB per world: 64 worlds (6.6 MB) fit --max-memory 0.01
    (10.7 MB), 128 (13.3 MB) do not."""
    within = igrl("train", "--ticks", "100", "--batch", "64", "--max-memory", "0.01", "--quiet",
                  "--out", tmp_path / "p.npz", check=False)
    assert within.returncode == 0, within.stderr
    over = igrl("train", "--ticks", "100", "--batch", "128", "--max-memory", "0.01", "--quiet",
                "--out", tmp_path / "q.npz", check=False)
    assert over.returncode == 2 and "more than the limit of 0.01 GB" in over.stderr, over.stderr


@pytest.mark.parametrize("value, backend", [("false", "compiled"), ("No", "compiled"), ("0", "compiled"),
                                            ("1", "pure-python")])
def test_igrl_pure_python_is_off_for_0_false_and_no(value, backend):
    done = igrl_json("step", "-", "--actions", "E,W", stdin="......\n.YybB.\n......\n",
                     env={**os.environ, "IGRL_PURE_PYTHON": value})
    assert done["provenance"]["backend"] == backend


def test_provenance_names_the_commit_and_says_dirty_when_tracked_files_differ(tmp_path, monkeypatch):
    """A checkout's results carry `git rev-parse --short HEAD`, with -dirty once a tracked file
    changed (untracked files do not count): here of a repository made for the test."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t", *args],
                              capture_output=True, text=True, check=True).stdout.strip()

    try:
        git("init", "-q")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("no git here")
    (tmp_path / "tracked.txt").write_text("one\n")
    git("add", "tracked.txt")
    git("commit", "-q", "-m", "one")
    monkeypatch.setattr(provenance, "SOURCE", tmp_path.resolve())
    commit = provenance.commit.__wrapped__  # not the cached answer for igrl's own checkout
    (tmp_path / "untracked.txt").write_text("not igrl's\n")
    assert commit() == git("rev-parse", "--short", "HEAD")
    (tmp_path / "tracked.txt").write_text("two\n")
    assert commit() == git("rev-parse", "--short", "HEAD") + "-dirty"


def test_igrl_evaluate_shows_its_progress_unless_quiet(monkeypatch):
    """`igrl evaluate --quiet` prints no progress line, as every command with the option."""
    from orchestrator import cli
    from orchestrator.commands import evaluate

    made = []

    class Recorded(Progress):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            made.append(self.enabled)

    monkeypatch.setattr(evaluate, "Progress", Recorded)
    job = ["evaluate", "--random", "--size", "6", "--series", "1", "--ticks", "10", "--json"]
    assert cli.main(job) == 0 and cli.main([*job, "--quiet"]) == 0
    assert made == [True, False]
