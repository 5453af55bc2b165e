"""The same run in both runtimes: in-process (the oracle) and multi-process over zenoh give
the same fusions at the same ticks and bit-identical final parameters, with a fixed roster,
with agents joining mid-run by cloning, and with junk on the wire."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from agent_worker import params
from agent_worker.registry import LearnerSpec
from orchestrator.curriculum import Curriculum, Experiment, load_curriculum
from orchestrator.inprocess import InProcessRuntime
from orchestrator.journal import Journal
from orchestrator.launch import Child, Processes, kill
from orchestrator.runtime import in_process
from orchestrator.training import RunConfig, run_curriculum, train_in_process
from orchestrator.zenoh_runtime import ProcessDied, ZenohRuntime
from protocol.seeds import world_seeds
from protocol.session import free_loopback_endpoint
from tests.helpers import workers_ends
from tests.runtime.conftest import run_with_an_attach
from world_service.maps import parse_map
from world_service.rules import Rules, alternating_colours

SEED = 11
ONE_PUSH = "......\n.YybB.\n......\n"


def short_paper(scale: int = 25) -> Curriculum:
    """The paper curriculum with 1/scale of its tries."""
    return Curriculum(tuple(replace(e, tries=max(1, e.tries // scale)) for e in load_curriculum("paper").experiments))


def grown(curriculum: Curriculum, agents: int, cubes: int, tries: int) -> Curriculum:
    experiment = Experiment(50, tries, 10, 10, None, f"grown to {agents}", alternating_colours(agents),
                            alternating_colours(cubes))
    return Curriculum(curriculum.experiments + (experiment,))


def zenoh_run(config: RunConfig, run_dir: Path, run: str, local_link: bool = True):
    """The run over processes; every worker said it played over the link (or over zenoh alone)."""
    runtime = ZenohRuntime(run, config.seed, config.rules, run_dir, free_loopback_endpoint(), batch=config.batch,
                           local_link=local_link)
    try:
        result = run_curriculum(config, runtime)
    finally:
        runtime.close()
    ends = workers_ends(run_dir)
    assert ends and all(("over the local link," if local_link else "over zenoh,") in line for line in ends), ends
    return result


def assert_same(a, b) -> None:
    assert np.array_equal(a.tables.theta, b.tables.theta)
    assert [e.mean for e in a.curve.efficiency] == [e.mean for e in b.curve.efficiency]
    assert a.tables.meta["agents"] == b.tables.meta["agents"]


@pytest.mark.parametrize("learner, batch, rules, local_link", [
    pytest.param(LearnerSpec("olpomdp", {"alpha": 0.3, "beta": 0.8}), 1, Rules(), True, marks=pytest.mark.slow),
    (LearnerSpec("qlearning"), 1, Rules(), True),
    (LearnerSpec("olpomdp"), 5, Rules(fusion_needs_both_agent_colours=False, fusion_reward=2.5, respawn_delay=2), True),
    (LearnerSpec("olpomdp"), 3, Rules(), False)])
def test_a_fixed_roster_gives_the_in_process_trajectory(tmp_path, learner, batch, rules, local_link):
    """Over the local link (igrl's default) and over zenoh alone (`--no-local-link`)."""
    config = RunConfig(short_paper(), seed=SEED, batch=batch, learner=learner, window=200, rules=rules)
    inprocess = train_in_process(config)
    assert np.abs(inprocess.tables.theta).sum() > 0 and sum(e.mean for e in inprocess.curve.efficiency) > 0
    assert_same(inprocess, zenoh_run(config, tmp_path, "fixed", local_link))


@pytest.mark.parametrize("batch", [pytest.param(1, marks=pytest.mark.slow), 4])
def test_agents_joining_mid_run_by_cloning_give_the_in_process_trajectory(tmp_path, batch):
    config = RunConfig(grown(short_paper(), 6, 4, 6), seed=SEED + 1, batch=batch, window=100)
    inprocess = train_in_process(config)
    multiprocess = zenoh_run(config, tmp_path, "grown")
    assert_same(inprocess, multiprocess)
    lineage = [a["lineage"] for a in multiprocess.tables.meta["agents"]]
    assert [x.get("cloned_from") for x in lineage] == [None, None, 0, 1, 0, 1]
    first = multiprocess.tables.meta["experiments"][-1]["first_tick"]
    assert {x["at_tick"] for x in lineage[2:]} == {first}


def test_an_agent_removed_between_tries_exits_and_is_no_death_and_the_runs_agree(tmp_path):
    """`Runtime.remove_agent` over processes: the agent's worker exits, is no longer watched, and
    the next tries give what the in-process runtime gives."""
    seeds = world_seeds(SEED + 2, 2)
    learner = LearnerSpec("olpomdp")
    inprocess = InProcessRuntime(seeds)
    overzenoh = ZenohRuntime("removed", SEED + 2, Rules(), tmp_path, free_loopback_endpoint(), batch=2)
    try:
        played = []
        for runtime in (inprocess, overzenoh):
            runtime.configure(8, 8, [0, 1])
            for colour in (0, 1, 0):
                runtime.add_agent(colour, learner)
            fusions = [runtime.run_try(100, None)]
            runtime.remove_agent(1)
            assert runtime.agents == {0: 0, 2: 0}
            fusions += [runtime.run_try(100, None), runtime.run_try(100, None)]
            played.append((np.concatenate(fusions, axis=1), runtime.params(0), runtime.params(2)))
        (a, *a_tables), (b, *b_tables) = played
        assert np.array_equal(a, b) and all(np.array_equal(x, y) for x, y in zip(a_tables, b_tables))
        overzenoh.check_processes()  # the removed worker's exit is no death
    finally:
        inprocess.close()
        overzenoh.close()
    events = [(e["event"], e.get("agent")) for e in Journal(tmp_path / "journal.jsonl").read()]
    assert ("detached", 1) in events and "died" not in [e for e, _ in events]


@pytest.mark.parametrize("batch", [pytest.param(1, marks=pytest.mark.slow), 3])
def test_junk_during_a_run_leaves_its_trajectory_unchanged(tmp_path, batch):
    config = RunConfig(short_paper(50), seed=SEED + 2, batch=batch, window=100)
    endpoint = free_loopback_endpoint()
    runtime = ZenohRuntime("sprayed", config.seed, config.rules, tmp_path, endpoint, batch=batch)
    sprayer = subprocess.Popen([sys.executable, "-m", "tests.runtime.junk", "sprayed", endpoint, "4"],
                               stdout=subprocess.PIPE, text=True,  # a peer of the run: it knows the secret
                               env={**os.environ, "IGRL_SECRET": runtime.secret})
    try:
        multiprocess = run_curriculum(config, runtime)
        rejected = runtime.control("status")["rejections"]
    finally:
        sent = int(sprayer.communicate(timeout=30)[0].split()[-1])
        runtime.close()
    assert sent > 5000 and sum(rejected.values()) > 1000
    assert_same(train_in_process(config), multiprocess)


def test_tables_read_after_a_try_have_learned_from_its_last_tick(tmp_path):
    """The runtime asks the world to flush before it reads a policy: the reward of a fusion on a
    try's last tick is learned from in the tables read right after, as in-process (where the
    next tick would have brought it)."""
    towards = np.zeros((2, 256, 4))
    towards[..., 0] = 30.0  # a' = 0 in the turned frame: toward the other agent, for certain
    read = []
    for runtime in (in_process(SEED, 2, 0, Rules()),
                    ZenohRuntime("flushed", SEED, Rules(), tmp_path, free_loopback_endpoint(), batch=2)):
        try:
            runtime.configure(6, 3, [0, 1])
            agents = [runtime.add_agent(c, LearnerSpec("olpomdp"), towards) for c in (0, 1)]
            assert runtime.run_try(1, parse_map(ONE_PUSH)).tolist() == [[1], [1]]  # a fusion on its only tick
            read.append([runtime.params(a) for a in agents])
        finally:
            runtime.close()
    assert all(np.array_equal(a, b) for a, b in zip(*read))
    assert not any(np.array_equal(t, towards) for t in read[1])  # the reward 5 was learned from


def test_a_process_that_died_is_shown_by_the_last_twelve_lines_of_its_log(tmp_path):
    """Where a failure's cause is: a traceback ends a log, it does not start it."""
    log = tmp_path / "agent.log"
    log.write_text("".join(f"acted {i}\n" for i in range(30)) + "Traceback (most recent call last):\nValueError: why\n")
    died = ProcessDied(Child("agent-x-0", None, log), 1)
    assert str(died).splitlines() == ["agent-x-0 exited with status 1:", *[f"acted {i}" for i in range(20, 30)],
                                      "Traceback (most recent call last):", "ValueError: why"]


def test_a_child_that_ignores_sigterm_is_killed_once_the_grace_is_over(tmp_path):
    """Processes.close: SIGTERM, `grace` seconds, then SIGKILL: no process of a run outlives it."""
    (tmp_path / "stubborn.py").write_text("import signal, time\nsignal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
                                          "print('ready', flush=True)\ntime.sleep(120)\n")
    processes = Processes(tmp_path / "logs")
    child = processes.start("stubborn", "stubborn", [], {"PYTHONPATH": str(tmp_path)})
    due = time.monotonic() + 30
    while "ready" not in child.log.read_text() and time.monotonic() < due:
        time.sleep(0.05)
    began = time.monotonic()
    try:
        processes.close(grace=0.5)
        assert child.process.poll() == -9 and time.monotonic() - began < 10
    finally:
        if child.process.poll() is None:  # not killed: do it here, then fail
            kill(child)


def test_a_child_started_again_under_its_name_adds_to_its_log(tmp_path):
    """Processes.start: a restarted world (or worker) writes after what its earlier life wrote,
    so that the log of a run that restarted holds every life of the process."""
    (tmp_path / "speaker.py").write_text("import sys\nprint('life', sys.argv[1], flush=True)\n")
    processes = Processes(tmp_path / "logs")
    for life in ("one", "two"):
        child = processes.start("speaker", "speaker", [life], {"PYTHONPATH": str(tmp_path)})
        assert child.process.wait(30) == 0
    assert child.log.read_text().splitlines() == ["life one", "life two"]


def test_kill_9_of_a_worker_mid_run_is_noticed_at_once(tmp_path):
    """The runtime watches its processes: the next request after a kill raises ProcessDied
    naming the worker (within a second, not at the end of a long try), and the killed
    agent's last checkpoint loads."""
    runtime = ZenohRuntime("killed", SEED, RunConfig(short_paper()).rules, tmp_path, free_loopback_endpoint(),
                           checkpoint_every=50)
    try:
        runtime.configure(8, 8, [0, 1])
        agents = [runtime.add_agent(c, LearnerSpec("olpomdp")) for c in (0, 1, 1)]
        for _ in range(3):
            runtime.run_try(50, None)
        victim = runtime._workers[agents[1]]
        victim.process.kill()
        began = time.monotonic()
        with pytest.raises(ProcessDied, match="agent-killed-1 was killed by signal 9") as died:
            runtime.run_try(100_000, None)  # far longer than the test: the death ends it
        assert died.value.child is victim and time.monotonic() - began < 5
        saved = params.load(tmp_path / "agents" / f"agent-{agents[1]}.npz")
        assert saved.meta["ticks_acted"] >= 100
    finally:
        runtime.close()


def test_igrl_run_and_igrl_train_write_the_same_parameters(tmp_path):
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=6\ntries=40\nmap='''\n......\n.YybB.\n......\n'''\n"
                          "[[experiment]]\nticks=50\ntries=4\nrandom={width=8,height=8}\nagents=4\ncubes=2\n")
    igrl = Path(sys.executable).with_name("igrl")
    common = ["--curriculum", str(curriculum), "--seed", "5", "--quiet", "--batch", "3", "--world", "2"]
    subprocess.run([str(igrl), "train", *common, "--out", str(tmp_path / "train.npz")], check=True)
    subprocess.run([str(igrl), "run", *common, "--out", str(tmp_path / "run.npz"), "--run-id", "cli",
                    "--listen", free_loopback_endpoint()], check=True, capture_output=True)
    a, b = params.load(tmp_path / "train.npz"), params.load(tmp_path / "run.npz")
    assert a.theta.shape == (3, 4, 256, 4) and np.array_equal(a.theta, b.theta)
    assert not np.array_equal(a.theta[0], a.theta[1])  # three worlds, three trajectories
    assert a.meta["world_seeds"] == b.meta["world_seeds"] == world_seeds(5, 3, 2).tolist()  # worlds 2, 3 and 4
    assert sorted(p.name for p in (tmp_path / "run.npz.run" / "agents").iterdir()) == [
        f"agent-{i}.npz" for i in range(4)]


@pytest.mark.parametrize("maps, randoms", [(100, 40), pytest.param(400, 144, marks=pytest.mark.slow)],
                         ids=["2600-ticks", "9600-ticks"])
def test_ctrl_c_of_igrl_run_saves_everything_and_resume_finishes_the_same_run(tmp_path, maps, randoms):
    curriculum, total = tmp_path / "c.toml", 6 * maps + 50 * randoms
    curriculum.write_text(f"[[experiment]]\nticks=6\ntries={maps}\nmap='''\n......\n.YybB.\n......\n'''\n"
                          f"[[experiment]]\nticks=50\ntries={randoms}\nrandom={{width=8,height=8}}\n")
    igrl = str(Path(sys.executable).with_name("igrl"))
    job = ["--curriculum", str(curriculum), "--seed", "8", "--checkpoint-every", "300", "--batch", "2"]
    out = tmp_path / "run.npz"
    command = [igrl, "run", *job, "--out", str(out), "--run-id", "ctrlc", "--listen", free_loopback_endpoint()]
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stderr:  # wait until the run is under way
        lines.append(line)
        if "attach more agents" in line:
            break
    deadline = time.monotonic() + 60  # then for its first checkpoint: 300 of its ticks
    while not out.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(subprocess.signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(60) == 130, "".join(lines) + rest
    assert "interrupted at tick" in rest and "--resume" in rest and "Traceback" not in rest
    checkpoint = params.load(out)
    assert checkpoint.meta["complete"] is False and 0 < checkpoint.meta["ticks"] < total
    workers = sorted((tmp_path / "run.npz.run" / "agents").iterdir())
    assert [p.name for p in workers] == ["agent-0.npz", "agent-1.npz"]
    resumed = subprocess.run([*command[:-2], "--listen", free_loopback_endpoint(), "--resume", str(out)],
                             capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    subprocess.run([igrl, "train", *job, "--out", str(tmp_path / "train.npz"), "--quiet"],
                   check=True)
    finished, oracle = params.load(out), params.load(tmp_path / "train.npz")
    assert finished.meta["complete"] and np.array_equal(finished.theta, oracle.theta)


@pytest.mark.slow  # held fast by test_admission (an orchestrated world attaches at a try's start), test_world_rules
# (a map places the agents the world has) and test_replay (the journal's hand attach)
def test_igrl_attach_joins_an_orchestrated_run_mid_curriculum(tmp_path):
    """A worker attached by hand to `igrl run`, while maps are played: the map places the
    agents it has, the new one plays from a random cell, and the run ends with its table too."""
    curriculum = tmp_path / "c.toml"
    curriculum.write_text("[[experiment]]\nticks=6\ntries=3000\nmap='''\n......\n.YybB.\n......\n'''\n")
    out = tmp_path / "run.npz"
    _, attach = run_with_an_attach(["--curriculum", str(curriculum), "--seed", "3"], "attached", out,
                                   ["--colour", "yellow", "--copy-from", "0",
                                    "--checkpoint", str(tmp_path / "extra.npz")],
                                   timeout=120)
    assert attach.returncode == 0 and "stopped by the world" in attach.stderr, attach.stderr
    final = params.load(out)  # the attached agent may have come before or after the run's blue one
    assert sorted(final.colours.tolist()) == [0, 0, 1] and len(final.meta["agents"]) == 3
    extra = params.load(tmp_path / "extra.npz")
    assert extra.meta["ticks_acted"] > 0 and extra.meta["agents"][0]["lineage"]["cloned_from"] == 0
    journal = Journal(tmp_path / "run.npz.run" / "journal.jsonl").read()
    by_hand = [e for e in journal if e.get("by") == "hand"]
    assert [e["event"] for e in by_hand][:1] == ["attached"] and by_hand[0]["colour"] == 0
    assert all(e["tick"] >= 0 for e in by_hand)
