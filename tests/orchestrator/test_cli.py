"""The igrl command line, run as a user would: real subprocesses, tiny budgets."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params as params_file
from orchestrator import api
from protocol.session import free_loopback_endpoint
from tests.orchestrator.igrl_process import IGRL, igrl


@pytest.fixture
def one_push(tmp_path):
    path = tmp_path / "one_push.map"
    path.write_text("......\n.YybB.\n......\n")
    return path


def test_step_prints_the_map_after_the_tick_and_the_rewards(one_push):
    out = igrl("step", one_push, "--actions", "E,W", "--seed", 1).stdout.splitlines()
    assert out[0] == "......" and out[2] == "......"
    assert out[1] in (".YybB.", ".YbyB.")
    assert out[3] == "rewards: 5 5"
    out = igrl("step", "-", "--actions", "N,W", stdin="......\n.YybB.\n......\n").stdout.splitlines()
    # Yellow steps north first, or is pushed west by blue's push of both cubes and then goes north.
    assert out in ([".Y....", ".ybB..", "......", "rewards: 0 0"], ["Y.....", ".ybB..", "......", "rewards: 0 0"])


def test_step_plays_the_rules_it_is_given(one_push):
    """`igrl step --fusion-reward 2`: the rules' options of docs/rules.md hold in a step too."""
    out = igrl("step", one_push, "--actions", "E,W", "--seed", 1, "--fusion-reward", 2).stdout.splitlines()
    assert out[3] == "rewards: 2 2"


def test_step_is_deterministic_for_a_seed(tmp_path, capsys):
    from orchestrator.cli import main

    path = tmp_path / "m.map"
    path.write_text("...\nY.B\n...\n")
    runs = set()
    for seed in range(32):  # in this process: the same code, without 32 interpreters' start
        assert main(["step", str(path), "--actions", "E,W", "--seed", str(seed)]) == 0
        runs.add(capsys.readouterr().out)
    assert len(runs) == 2  # the move order decides; one order alone over 32 seeds has odds 2**-31
    assert igrl("step", path, "--actions", "E,W", "--seed", 4).stdout == igrl(
        "step", path, "--actions", "E,W", "--seed", 4).stdout


def test_perceive_json_uses_the_spec_names(one_push):
    rows = json.loads(igrl("perceive", one_push, "--json").stdout)
    assert [r["agent"] for r in rows] == [0, 1]
    assert {k: rows[0][k] for k in ("oa", "cy", "cb", "ny", "nb", "reduced")} == {
        "oa": 1, "cy": 2, "cb": 2, "ny": 1, "nb": 0, "reduced": 2}
    assert rows[1]["oa"] == 3 and rows[1]["nb"] == 1
    text = igrl("perceive", one_push).stdout
    assert "agent 0 (yellow): oa=E cy=E cb=E ny=1 nb=0" in text


def test_perceive_names_each_agents_own_colour_in_reading_order(tmp_path):
    path = tmp_path / "blue_first.map"
    path.write_text(".......\n.BbyY..\n.....Y.\n.......\n")  # blue, yellow, yellow: not alternating
    rows = json.loads(igrl("perceive", path, "--json").stdout)
    assert [(r["agent"], r["colour"]) for r in rows] == [(0, "blue"), (1, "yellow"), (2, "yellow")]
    assert igrl("perceive", path).stdout.splitlines()[0].startswith("agent 0 (blue): oa=E")


@pytest.mark.parametrize("content, message", [
    ("......\n.YybB\n......\n", ":2:6: ragged line"),
    ("......\nyY.bB.\n......\n", ":2:1: cube 'y' on a border cell"),
    ("..\n..\n", "at least 3x3"),
    ("......\n.YyzB.\n......\n", ":2:4: unknown character 'z'"),
])
def test_bad_maps_get_a_located_error(tmp_path, content, message):
    path = tmp_path / "bad.map"
    path.write_text(content)
    proc = igrl("perceive", path, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr and str(path) in proc.stderr


def test_wrong_number_of_actions(one_push):
    proc = igrl("step", one_push, "--actions", "E", check=False)
    assert proc.returncode == 2 and "2 agents but 1 actions" in proc.stderr


def test_train_then_evaluate(tmp_path):
    params = tmp_path / "p.npz"
    out = json.loads(igrl("train", "--ticks", 2000, "--batch", 2, "--window", 500, "--out", params, "--json").stdout)
    assert params.exists() and out["ticks"] == 2000 and len(out["curve"]["ticks"]) == 4
    learned = json.loads(igrl("evaluate", "--params", params, "--series", 4, "--ticks", 100, "--json").stdout)
    assert learned["series"] == 4 and set(learned["efficiency"]) == {"mean", "ci95", "n"}
    random = json.loads(igrl("evaluate", "--random", "--size", 6, "--series", 4, "--ticks", 100, "--json").stdout)
    assert random["policy"] == "random" and random["world"] == "6x6"
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=6\ntries=20\nmap='''\n......\n.YybB.\n......\n'''\n")
    out = json.loads(igrl("train", "--curriculum", curriculum, "--then-ticks", 200, "--batch", 2,
                          "--start", params, "--out", params, "--json").stdout)
    assert [e["ticks"] for e in out["experiments"]] == [120, 200]


def test_without_window_a_run_shorter_than_1000_ticks_measures_over_its_whole_length(tmp_path):
    out = json.loads(igrl("train", "--ticks", 300, "--try-ticks", 100, "--size", 5, "--batch", 2, "--out",
                          tmp_path / "p.npz", "--json").stdout)
    assert out["curve"]["window"] == 300 and out["curve"]["ticks"] == [300]
    longer = json.loads(igrl("train", "--ticks", 3000, "--try-ticks", 100, "--size", 5, "--batch", 2, "--out",
                             tmp_path / "p.npz", "--json").stdout)
    assert longer["curve"]["window"] == 1000 and longer["curve"]["ticks"] == [1000, 2000, 3000]


def test_an_unfinished_checkpoint_is_continued_into_its_own_out_and_kept_from_any_other_run(tmp_path):
    """docs/cli.md: --out holding an unfinished run's checkpoint is refused, unless the run is that
    one's continuation (--resume OUT); the learner's --alpha and --beta reach it as given."""
    stop = threading.Event()

    class StopAfterFirstTry(api.Reporter):
        def progress(self, tick, curve, agents):
            stop.set()

    out = tmp_path / "p.npz"
    options = ["--ticks", 400, "--try-ticks", 100, "--size", 5, "--batch", 2, "--alpha", 0.25, "--beta", 0.7]
    job = api.TrainConfig(ticks=400, try_ticks=100, width=5, height=5, batch=2, alpha=0.25, beta=0.7, out=out)
    assert not api.train(job, stop=stop, reporter=StopAfterFirstTry()).complete
    refused = igrl("train", *options, "--out", out, check=False)
    assert refused.returncode == 2 and "holds the checkpoint of an unfinished run (tick 100)" in refused.stderr
    igrl("train", *options, "--resume", out, "--out", out, "--quiet")
    finished = params_file.load(out)
    assert finished.meta["complete"] is True and finished.meta["ticks"] == 400
    assert finished.meta["learner"] == {"name": "olpomdp", "config": {"alpha": 0.25, "beta": 0.7}}
    igrl("train", *options, "--out", tmp_path / "straight.npz", "--quiet")
    assert np.array_equal(params_file.load(tmp_path / "straight.npz").theta, finished.theta)


def test_evaluate_refuses_a_bad_parameter_file(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    proc = igrl("evaluate", "--params", bad, check=False)
    assert proc.returncode == 2 and f"{bad}: not an igrl parameter file" in proc.stderr


def test_output_cut_short_by_its_reader_ends_quietly(tmp_path):
    """`igrl perceive MAP --json | head`: no 'Broken pipe' error when the reader stops early, and
    status 0 (docs/cli.md: the reader chose to stop, nothing failed)."""
    crowded = tmp_path / "crowded.txt"
    crowded.write_text("\n".join("YB" * 40 for _ in range(80)) + "\n")  # 6,400 agents: a long JSON
    command = f"{Path(sys.executable).with_name('igrl')} perceive {crowded} --json | head -c 100"
    done = subprocess.run(["bash", "-o", "pipefail", "-c", command], capture_output=True, text=True, timeout=120)
    assert len(done.stdout) == 100 and done.stderr == "" and done.returncode == 0, done.stderr


def test_seeds_are_lists_and_ranges_with_both_ends():
    from orchestrator.commands.experiment import seeds_of

    assert seeds_of("1-3,7") == [1, 2, 3, 7] and seeds_of("5") == [5] and seeds_of("0-0") == [0]


def started_and_checkpointed(out: Path, ticks: int, try_ticks: int) -> subprocess.Popen:
    """`igrl train` of `ticks` in tries of `try_ticks` on 5x5, once its first checkpoint is written."""
    proc = subprocess.Popen([str(IGRL), "train", "--ticks", str(ticks), "--try-ticks", str(try_ticks), "--size", "5",
                             "--batch", "4", "--checkpoint-every", str(try_ticks), "--quiet", "--out", str(out)],
                            stderr=subprocess.PIPE, text=True)
    due = time.monotonic() + 60
    while not out.exists():
        assert time.monotonic() < due and proc.poll() is None, "no checkpoint"
        time.sleep(0.01)
    return proc


def test_ctrl_c_of_igrl_train_exits_130_and_says_how_to_go_on(tmp_path):
    """docs/cli.md, exit statuses: 130 for an interrupted run, its checkpoint written first."""
    out = tmp_path / "p.npz"
    proc = started_and_checkpointed(out, 2_000_000, 1000)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1].endswith(f"continue with the same command and --resume {out}")
    assert params_file.load(out).meta["complete"] is False


def test_a_second_signal_stops_at_once_and_keeps_the_last_checkpoint(tmp_path):
    out = tmp_path / "p.npz"
    proc = started_and_checkpointed(out, 200_000, 20_000)  # a try lasts seconds
    time.sleep(0.05)  # into the next try, which lasts far longer than the two signals' gap
    proc.send_signal(signal.SIGINT)
    time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in stderr, stderr
    assert stderr.strip().splitlines()[-1] == (f"igrl train: stopped at once; the last checkpoint is in {out} "
                                               f"(continue with --resume {out})")
    checkpoint = params_file.load(out)
    assert checkpoint.meta["complete"] is False and checkpoint.meta["ticks"] % 500 == 0


def test_ctrl_c_of_a_command_without_a_run_exits_130_with_one_line(tmp_path):
    """docs/cli.md, exit statuses: 130 when interrupted, for every command (here a long
    `igrl evaluate`, which has no checkpoint to write).  Started as from a terminal: a shell's
    background job inherits SIGINT ignored, and Python keeps it so."""
    command = ["evaluate", "--random", "--size", "8", "--agents", "2", "--cubes", "2", "--series", "1000",
               "--ticks", "100000"]
    as_from_a_terminal = "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); " \
                         "os.execv(sys.argv[1], sys.argv[1:])"
    proc = subprocess.Popen([sys.executable, "-c", as_from_a_terminal, str(IGRL), *command], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # well into the measure
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130 and stderr.strip() == "igrl evaluate: interrupted", stderr

def test_igrl_watch_once_prints_one_line_of_a_running_world_and_ends(tmp_path):
    endpoint = free_loopback_endpoint()
    world = subprocess.Popen([sys.executable, "-m", "world_service", "--run", "watched-once", "--listen", endpoint,
                              "--free-run", "20"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    try:
        once = igrl("watch", "watched-once", "--connect", endpoint, "--once", timeout=30)  # one never ending fails
        lines = once.stdout.strip().splitlines()
        assert len(lines) == 1 and "ticks/s, 0 agents" in lines[0], once.stdout
    finally:
        os.killpg(world.pid, signal.SIGKILL)
        world.wait()
