"""The multi-process runtime: a world service of B worlds and one worker process per agent
(playing it in all B worlds), over zenoh, behind the same interface as the in-process
runtime (`orchestrator.runtime`).

The orchestrator holds no world and no learner: it starts the processes, sends control
requests to the world (configure, try, flush, remove, shutdown), and reads parameters from
the workers' policy queryables.  It watches every process it started: one that exits while
the run needs it raises ProcessDied, noticed within half a second while a request waits, and
after every answer.  After a death, `stand_down` ends the runtime but the workers still
running, which stand by for the next runtime of the run to give them agents to play again
(`Rejoin`), so that a restart starts only what died.  With a fixed roster and no missed deadline, a run gives
exactly the trajectory of the in-process run of its world seed: the same engine, the same
agent-side step and the same counter-based draws, in other processes.
"""

from __future__ import annotations

import json
import queue
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from agent_worker import params as params_file
from agent_worker.params import PolicyTables
from agent_worker.registry import LearnerSpec
from protocol import messages as m
from protocol import secret as run_secret
from protocol.keys import Keys
from protocol.seeds import world_seeds
from protocol.session import ANY_LOOPBACK_PORT, ask, free_loopback_endpoint, open_session, token_present
from world_service.maps import WorldMap, render_map
from world_service.rules import Rules

from .journal import Journal
from .launch import Child, Placement, Processes, kill

START_TIMEOUT = 30.0


class RuntimeFailure(RuntimeError):
    """A process of the run failed or did not answer; the message says which and shows its log."""


class ProcessDied(RuntimeFailure):
    """A process this runtime started (the world, a worker) exited while the run needed it: the
    run is no longer the one configured (`orchestrator.supervision` rewinds it)."""

    def __init__(self, child: Child, status: int) -> None:
        how = f"was killed by signal {-status}" if status < 0 else f"exited with status {status}"
        super().__init__(f"{child.name} {how}:\n{child.tail()}")
        self.child, self.status, self.how = child, status, how


class ZenohRuntime:
    """`batch` worlds over zenoh, from world `world` of the run seed; see `orchestrator.runtime.Runtime`.
    `placements` says where the world (`world_service`) and the workers (`agent_worker`) start
    (`orchestrator.launch.Placement`; default: here, with no more options); `standing_by` are
    workers of an earlier runtime of the run (`stand_down`), given agents before new ones start,
    and `labels_from` its `launched`, so that no label (nor process name) comes twice in a run."""

    def __init__(self, run: str, seed: int, rules: Rules, run_dir: Path, endpoint: str, world: int = 0,
                 deadline: float = 2.0, max_misses: int = 3, checkpoint_every: int = 10_000,
                 view: bool = False, listen: str = ANY_LOOPBACK_PORT, batch: int = 1, local_link: bool = True,
                 secret: str | None = None, placements: Mapping[str, Placement] | None = None,
                 standing_by: list[Child] = (), labels_from: int = 0) -> None:
        self.keys, self.run, self.endpoint = Keys(run), run, endpoint
        self.batch = batch
        self.seeds = world_seeds(seed, batch, world)
        self.deadline = deadline
        self.run_dir = Path(run_dir)
        self.checkpoint_every = checkpoint_every
        # Every process of the run proves it knows the secret before zenoh lets it talk to any other
        # (docs/security.md): given, or IGRL_SECRET, or a new one; RUN_DIR/secret for `igrl attach`.
        self.secret = secret or run_secret.from_environment() or run_secret.new_secret()
        self.secret_file = run_secret.write_file(self.run_dir / "secret", self.secret)
        self.processes = Processes(self.run_dir / "logs", {run_secret.VARIABLE: self.secret}, placements)
        self.processes.children.extend(standing_by)  # closed with the rest if this runtime fails to start
        self._standing_by = list(standing_by)
        self.tick = 0
        self._agents: dict[int, int] = {}
        self._workers: dict[int, Child] = {}
        self._events: queue.SimpleQueue = queue.SimpleQueue()
        self.launched = labels_from  # labels given: the next worker is <run>-<launched>, never one before
        self._broken = False  # a process died: the run cannot go on
        self._launched_lineage: dict[str, dict] = {}  # label -> lineage of the workers started here
        self._learners: dict[int, LearnerSpec] = {}  # agent -> its learner (asked of agents attached by hand)
        self.journal = Journal(self.run_dir / "journal.jsonl")
        self.journal.write("start", run=run, seed=seed, batch=batch, first_world=world, endpoint=endpoint,
                           rules=rules.as_dict())
        world_args = ["--run", run, "--seed", str(seed), "--world", str(world), "--batch", str(batch),
                      "--listen", endpoint,
                      "--deadline", str(deadline), "--max-misses", str(max_misses),
                      "--rules", json.dumps(rules.as_dict()), "--log-level", "info", "--orchestrated"]
        if view:
            world_args.append("--view")
        if not local_link:
            world_args.append("--no-local-link")
        self.world = self.processes.start("world", "world_service", world_args)
        self.session = None
        try:
            self.session = open_session(listen=[listen], connect=[endpoint], secret=self.secret)
            self._subscription = self.session.declare_subscriber(self.keys.events, self._events.put)
            self._token = self.session.liveliness().declare_token(self.keys.orchestrator_alive)
            self._wait_for_world()
        except BaseException:
            self.processes.close()
            if self.session is not None:
                self.session.close()
            raise

    # ------------------------------------------------------------ plumbing

    def _wait_for_world(self) -> None:
        def exited() -> None:
            if self.world.process.poll() is not None:
                raise RuntimeFailure(f"the world service exited (status {self.world.process.returncode}):\n"
                                     f"{self.world.tail()}")

        if token_present(self.session, self.keys.world_alive, START_TIMEOUT, exited):
            return
        raise RuntimeFailure(f"the world service did not come up within {START_TIMEOUT:g} s:\n{self.world.tail()}")

    def check_processes(self) -> None:
        """ProcessDied if the world or a worker of this runtime has exited."""
        for child in (self.world, *self._workers.values()):
            status = child.process.poll()
            if status is not None:
                self._broken = True
                raise ProcessDied(child, status)

    def control(self, op: str, timeout: float = 30.0, watched: bool = True, **args) -> dict:
        """One control request to the world; its result, or RuntimeFailure (ProcessDied when a
        process died meanwhile, unless not `watched`)."""
        alive = self.check_processes if watched else None
        answer = ask(self.session, self.keys.control, m.encode(m.Control(op, args)), timeout, alive)
        if alive is not None:
            alive()
        if answer is not None:
            reply = m.decode(answer, m.Done, m.Failed)
            if isinstance(reply, m.Failed):
                raise RuntimeFailure(f"the world refused {op!r}: {reply.reason}")
            self.tick = int(reply.result.get("tick", self.tick))
            return reply.result
        status = self.world.process.poll()
        state = f"exited with status {status}" if status is not None else f"did not answer within {timeout:g} s"
        raise RuntimeFailure(f"control {op!r}: the world service {state}:\n{self.world.tail()}")

    def _drain_events(self, until_label: str | None = None, timeout: float = 0.0, kind: str = "attached") -> int | None:
        """Apply the world's events to the roster; with a label, wait for that agent's event of
        this kind (its attach, or its id given up)."""
        due = time.monotonic() + timeout
        while True:
            try:
                sample = self._events.get(timeout=max(0.0, due - time.monotonic()) if until_label else 0)
            except queue.Empty:
                return None
            try:
                event = m.decode(sample.payload.to_bytes(), m.Event)
            except m.ProtocolError:
                continue
            ours = event.label in self._launched_lineage
            more: dict = {"reason": event.reason} if event.reason else {}
            if event.kind in ("left", "detached"):
                more["acted"] = event.acted  # its last tick acted: where a replay takes it out
            if event.kind == "attached":
                more.update({"lineage": self._launched_lineage[event.label]} if ours else self._origin(event))
            self.journal.write(event.kind, agent=event.agent, colour=event.colour, tick=event.tick,
                               by="orchestrator" if ours else "hand", label=event.label, **more)
            if event.kind == "attached":
                self._agents[event.agent] = event.colour
            elif event.kind != "expired":  # an id given up was never in the roster
                self._agents.pop(event.agent, None)
            if until_label is not None and (event.kind, event.label) == (kind, until_label):
                return event.agent

    def _origin(self, event: m.Event) -> dict:
        """What a replay needs of an agent attached by hand: its learner, lineage and the tables
        it joined with (asked of its worker, saved in the run folder); the journal's fields."""
        try:
            reply = self._ask_policy(event.agent, m.PolicyGet(None, origin=True), 10.0, watched=False)
        except m.ProtocolError:
            reply = None
        if not isinstance(reply, m.Policy):
            return {"tables": None}  # gone already, refused or no answer: the journal says so
        self._learners[event.agent] = LearnerSpec.from_dict(reply.learner)
        path = self.run_dir / "attached" / f"agent-{event.agent}.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        params_file.save(path, PolicyTables(reply.tables()[:, None], [event.colour],
                                            {"learner": reply.learner, "lineage": reply.lineage}))
        return {"learner": reply.learner, "lineage": reply.lineage, "tables": str(path.relative_to(self.run_dir))}

    def learner_of(self, agent: int) -> LearnerSpec:
        """The learner agent `agent` plays with."""
        return self._learners[agent]

    # ------------------------------------------------------------ the runtime interface

    @property
    def agents(self) -> dict[int, int]:
        self._drain_events()
        return dict(self._agents)

    def configure(self, width: int, height: int, cube_colours, tick: int | None = None) -> None:
        self.control("configure", width=width, height=height, cubes=[int(c) for c in cube_colours], tick=tick)

    def add_agent(self, colour: int, learner: LearnerSpec, params: np.ndarray | None = None,
                  lineage: dict | None = None) -> int:
        label = f"{self.run}-{self.launched}"
        self.launched += 1
        self._launched_lineage[label] = dict(lineage or {})
        self.control("expect", label=label)  # attached as soon as it is ready, not at the next try
        args = ["--run", self.run, "--colour", str(colour), "--learner", learner.name,
                "--learner-config", json.dumps(dict(learner.config)),
                "--label", label, "--checkpoint", str(self.run_dir / "agents" / "agent-{agent}.npz"),
                "--checkpoint-every", str(self.checkpoint_every), "--lineage", json.dumps(lineage or {})]
        if params is not None:
            start = self.run_dir / "starts" / f"{label}.npz"
            start.parent.mkdir(parents=True, exist_ok=True)
            params_file.save(start, PolicyTables(np.asarray(params)[:, None], [colour], {"lineage": lineage or {}}))
            # one table per world: the file's replica b is world b's
            args += ["--params", str(start), "--params-agent", "0"]
        child = self._rejoined(args)
        if child is None:
            name = f"agent-{label}"
            child = self.processes.start(name, "agent_worker", [*args, "--connect", self.endpoint, "--stand-by", name])
        due = time.monotonic() + START_TIMEOUT
        while time.monotonic() < due:
            agent = self._drain_events(label, timeout=0.2)
            if agent is not None:
                self._workers[agent] = child
                self._learners[agent] = learner
                return agent
            if child.process.poll() is not None:
                raise ProcessDied(child, child.process.returncode)
            self.check_processes()
        raise RuntimeFailure(f"worker {label} did not attach within {START_TIMEOUT:g} s:\n{child.tail()}")

    def _rejoined(self, args: list[str]) -> Child | None:
        """A worker standing by, told to join with `args`; None when none is left that takes it."""
        while self._standing_by:
            child = self._standing_by.pop(0)

            def alive() -> None:
                self.check_processes()
                if child.process.poll() is not None:
                    raise ProcessDied(child, child.process.returncode)

            try:
                answer = ask(self.session, self.keys.rejoin(child.name), m.encode(m.Rejoin(args)), 10.0, alive)
            except ProcessDied as death:
                if death.child is not child:
                    raise
                continue  # it did not stand by (it exited): the next one, or a new worker
            if answer is not None and isinstance(m.decode(answer, m.Done, m.Failed), m.Done):
                return child
            kill(child)
        return None

    def skip_agent(self, colour: int) -> int:
        """A join never made ready, whose id the world gives up after its ready timeout."""
        label = f"{self.run}-gap-{self.launched}"
        self.launched += 1
        self._launched_lineage[label] = {}
        answer = ask(self.session, self.keys.join, m.encode(m.JoinRequest(colour, "none", label, self.batch)),
                     START_TIMEOUT, self.check_processes)
        welcome = None if answer is None else m.decode(answer, m.Welcome, m.Refused, m.Failed)
        if not isinstance(welcome, m.Welcome):
            raise RuntimeFailure(f"the world did not welcome a join to give its id up: {welcome}")
        agent = self._drain_events(label, START_TIMEOUT, kind="expired")
        if agent is None:
            raise RuntimeFailure(f"the world did not give up agent {welcome.agent}'s id within {START_TIMEOUT:g} s")
        return agent

    def remove_agent(self, agent: int) -> None:
        child = self._workers.pop(agent, None)  # it exits now: no longer watched
        self.control("remove", agent=agent)
        self._agents.pop(agent, None)
        if child is not None:
            self.processes.wait([child], 10.0)

    def run_try(self, ticks: int, start: WorldMap | None, place: bool = True) -> np.ndarray:
        result = self.control("try", timeout=60.0 + 2 * ticks * self.deadline, ticks=ticks,
                              map=None if start is None else render_map(start), place=place)
        played = result["ticks"]
        if played != ticks:
            raise RuntimeFailure(f"the world played {played} of {ticks} ticks (it is shutting down)")
        self._settle(result["agents"])
        fusions = np.frombuffer(result["fusions"], dtype="<u4").reshape(ticks, self.batch)
        return fusions.T.astype(np.int64)

    def _settle(self, present: list[int], timeout: float = 10.0) -> None:
        """Take in the events of a try until the roster is the one the world ended it with, so
        that what the run does next depends on ticks, not on when events arrive."""
        due = time.monotonic() + timeout
        while sorted(self._agents) != sorted(present) and time.monotonic() < due:
            self._drain_events()
            time.sleep(0.005)

    def params(self, agent: int) -> np.ndarray:
        self.control("flush", timeout=10.0 + 2 * self.deadline)
        return self.policy(agent)

    def policy(self, agent: int, timeout: float = 10.0, world: int | None = None) -> np.ndarray:
        """The current tables of a live agent, (batch, n_obs, n_actions) (or of one world), asked
        from its worker."""
        reply = self._ask_policy(agent, m.PolicyGet(world), timeout)
        if isinstance(reply, m.Failed):
            raise RuntimeFailure(f"agent {agent} refused to give its policy: {reply.reason}")
        if reply is None:
            raise RuntimeFailure(f"agent {agent} did not answer a policy request within {timeout:g} s")
        return reply.tables()

    def _ask_policy(self, agent: int, request: m.PolicyGet, timeout: float,
                    watched: bool = True) -> m.Policy | m.Failed | None:
        """An agent's worker's answer to `request` (None: no answer in time); ProcessDied when a
        process died meanwhile, if `watched`."""
        alive = self.check_processes if watched else None
        answer = ask(self.session, self.keys.policy(agent), m.encode(request), timeout, alive)
        if alive is not None:
            alive()
        return None if answer is None else m.decode(answer, m.Policy, m.Failed)

    def stand_down(self) -> list[Child]:
        """After a death: the world killed (so that every worker sees it gone and stands by), this
        runtime closed, and the workers still running handed over, for the next runtime.  A
        worker still joining (started or told to rejoin, not attached yet) is killed: it would
        join the next world by itself, ahead of the agents the rewind puts back in id order."""
        self._broken = True
        kill(self.world)
        spare = [c for c in (*self._workers.values(), *self._standing_by) if c.process.poll() is None]
        for child in self.processes.children:
            if child is not self.world and child not in spare:
                kill(child)
        self.processes.children = [self.world]
        self._workers.clear()
        self._standing_by = []
        self.close()
        return spare

    def close(self) -> None:
        """Shut the world down (its agents save and exit), then reap every process.  After a
        death the world may be in the middle of a try, where control waits: it is signalled
        instead (it stops at the next tick and shuts down the same way)."""
        try:
            self._drain_events()  # the journal gets what the world said last
            if self.world.process.poll() is None and self._broken:
                self.processes.close(grace=10.0)
            elif self.world.process.poll() is None:
                self.control("shutdown", timeout=10.0, watched=False)
            self.processes.wait(self.processes.alive(), 15.0)
        except RuntimeFailure:
            pass
        finally:
            self.processes.close()
            self._token.undeclare()
            self._subscription.undeclare()
            self.session.close()


class OverZenoh:
    """A `RuntimeFactory` (orchestrator.runtime) of multi-process runtimes: each call starts
    a world service and its workers on a free loopback port, with its own run id and a
    folder of logs under `run_dir`, so that an experiment runs over processes unchanged."""

    def __init__(self, run_dir: Path, prefix: str = "x", **options) -> None:
        self.run_dir, self.prefix, self.options = Path(run_dir), prefix, options
        self.started = 0

    def __call__(self, seed: int, batch: int, first_world: int, rules: Rules) -> ZenohRuntime:
        run = f"{self.prefix}{self.started}"
        self.started += 1
        return ZenohRuntime(run, seed, rules, self.run_dir / run, free_loopback_endpoint(), world=first_world,
                            batch=batch, **{"checkpoint_every": 10**9, **self.options})
