"""The world service and agent workers as real processes over zenoh on loopback."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from agent_worker import params
from agent_worker.params import PolicyTables
from protocol import messages as m
from protocol import secret as run_secret
from protocol.keys import Keys
from protocol.provenance import provenance, version
from protocol.session import ANY_LOOPBACK_PORT, open_session
from tests.runtime.conftest import Watcher, start_worker, start_world
from tests.runtime.hand_agent import rejections

ONE_PUSH = "......\n.YybB.\n......\n"


def exits(child, timeout: float = 15.0) -> int:
    child.process.wait(timeout)
    return child.process.returncode


def test_join_play_leave(procs, session, endpoint, tmp_path):
    run = "jpl"
    start_world(procs, run, endpoint)
    watcher = Watcher(session, run)
    watcher.wait_world()
    yellow = start_worker(procs, run, endpoint, "yellow", "y", "--checkpoint", str(tmp_path / "a{agent}.npz"),
                          "--checkpoint-every", "6")
    assert watcher.event("attached").label == "y"
    blue = start_worker(procs, run, endpoint, "blue", "b", "--checkpoint", str(tmp_path / "a{agent}.npz"))
    assert watcher.event("attached").label == "b"
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    result = watcher.control("try", ticks=6, map=ONE_PUSH)
    assert result["ticks"] == 6 and len(result["fusions"]) == 6 * 4 and result["missed"] == 0
    due = time.monotonic() + 10  # yellow checkpoints once it has acted --checkpoint-every ticks, not one later
    while not (tmp_path / "a0.npz").exists() and time.monotonic() < due:
        time.sleep(0.05)
    assert params.load(tmp_path / "a0.npz").meta["ticks_acted"] == 6
    assert not (tmp_path / "a1.npz").exists()  # blue's every 10,000 ticks (the default)
    status = watcher.control("status")
    assert [(a["agent"], a["colour"], a["attached"]) for a in status["agents"]] == [(0, 0, True), (1, 1, True)]
    blue.process.send_signal(signal.SIGTERM)  # the worker leaves: checkpoint, Leave, exit 0
    assert exits(blue) == 0
    assert watcher.event("left").agent == 1
    assert watcher.control("try", ticks=20)["ticks"] == 20  # the world goes on with one agent
    before = watcher.control("status")["rejections"]  # blue's leave may come after its token went: `agent`
    watcher.control("remove", agent=0)  # stopped by the world: it saves and exits, and sends no leave after
    assert exits(yellow) == 0
    assert rejections(watcher, sum(before.values()) + 1, timeout=2.0) == before
    watcher.control("shutdown")
    for agent, colour in ((0, 0), (1, 1)):
        saved = params.load(tmp_path / f"a{agent}.npz")
        assert saved.colours.tolist() == [colour] and saved.meta["agent"] == agent and saved.meta["ticks_acted"] > 0
        assert saved.meta["provenance"]["igrl"] == version() and set(saved.meta["provenance"]) == set(provenance())
    assert "stopped by the world" in (procs.log_dir / "y.log").read_text()


def test_a_worker_joined_by_an_explicit_endpoint_only_plays(procs, endpoint, tmp_path):
    """No orchestrator: the world listens on one endpoint, the worker connects to it."""
    start_world(procs, "direct", endpoint, "--free-run", "50")
    worker = start_worker(procs, "direct", endpoint, "yellow", "w", "--checkpoint", str(tmp_path / "w.npz"),
                          "--checkpoint-every", "100")
    due = time.monotonic() + 30
    while not (tmp_path / "w.npz").exists() and time.monotonic() < due:
        time.sleep(0.1)
    worker.process.send_signal(signal.SIGINT)
    assert exits(worker) == 0
    assert params.load(tmp_path / "w.npz").meta["ticks_acted"] >= 100


def test_attach_mid_run_and_clone_a_learned_policy(procs, session, endpoint, tmp_path):
    """A learned table, frozen in agent 0; `igrl attach --copy-from 0` starts a clone that
    perceives and acts, and whose table equals the source's."""
    run = "clone"
    rng = np.random.default_rng(3)
    learned = tmp_path / "learned.npz"
    params.save(learned, PolicyTables(rng.normal(size=(1, 2, 256, 4)), [0, 1], {}))
    start_world(procs, run, endpoint, "--free-run", "30", "--width", "6", "--height", "6")
    watcher = Watcher(session, run)
    watcher.wait_world()
    for colour in ("yellow", "blue"):
        start_worker(procs, run, endpoint, colour, colour, "--learner", "frozen", "--params", str(learned))
        watcher.event("attached")
    igrl = Path(sys.executable).with_name("igrl")
    clone = subprocess.Popen([str(igrl), "attach", run, "--connect", endpoint, "--colour", "yellow", "--copy-from",
                              "0", "--learner", "frozen", "--checkpoint", str(tmp_path / "clone.npz"),
                              "--checkpoint-every", "20"], stderr=subprocess.PIPE, text=True)
    try:
        assert watcher.event("attached").agent == 2
        due = time.monotonic() + 30
        while not (tmp_path / "clone.npz").exists() and time.monotonic() < due:
            time.sleep(0.1)
        saved = params.load(tmp_path / "clone.npz")
        assert saved.meta["ticks_acted"] >= 20  # it perceives and acts
        assert np.array_equal(saved.theta[0, 0], params.load(learned).theta[0, 0])
        assert saved.meta["agents"][0]["lineage"]["cloned_from"] == 0
    finally:
        clone.send_signal(signal.SIGINT)
        assert clone.wait(15) == 0, clone.stderr.read()
        clone.stderr.close()


THIRD_PARTY = '''
import numpy as np
from agent_worker.learners import TabularPolicy

class AlwaysEast(TabularPolicy):
    """A learner of raw observations that always pushes east."""
    name = "always-east"

    def act(self, observations, tick):
        self.checked(observations)
        return np.ones(self.n, dtype=np.int64)

def make(n, seeds, agent_ids, params, **config):
    return AlwaysEast(np.zeros((n, 1024, 4)) if params is None else params, seeds, agent_ids)
'''


def installed_third_party(site: Path) -> dict:
    """A tiny package installed in `site` (a module and its dist-info with an entry point)."""
    site.mkdir()
    (site / "eastward.py").write_text(THIRD_PARTY)
    info = site / "eastward-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: eastward\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[igrl.learners]\nalways-east = eastward:make\n")
    return {"PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}


def test_a_third_party_learner_and_q_learning_each_as_its_own_process(procs, session, endpoint, tmp_path):
    run = "kinds"
    env = installed_third_party(tmp_path / "site")
    start_world(procs, run, endpoint)
    watcher = Watcher(session, run)
    watcher.wait_world()
    east = start_worker(procs, run, endpoint, "yellow", "east", "--learner", "always-east", env=env)
    watcher.event("attached")
    q = start_worker(procs, run, endpoint, "blue", "q", "--learner", "qlearning",
                     "--learner-config", json.dumps({"alpha": 0.5, "temperature": 0.5}),
                     "--checkpoint", str(tmp_path / "q.npz"))
    watcher.event("attached")
    watcher.control("configure", width=6, height=3, cubes=[0, 1])
    fusions = sum(np.frombuffer(watcher.control("try", ticks=6, map=ONE_PUSH)["fusions"], "<u4").sum()
                  for _ in range(60))
    assert fusions > 0  # yellow always pushes east; blue learns to push west
    watcher.control("shutdown")
    assert exits(east) == 0 and exits(q) == 0
    learned = params.load(tmp_path / "q.npz")
    assert learned.meta["learned_by"] == "qlearning" and np.abs(learned.theta).sum() > 0


def test_kill_9_of_the_world_stops_every_worker_with_its_parameters_saved(procs, session, endpoint, tmp_path):
    run = "noworld"
    world = start_world(procs, run, endpoint, "--free-run", "50")
    watcher = Watcher(session, run)
    watcher.wait_world()
    workers = [start_worker(procs, run, endpoint, c, c, "--checkpoint", str(tmp_path / f"{c}.npz"))
               for c in ("yellow", "blue")]
    for _ in workers:
        watcher.event("attached")
    time.sleep(0.5)
    world.process.kill()
    killed = time.monotonic()
    for worker in workers:
        assert exits(worker, timeout=10) == 1
    assert time.monotonic() - killed < 10
    for c in ("yellow", "blue"):
        assert params.load(tmp_path / f"{c}.npz").meta["ticks_acted"] > 0
        assert "the world service is gone" in (procs.log_dir / f"{c}.log").read_text()


def test_junk_on_every_key_is_rejected_and_counted(procs, session, endpoint):
    """Garbage, wrong versions, types and sizes, wrong tokens, other agents' ids, actions
    out of range or for stale ticks: each rejected and counted by kind, none acted on."""
    run = "junk"
    start_world(procs, run, endpoint)
    watcher = Watcher(session, run)
    watcher.wait_world()
    start_worker(procs, run, endpoint, "yellow", "y", "--learner", "random")
    watcher.event("attached")
    sprayer = procs.start("junk", "tests.runtime.junk", [run, endpoint, "1.0"])
    assert exits(sprayer, 30) == 0
    sent = int((procs.log_dir / "junk.log").read_text().split()[-1])
    assert sent > 2000
    # A stale tick needs the right token: join as an agent of our own and answer a tick never played.
    welcome = m.decode(next(iter(session.get(watcher.keys.join, payload=m.encode(m.JoinRequest(1, "test")),
                                             timeout=5))).ok.payload.to_bytes(), m.Welcome)
    alive = session.liveliness().declare_token(watcher.keys.alive(welcome.agent))
    watcher.event("attached", agent=welcome.agent)
    session.put(watcher.keys.action(welcome.agent), m.encode(m.Action(welcome.agent, 12345, welcome.token, 0)))
    due = time.monotonic() + 20  # the world takes the junk in turn, as fast as it can
    while "stale" not in (rejected := watcher.control("status")["rejections"]) and time.monotonic() < due:
        time.sleep(0.2)
    for kind in m.REJECTION_KINDS:
        assert rejected.get(kind, 0) > 0, (kind, rejected)
    assert sum(rejected.values()) > 1000
    agents = [a["agent"] for a in watcher.control("status")["agents"]]
    assert agents == [0, welcome.agent]  # no junk joined, no junk leave took agent 0 away
    alive.undeclare()
    watcher.control("shutdown")


def test_igrl_watch_shows_metrics_and_the_grid(procs, session, endpoint):
    run = "watched"
    # six cubes fill every inner cell of 5x4: the most a world takes (one more is refused, below)
    start_world(procs, run, endpoint, "--free-run", "40", "--width", "5", "--height", "4", "--cubes", "6")
    watcher = Watcher(session, run)
    watcher.wait_world()
    start_worker(procs, run, endpoint, "yellow", "y")
    watcher.event("attached")
    igrl = str(Path(sys.executable).with_name("igrl"))
    once = subprocess.run([igrl, "watch", run, "--connect", endpoint, "--once"], capture_output=True, text=True,
                          timeout=60)
    assert once.returncode == 0 and "ticks/s, 1 agents" in once.stdout, once.stderr
    grid = subprocess.run([igrl, "watch", run, "--connect", endpoint, "--grid", "--seconds", "3"],
                          capture_output=True, text=True, timeout=60)
    rows = [line for line in grid.stdout.splitlines() if len(line) == 5 and set(line) <= set(".YByb")]
    assert len(rows) >= 4 and any("Y" in r for r in rows), grid.stdout
    assert "\033" not in grid.stdout  # not a terminal: plain letters
    painted = subprocess.run([igrl, "watch", run, "--connect", endpoint, "--grid", "--seconds", "3", "--color",
                              "always"], capture_output=True, text=True, timeout=60)
    assert "\033[1;30;43mY\033[0m" in painted.stdout, painted.stdout  # the yellow agent on a yellow background
    plain = re.sub(r"\033\[[0-9;]*m", "", painted.stdout).splitlines()
    assert sum(len(line) == 5 and set(line) <= set(".YByb") for line in plain) >= 4
    seen: list[float] = []  # the watch switched the view off as it ended
    views = session.declare_subscriber(watcher.keys.view, lambda sample: seen.append(time.monotonic()))
    time.sleep(1.5)  # the world plays on (free run): a view a tick were it still on
    views.undeclare()
    assert not [t for t in seen if t > time.monotonic() - 1.0], "the view is still on"
    watcher.control("shutdown")
    refused = subprocess.run([sys.executable, "-m", "world_service", "--run", "full", "--width", "5", "--height", "4",
                              "--cubes", "7"], capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and "7 cubes do not fit the inner cells of 5x4" in refused.stderr



def test_a_world_given_a_secret_file_answers_only_sessions_that_know_the_secret(procs, endpoint, tmp_path):
    """`igrl world --secret-file F` (docs/security.md): the world's session is authenticated by
    the file's secret; a session without it opens no link and is never answered."""
    secret = run_secret.new_secret()
    start_world(procs, "secret", endpoint, "--secret-file", str(run_secret.write_file(tmp_path / "secret", secret)))
    with open_session([ANY_LOOPBACK_PORT], [endpoint], secret=secret) as knowing:
        watcher = Watcher(knowing, "secret")
        watcher.wait_world()
        assert watcher.control("status")["tick"] == 0
    with open_session([ANY_LOOPBACK_PORT], [endpoint], secret=None) as stranger:
        asked = stranger.get(Keys("secret").control, payload=m.encode(m.Control("status", {})), timeout=3)
        assert list(asked) == [] and list(stranger.info.peers_zid()) == []


def test_watch_and_attach_with_no_world_there_say_so_in_one_line(endpoint):
    igrl = str(Path(sys.executable).with_name("igrl"))
    began = time.monotonic()
    watch = subprocess.run([igrl, "watch", "nosuch", "--connect", endpoint, "--once"], capture_output=True,
                           text=True, timeout=60)
    assert watch.returncode == 1 and time.monotonic() - began < 20
    assert watch.stderr.startswith("igrl watch: error: no world of run 'nosuch' answered at") and \
        len(watch.stderr.strip().splitlines()) == 1, watch.stderr
    attach = subprocess.run([igrl, "attach", "nosuch", "--connect", endpoint, "--colour", "yellow",
                             "--join-timeout", "2"], capture_output=True, text=True, timeout=60)
    assert attach.returncode == 3 and attach.stderr.startswith("igrl attach: error: no world service"), attach.stderr
