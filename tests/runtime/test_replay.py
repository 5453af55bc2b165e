"""`igrl replay` of a run that an agent joined by hand (`igrl attach --copy-from`, at whatever tick
it got in), and of one it left again (killed in the middle of a try), ends with the run's
parameters bit for bit, in-process; the hand agent changed the run (without it the same command
learns other parameters); a folder that is not a run's, or a journal that does not fit its run,
is refused with one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from orchestrator.journal import Journal
from protocol.session import free_loopback_endpoint
from tests.runtime.conftest import run_with_an_attach

IGRL = str(Path(sys.executable).with_name("igrl"))
CURRICULUM = ("[[experiment]]\nticks=6\ntries=40\nmap='''\n......\n.YybB.\n......\n'''\n"
              "[[experiment]]\nticks=100\ntries=250\nrandom={width=8,height=8}\n"
              "[[experiment]]\nticks=100\ntries=20\nrandom={width=8,height=8}\nagents=4\ncubes=4\n")
SHORT = CURRICULUM.replace("tries=250", "tries=40")  # 6,240 ticks: the attach still lands well before the end


def igrl(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([IGRL, *args], capture_output=True, text=True, timeout=timeout)


def run_with_a_hand_attach(tmp_path: Path, text: str) -> Path:
    """`igrl run` of curriculum `text` with one more agent attached by hand while it plays; returns
    its run folder."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(text)
    _, attach = run_with_an_attach(["--curriculum", str(curriculum), "--seed", "5", "--batch", "2"], "replayed",
                                   tmp_path / "run.npz", ["--colour", "blue", "--copy-from", "0"])
    assert attach.returncode == 0, attach.stderr
    return tmp_path / "run.npz.run"


@pytest.mark.parametrize("curriculum", [SHORT, pytest.param(CURRICULUM, marks=pytest.mark.slow)],
                         ids=["short", "long"])
def test_replay_of_a_run_an_agent_joined_by_hand_ends_with_its_parameters(tmp_path, curriculum):
    run_dir = run_with_a_hand_attach(tmp_path, curriculum)
    (joined,) = [e for e in Journal(run_dir / "journal.jsonl").read() if e["event"] == "attached" and e["by"] == "hand"]
    assert joined["tables"] == f"attached/agent-{joined['agent']}.npz" and joined["lineage"]["cloned_from"] == 0
    run = params.load(tmp_path / "run.npz")
    assert joined["agent"] in [a["id"] for a in run.meta["agents"]]

    replayed = igrl("replay", str(run_dir))
    assert replayed.returncode == 0, replayed.stdout + replayed.stderr
    assert "the same parameters as" in replayed.stdout and "bit for bit" in replayed.stdout
    again = params.load(run_dir / "replay.npz")
    assert np.array_equal(again.theta, run.theta) and again.colours.tolist() == run.colours.tolist()

    alone = igrl("train", "--curriculum", str(tmp_path / "c.toml"), "--seed", "5", "--batch", "2", "--quiet",
                 "--out", str(tmp_path / "alone.npz"))
    assert alone.returncode == 0, alone.stderr
    assert not np.array_equal(params.load(tmp_path / "alone.npz").theta, run.theta)  # the hand agent mattered

    # Without the run's own file there is nothing to compare: status 0, said on the line.
    (tmp_path / "run.npz").rename(tmp_path / "moved.npz")
    alone_replay = igrl("replay", str(run_dir), "--out", str(tmp_path / "again.npz"))
    assert alone_replay.returncode == 0, alone_replay.stdout + alone_replay.stderr
    assert "are not there to compare" in alone_replay.stdout
    assert np.array_equal(params.load(tmp_path / "again.npz").theta, run.theta)

    # An --out that cannot be written is refused before the replay, by its option's name.
    unwritable = igrl("replay", str(run_dir), "--out", str(tmp_path))
    assert unwritable.returncode == 2 and unwritable.stdout == ""
    assert unwritable.stderr.strip() == (f"igrl replay: error: --out {tmp_path}: is a directory; "
                                         "give a file name inside it")

    # A journal whose hand attach comes at a tick the run never reaches does not fit the run.
    journal = run_dir / "journal.jsonl"
    entries = [json.loads(line) for line in journal.read_text().splitlines()]
    for entry in entries:
        if entry is not None and entry.get("by") == "hand" and entry["event"] == "attached":
            entry["tick"] = 10**9
    journal.write_text("".join(json.dumps(e) + "\n" for e in entries))
    refused = igrl("replay", str(run_dir), "--out", str(tmp_path / "other.npz"))
    assert refused.returncode == 2 and "never reached" in refused.stderr and "\n" not in refused.stderr.strip()


@pytest.mark.parametrize("how", ["killed", "stopped"])
def test_replay_of_a_run_a_hand_agent_left_in_the_middle_of_a_try_ends_with_its_parameters(tmp_path, how):
    """Killed, the hand agent leaves (its worker gone); stopped (SIGSTOP), it misses three
    deadlines in a row, standing in the world without acting, and is detached."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text(CURRICULUM.replace("tries=250", "tries=120"))
    out, endpoint = tmp_path / "run.npz", free_loopback_endpoint()
    run = subprocess.Popen([IGRL, "run", "--curriculum", str(curriculum), "--seed", "6", "--batch", "2", "--out",
                            str(out), "--run-id", "left", "--listen", endpoint, "--deadline", "0.5"],
                           stderr=subprocess.PIPE, text=True)
    attach = None
    journal = Journal(tmp_path / "run.npz.run" / "journal.jsonl")

    def hand(*events: str) -> list[dict]:
        return [e for e in journal.read() if e["event"] in events and e.get("by") == "hand"]

    try:
        for line in run.stderr:
            if "attach more agents" in line:
                break
        attach = subprocess.Popen([IGRL, "attach", "left", "--connect", endpoint, "--secret-file",
                                   f"{out}.run/secret", "--colour", "yellow", "--copy-from", "1"],
                                  stderr=subprocess.DEVNULL)
        due = time.monotonic() + 60
        while not hand("attached"):
            assert time.monotonic() < due and run.poll() is None, "the hand agent never attached"
            time.sleep(0.05)
        time.sleep(1.0)  # it plays a while: hundreds of ticks
        os.kill(attach.pid, signal.SIGKILL if how == "killed" else signal.SIGSTOP)
        while how == "stopped" and not hand("detached"):
            assert time.monotonic() < due and run.poll() is None, "the stopped hand agent was never detached"
            time.sleep(0.05)
        os.kill(attach.pid, signal.SIGKILL)
        attach.wait()
        rest = run.stderr.read()
        assert run.wait(240) == 0, rest
    finally:
        for process in (attach, run):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
        run.stderr.close()
    (joined,), (left,) = hand("attached"), hand("left", "detached")
    assert left["agent"] == joined["agent"] and joined["tick"] < left["acted"] < left["tick"]
    if how == "killed":
        assert (left["event"], left["reason"]) == ("left", "its worker is gone")
    else:  # three ticks in the world without acting, then out
        assert (left["event"], left["reason"], left["tick"] - left["acted"]) == \
            ("detached", "missed 3 deadlines in a row", 4)
    assert left["agent"] not in [a["id"] for a in params.load(out).meta["agents"]]

    replayed = igrl("replay", str(tmp_path / "run.npz.run"))
    assert replayed.returncode == 0, replayed.stdout + replayed.stderr
    assert "the same parameters as" in replayed.stdout and "bit for bit" in replayed.stdout

    # without its leave, the replay keeps the hand agent to the end: other parameters
    kept = [line for line in journal.path.read_text().splitlines() if json.loads(line)["event"] != left["event"]]
    journal.path.write_text("".join(line + "\n" for line in kept))
    stayed = igrl("replay", str(tmp_path / "run.npz.run"), "--out", str(tmp_path / "stayed.npz"))
    assert stayed.returncode == 1 and "NOT the parameters of" in stayed.stdout


def test_replay_refuses_a_folder_that_is_not_a_runs(tmp_path):
    refused = igrl("replay", str(tmp_path))
    assert refused.returncode == 2 and "no run.json" in refused.stderr
    refused = igrl("replay", str(tmp_path / "nothere"))
    assert refused.returncode == 2 and "no such run folder" in refused.stderr
