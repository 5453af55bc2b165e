"""Every mistake of issue 5, made as a new user would make it, as a subprocess: exit status
2, one line on standard error naming the option, file or place and what would be accepted,
no traceback, nothing on standard output, no file written, and all of it before any work
(in seconds, even for runs that would need minutes and gigabytes).

The cases run concurrently (each in its own directory) and are reported one by one."""

from __future__ import annotations

import io
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from agent_worker.params import PolicyTables, save
from tests.orchestrator.igrl_process import IGRL

MAP = "......\n.YybB.\n......\n"
NO_AGENTS_CURRICULUM = "[[experiment]]\nticks = 6\ntries = 2\nmap = '''\n......\n..yb..\n......\n'''\n"
ZERO_AGENTS_CURRICULUM = "[[experiment]]\nticks = 6\ntries = 2\nrandom = { width = 6, height = 6 }\nagents = 0\n"
TRAIN = ("train", "--quiet", "--ticks", "1000", "--out", "p.npz")  # a valid run, to add one mistake to
BIG = "an estimate of memory"


def inputs(where: Path) -> None:
    """The files every case may name."""
    (where / "m.map").write_text(MAP)
    (where / "dir").mkdir()
    (where / "file.txt").write_text("not a directory\n")
    (where / "bin.map").write_bytes(b"\x00\x9f\x92\x96 binary \xff")
    (where / "u16.map").write_bytes(MAP.encode("utf-16"))
    (where / "huge.map").write_text(("." * 2049 + "\n") * 3)
    (where / "random.npz").write_bytes(np.random.default_rng(5).bytes(2000))
    np.savez(where / "colours.npz", format="igrl-params", version=1, theta=np.zeros((1, 2, 256, 4)),
             colours=[0, 5], meta="{}")
    save(where / "yellow.npz", PolicyTables(np.zeros((1, 1, 256, 4)), [0], {}))
    (where / "no-agents.toml").write_text(NO_AGENTS_CURRICULUM)
    (where / "zero-agents.toml").write_text(ZERO_AGENTS_CURRICULUM)
    (where / "done").mkdir()
    (where / "done" / "results.json").write_text("{}")


# (id, arguments, what the message must say): the file or option, and what is accepted
CASES = [
    # output paths
    ("out-is-a-directory", ("train", "--ticks", "1000", "--out", "dir"), ["--out dir", "is a directory"]),
    ("out-under-a-file", ("train", "--ticks", "1000", "--out", "file.txt/p.npz"),
     ["--out file.txt/p.npz", "file.txt is a file, not a directory"]),
    ("out-empty", ("train", "--ticks", "1000", "--out", ""), ["--out", "empty path", "give a file name"]),
    ("out-on-proc", ("train", "--ticks", "1000", "--out", "/proc/igrl/p.npz"),
     ["--out /proc/igrl/p.npz", "give a path in a directory you can write"]),
    ("out-on-sys", ("train", "--ticks", "1000", "--out", "/sys/p.npz"),
     ["--out /sys/p.npz", "cannot write", "give a path in a directory"]),
    ("curve-out-is-a-directory", (*TRAIN, "--curve-out", "dir"), ["--curve-out dir", "is a directory"]),
    ("curve-out-is-out", (*TRAIN, "--curve-out", "p.npz"), ["--curve-out and --out name the same file"]),
    ("run-out-is-a-directory", ("run", "--ticks", "100", "--out", "dir"), ["--out dir", "is a directory"]),
    # ranges that make no sense
    ("ticks-0", ("train", "--ticks", "0", "--out", "p.npz"), ["--ticks", "at least 1, got 0"]),
    ("ticks-negative", ("train", "--ticks", "-5", "--out", "p.npz"), ["--ticks", "at least 1, got -5"]),
    ("try-ticks-0", (*TRAIN, "--try-ticks", "0"), ["--try-ticks", "at least 1, got 0"]),
    ("try-ticks-negative", (*TRAIN, "--try-ticks", "-3"), ["--try-ticks", "at least 1, got -3"]),
    ("ticks-not-whole-tries", ("train", "--ticks", "150", "--try-ticks", "100", "--out", "p.npz"),
     ["--ticks 150", "whole number of tries of 100"]),
    ("agents-0", (*TRAIN, "--agents", "0"), ["--agents", "at least 1, got 0"]),
    ("cubes-negative", (*TRAIN, "--cubes", "-2"), ["--cubes", "at least 0, got -2"]),
    ("alpha-nan", (*TRAIN, "--alpha", "nan"), ["--alpha", "finite number in [0, 1e+06]", "nan"]),
    ("alpha-1e308", (*TRAIN, "--alpha", "1e308"), ["--alpha", "finite number in [0, 1e+06]"]),
    ("alpha-inf", (*TRAIN, "--alpha", "inf"), ["--alpha", "finite number"]),
    ("beta-1", (*TRAIN, "--beta", "1"), ["--beta", "[0, 1)"]),
    ("fusion-reward-nan", (*TRAIN, "--fusion-reward", "nan"), ["--fusion-reward", "finite number"]),
    ("respawn-delay-negative", (*TRAIN, "--respawn-delay", "-1"), ["--respawn-delay", "0..1000000"]),
    ("window-0", (*TRAIN, "--window", "0"), ["--window", "at least 1"]),
    ("window-longer-than-the-run", (*TRAIN, "--window", "5000"), ["--window 5000", "longer than the run"]),
    ("batch-0", (*TRAIN, "--batch", "0"), ["--batch", "at least 1"]),
    ("seed-negative", (*TRAIN, "--seed", "-1"), ["--seed", "0..18446744073709551615"]),
    ("seed-past-64-bits", (*TRAIN, "--seed", str(2**64)), ["--seed", "0..18446744073709551615"]),
    ("seed-not-a-number", (*TRAIN, "--seed", "one"), ["--seed", "expected an integer, got 'one'"]),
    ("checkpoint-every-0", (*TRAIN, "--checkpoint-every", "0"), ["--checkpoint-every", "at least 1"]),
    ("batch-with-replica", (*TRAIN, "--batch", "4", "--replica", "2"), ["--batch", "--replica"]),
    ("then-ticks-without-curriculum", (*TRAIN, "--then-ticks", "100"), ["--then-ticks", "--curriculum"]),
    ("objects-do-not-fit", (*TRAIN, "--size", "3", "--agents", "8", "--cubes", "2"), ["do not fit a 3x3 grid"]),
    ("unknown-learner", (*TRAIN, "--learner", "sarsa"), ["unknown learner 'sarsa'", "olpomdp"]),
    ("frozen-without-start", (*TRAIN, "--learner", "frozen"), ["--learner frozen", "--start"]),
    ("learner-config-not-json", (*TRAIN, "--learner-config", "{alpha: 1}"), ["--learner-config", "not JSON"]),
    ("learner-config-bad-alpha", (*TRAIN, "--learner-config", '{"alpha": -1}'), ["alpha must lie in [0, 1e6]"]),
    ("run-ticks-0", ("run", "--ticks", "0", "--out", "p.npz"), ["--ticks", "at least 1"]),
    ("run-deadline-0", ("run", "--ticks", "100", "--deadline", "0", "--out", "p.npz"), ["--deadline", "[0.001"]),
    ("run-bad-run-id", ("run", "--ticks", "100", "--run-id", "a/b", "--out", "p.npz"), ["--run-id", "a/b"]),
    ("evaluate-ticks-0", ("evaluate", "--random", "--ticks", "0"), ["--ticks", "at least 1, got 0"]),
    ("evaluate-ticks-negative", ("evaluate", "--random", "--ticks", "-5"), ["--ticks", "at least 1, got -5"]),
    ("evaluate-series-0", ("evaluate", "--random", "--series", "0"), ["--series", "at least 1"]),
    ("evaluate-no-policy", ("evaluate",), ["--params", "--random"]),
    ("evaluate-two-policies", ("evaluate", "--random", "--params", "yellow.npz"), ["--params", "--random"]),
    ("evaluate-random-and-heuristic", ("evaluate", "--random", "--heuristic"), ["--random", "--heuristic"]),
    ("evaluate-objects-do-not-fit", ("evaluate", "--random", "--size", "3", "--agents", "9"), ["do not fit"]),
    # files
    ("map-is-a-directory", ("perceive", "dir"), ["dir: is a directory, not a map file"]),
    ("map-unreadable", ("perceive", "/proc/self/mem"), ["/proc/self/mem: cannot be read"]),
    ("map-missing", ("step", "nothere.map", "--actions", "E"), ["nothere.map: no such map file"]),
    ("map-binary", ("perceive", "bin.map"), ["bin.map:1:2:", "not UTF-8 text (byte 0x9f)", ". Y B y b"]),
    ("map-utf16", ("step", "u16.map", "--actions", "E,W"), ["u16.map:1:1:", "not UTF-8 text"]),
    ("map-bad-character", ("perceive", "-"), ["<stdin>:2:4: unknown character 'z'", ". Y B y b"]),
    ("step-bad-action", ("step", "m.map", "--actions", "E,X"), ["--actions 'E,X'", "unknown action 'X'", "N, E"]),
    ("step-action-count", ("step", "m.map", "--actions", "E"), ["2 agents but 1 actions"]),
    ("perceive-has-no-seed", ("perceive", "m.map", "--seed", "3"),
     ["igrl perceive: error: unrecognized arguments: --seed", "see igrl perceive --help"]),
    ("run-unknown-option", ("run", "--batch", "4", "--out", "o.npz", "--bogus", "1"),
     ["igrl run: error: unrecognized arguments: --bogus 1 (see igrl run --help)"]),
    ("params-random-bytes", ("evaluate", "--params", "random.npz"), ["random.npz: not an igrl parameter file"]),
    ("params-colour-5", ("evaluate", "--params", "colours.npz"),
     ["colours.npz", "colours are 0 (yellow) or 1 (blue), got [0, 5]"]),
    ("params-without-blue", ("evaluate", "--params", "yellow.npz"),
     ["yellow.npz", "no learned blue agent to copy", "none blue"]),
    ("params-is-a-directory", ("evaluate", "--params", "dir"), ["dir: is a directory"]),
    ("params-missing", ("evaluate", "--params", "nothere.npz"), ["nothere.npz: no such file"]),
    ("start-without-blue", (*TRAIN, "--start", "yellow.npz"), ["yellow.npz", "no learned blue agent"]),
    ("start-random-bytes", (*TRAIN, "--start", "random.npz"), ["random.npz: not an igrl parameter file"]),
    ("resume-missing", (*TRAIN, "--resume", "nothere.npz"), ["nothere.npz: no such file"]),
    ("resume-random-bytes", (*TRAIN, "--resume", "random.npz"), ["random.npz: not an igrl parameter file"]),
    ("resume-finished-tables", (*TRAIN, "--resume", "yellow.npz"), ["--resume yellow.npz", "not the checkpoint"]),
    ("curriculum-map-without-agents", ("train", "--curriculum", "no-agents.toml", "--out", "p.npz"),
     ["no-agents.toml:1: experiment 1", "no agent"]),
    ("curriculum-zero-agents", ("train", "--curriculum", "zero-agents.toml", "--out", "p.npz"),
     ["zero-agents.toml:1: experiment 1", "'agents' must be an integer >= 1"]),
    ("curriculum-missing", ("train", "--curriculum", "nothere", "--out", "p.npz"), ["nothere: no such curriculum"]),
    ("curriculum-is-a-directory", ("train", "--curriculum", "dir", "--out", "p.npz"), ["dir: is a directory"]),
    # the services by hand
    ("world-cubes-do-not-fit", ("world", "--cubes", "100", "--width", "5", "--height", "5"),
     ["100 cubes do not fit the inner cells of 5x5"]),
    ("world-bad-endpoint", ("world", "--listen", "foo"), ["--listen", "PROTOCOL/HOST:PORT"]),
    ("worker-bad-colour", ("worker", "--colour", "red"), ["--colour", "yellow or blue, got 'red'"]),
    ("worker-random-bytes", ("worker", "--colour", "yellow", "--params", "random.npz"),
     ["random.npz: not an igrl parameter file"]),
    ("worker-unknown-learner", ("worker", "--colour", "blue", "--learner", "sarsa"), ["unknown learner 'sarsa'"]),
    ("worker-checkpoint-on-proc", ("worker", "--colour", "blue", "--checkpoint", "/proc/x/{agent}.npz"),
     ["--checkpoint /proc/x/0.npz"]),
    ("attach-two-starts", ("attach", "main", "--colour", "yellow", "--params", "yellow.npz", "--copy-from", "0"),
     ["--params", "--copy-from"]),
    ("watch-bad-run-id", ("watch", "a b"), ["RUN", "a run id is"]),
    # experiments
    ("experiment-alphas-not-numbers", ("experiment", "table2", "--quick", "--alphas", "xyz", "--out", "e"),
     ["--alphas 'xyz'"]),
    ("experiment-out-holds-results", ("experiment", "fig2", "--quick", "--out", "done"),
     ["--out done", "results of an earlier run", "another --out"]),
    ("experiment-out-under-a-file", ("experiment", "table2", "--quick", "--out", "file.txt/e"),
     ["--out file.txt/e", "file.txt is a file, not a directory"]),
    ("experiment-with-auto-elsewhere", ("experiment", "fig3", "--quick", "--with-auto", "--out", "e"),
     ["--with-auto adds a grid to table2 and a curve to fig2, not to fig3"]),
    ("experiment-beta-of-one", ("experiment", "tune", "--quick", "--betas", "0.5,1", "--out", "e"),
     ["--betas '0.5,1'", "every value must lie in [0, 1)"]),
    ("evaluate-grid-too-tall", ("evaluate", "--random", "--width", "5", "--height", "3000"),
     ["--width 5 --height 3000: the grid is 5x3000", "at most 2048 cells a side"]),
    ("experiment-shard-0", ("experiment", "table2", "--quick", "--shard", "0/3", "--out", "e"),
     ["--shard", "'0/3': K/N with 1 <= K <= N"]),
    ("experiment-shard-past-its-count", ("experiment", "table2", "--quick", "--shard", "4/3", "--out", "e"),
     ["--shard", "'4/3': K/N with 1 <= K <= N"]),
    ("experiment-seeds-repeated", ("experiment", "table2", "--quick", "--seeds", "1,2,1", "--out", "e"),
     ["--seeds '1,2,1'", "distinct seeds"]),
    ("experiment-try-ticks-not-whole-curves", ("experiment", "fig3", "--quick", "--try-ticks", "32", "--out", "e"),
     ["--try-ticks 32 must divide 4000 and 2000"]),  # it divides the 8x8 learning, not the curves
    ("then-ticks-not-whole-tries", ("train", "--curriculum", "paper", "--then-ticks", "1500", "--out", "p.npz"),
     ["--then-ticks 1500 is not a whole number of tries of 1000"]),
    # sizes
    ("evaluate-10-million-series", ("evaluate", "--random", "--series", "10000000", "--ticks", "10"),
     ["GB", "10,000,000 worlds", "lower --series", "--max-memory"]),
    ("train-a-million-worlds", (*TRAIN, "--batch", "1000000"), ["GB", "1,000,000 worlds", "lower --batch"]),
    ("train-grid-10000", (*TRAIN, "--size", "10000"), ["--size 10000", "at most 2048 cells a side"]),
    ("train-grid-wide", (*TRAIN, "--width", "5000", "--height", "3"), ["--width 5000", "at most 2048"]),
    ("evaluate-grid-3000", ("evaluate", "--random", "--size", "3000"), ["--size 3000", "at most 2048"]),
    ("map-past-the-maximum", ("perceive", "huge.map"), ["huge.map", "2049x3", "at most 2048"]),
]
STDIN = {"map-bad-character": "......\n.Yyz..\n......\n"}
# The cases issue 5 lists run as subprocesses, as a user would meet them; the others through
# orchestrator.cli.main in this process (the same code after the interpreter's start, at a
# hundredth of the cost).
AS_SUBPROCESS = {
    "out-is-a-directory", "out-under-a-file", "out-empty", "out-on-proc", "curve-out-is-a-directory",
    "run-out-is-a-directory", "ticks-0", "try-ticks-0", "agents-0", "cubes-negative", "alpha-nan",
    "evaluate-ticks-0", "map-is-a-directory", "map-unreadable", "map-utf16", "params-random-bytes",
    "params-without-blue", "curriculum-map-without-agents", "evaluate-10-million-series", "train-grid-10000",
}
BEFORE_ANY_WORK = 20.0  # seconds: generous for a loaded machine; the work refused would take minutes


def snapshot(where: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(where)): (p.stat().st_size, p.stat().st_mtime_ns) for p in where.rglob("*")}


@pytest.fixture(scope="module")
def subprocess_outcomes(tmp_path_factory):
    """The subprocess cases at once, two at a time: {case: (status, stdout, stderr, seconds, files before, after)}."""
    root = tmp_path_factory.mktemp("refusals")

    def one(case):
        name, args, _ = case
        where = root / name
        where.mkdir()
        inputs(where)
        before = snapshot(where)
        began = time.monotonic()
        proc = subprocess.run([str(IGRL), *args], cwd=where, capture_output=True, text=True, timeout=120,
                              input=STDIN.get(name, ""))
        return name, (proc.returncode, proc.stdout, proc.stderr, time.monotonic() - began, before, snapshot(where))

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(one, [c for c in CASES if c[0] in AS_SUBPROCESS]))


def in_process(name, args, tmp_path, monkeypatch, capsys):
    from orchestrator.cli import main

    inputs(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("sys.stdin", io.StringIO(STDIN.get(name, "")))
    before = snapshot(tmp_path)
    began = time.monotonic()
    try:
        status = main(list(args))
    except SystemExit as exit:
        status = exit.code
    seconds = time.monotonic() - began
    captured = capsys.readouterr()
    return status, captured.out, captured.err, seconds, before, snapshot(tmp_path)


@pytest.mark.parametrize("name, args, says", CASES, ids=[c[0] for c in CASES])
def test_a_mistake_is_refused_clearly_before_any_work(name, args, says, request, tmp_path, monkeypatch, capsys):
    if name in AS_SUBPROCESS:
        status, out, err, seconds, before, after = request.getfixturevalue("subprocess_outcomes")[name]
    else:
        status, out, err, seconds, before, after = in_process(name, args, tmp_path, monkeypatch, capsys)
    assert status == 2, (status, err)
    assert "Traceback" not in err, err
    message = err.rstrip("\n")
    assert message and "\n" not in message, f"not one line: {err!r}"
    assert message.startswith("igrl"), message
    for words in says:
        assert words in message, f"{words!r} not in {message!r}"
    assert out == "", out
    assert after == before, f"files written or changed: {set(after) ^ set(before) or 'contents'}"
    assert seconds < BEFORE_ANY_WORK, f"refused only after {seconds:.1f} s"


def test_every_subprocess_case_is_a_case():
    assert AS_SUBPROCESS <= {c[0] for c in CASES}


def test_help_shows_every_default():
    """Every option with a default says it in --help (0 included, which is falsy), once."""
    from orchestrator.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        formatter = sub._get_formatter()
        for action in sub._actions:
            if action.option_strings and action.default not in (None, False, "==SUPPRESS==") and action.help:
                text = formatter._expand_help(action)
                assert text.count("default") == 1, f"igrl {name} --help, {action.option_strings[0]}: {text!r}"
    train = " ".join(commands["train"].format_help().split())
    assert "(default: 0)" in train and "(default 32)" in train


def test_experiment_help_says_what_each_experiment_does_its_budget_and_time():
    from orchestrator.cli import build_parser
    from orchestrator.commands.experiment import NAMES

    text = build_parser()._subparsers._group_actions[0].choices["experiment"].format_help()
    about = text[text.index("experiments (budgets per seed"):]
    for name in NAMES:
        assert f"\n  {name}  " in about, name
    assert about.count(" s.") == 5 and "not comparable with the" in about  # a time for each but replot; --quick


def test_an_option_named_like_the_dispatch_does_not_replace_it(monkeypatch):
    """igrl world --run RUN and igrl worker --run RUN: the run id is not taken for the command."""
    from orchestrator import cli
    from world_service import command as world_command

    seen = {}
    monkeypatch.setattr(world_command, "run_world", lambda config: seen.setdefault("run", config.run) and 0)
    assert cli.main(["world", "--run", "r7", "--listen", "tcp/127.0.0.1:0"]) == 0
    assert seen == {"run": "r7"}
