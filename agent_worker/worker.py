"""The agent worker: one agent per process, over zenoh, holding its own parameters and
learning online from its own stream through the same agent-side step as in-process.

    join (query world/join) -> welcome: agent id, token, world seed
    declare agent/<id>/tick subscriber, agent/<id>/policy queryable, then the liveliness
    token agent/<id>/alive: the world attaches the agent when it sees the token
    per Tick: observe the reward, begin a try if asked, act -> Action on agent/<id>/action
    Stop, a signal, or the world's liveliness gone -> checkpoint, Leave, exit

Parameters are checkpointed atomically every `checkpoint_every` ticks, on a signal and
on exit, as a params file `igrl evaluate` reads, with the agent's lineage in its metadata.
"""

from __future__ import annotations

import logging
import queue
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol import messages as m
from protocol.keys import Keys
from protocol.session import ANY_LOOPBACK_PORT, DEFAULT_ENDPOINT, RELIABLE, ask, open_session

from . import params as params_file
from .params import PolicyTables
from .registry import LearnerSpec, make_learner
from .step import AgentStep

log = logging.getLogger("igrl.worker")


class WorkerError(RuntimeError):
    """The worker cannot join or go on; the message says why, for the user."""


@dataclass(frozen=True)
class WorkerConfig:
    run: str = "main"
    colour: int = 0
    learner: LearnerSpec = field(default_factory=LearnerSpec)
    params: np.ndarray | None = None
    """(n_obs, n_actions) parameters to start from; None: the learner's own."""
    lineage: dict = field(default_factory=dict)
    """Where the starting parameters came from (file, agent, run, tick)."""
    checkpoint: Path | None = None
    checkpoint_every: int = 10_000
    label: str = ""
    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = (ANY_LOOPBACK_PORT,)
    join_timeout: float = 10.0


def starting_params(path: str, colour: int, agent: int | None = None, replica: int = 0) -> tuple[np.ndarray, dict]:
    """One agent's table from a params file: `agent` (default: the file's first agent of
    this colour) of replica `replica`, and the lineage that says so."""
    tables = params_file.load(path)
    if not 0 <= replica < tables.theta.shape[0]:
        raise params_file.ParamsFileError(f"{path}: no replica {replica} (it has {tables.theta.shape[0]})")
    if agent is None:
        same = np.flatnonzero(tables.colours == colour)
        if len(same) == 0:
            raise params_file.ParamsFileError(f"{path}: no agent of colour {m.COLOURS[colour]} to start from")
        agent = int(same[0])
    if not 0 <= agent < tables.theta.shape[1]:
        raise params_file.ParamsFileError(f"{path}: no agent {agent} (it has {tables.theta.shape[1]})")
    return tables.theta[replica, agent], {"parent_file": str(path), "parent_agent": agent, "parent_replica": replica}


class Worker:
    def __init__(self, config: WorkerConfig, session) -> None:
        self.config, self.session = config, session
        self.keys = Keys(config.run)
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.lineage = dict(config.lineage)
        self.ticks = 0
        self.last_tick = 0
        self.reason = ""
        self.world_gone = False
        self._checkpointed_at = 0
        self.welcome = self._join()
        self.agent = self.welcome.agent
        self.checkpoint = None if config.checkpoint is None else \
            Path(str(config.checkpoint).replace("{agent}", str(self.agent)))
        params = None if config.params is None else np.asarray(config.params, dtype=np.float64)[None]
        self.step = AgentStep(make_learner(config.learner, 1, self.welcome.world_seed, self.agent, params))
        self._raw, self._reward = np.zeros(1, dtype=np.int64), np.zeros(1)
        s, agent = session, self.agent
        self._declared = [
            s.declare_subscriber(self.keys.tick(agent), lambda x: self.inbox.put(("tick", x))),
            s.declare_queryable(self.keys.policy(agent), lambda q: self.inbox.put(("policy", q))),
            s.liveliness().declare_subscriber(self.keys.world_alive, lambda x: self.inbox.put(("world", x)),
                                              history=True),
        ]
        self._actions = s.declare_publisher(self.keys.action(agent), congestion_control=RELIABLE)
        self._token = s.liveliness().declare_token(self.keys.alive(agent))  # last: the world attaches us now

    def _join(self) -> m.Welcome:
        request = m.encode(m.JoinRequest(self.config.colour, self.config.learner.name, self.config.label))
        answer = ask(self.session, self.keys.join, request, self.config.join_timeout)
        if answer is not None:
            reply = m.decode(answer, m.Welcome, m.Refused, m.Failed)
            if isinstance(reply, m.Welcome):
                return reply
            raise WorkerError(f"the world of run {self.config.run!r} refused the agent: {reply.reason}")
        raise WorkerError(f"no world service of run {self.config.run!r} answered at "
                          f"{', '.join(self.config.connect) or 'the listen endpoints'} "
                          f"within {self.config.join_timeout:g} s")

    # ------------------------------------------------------------ the loop

    def serve(self, stop) -> None:
        """Answer ticks until stopped by the world, by `stop` (an Event) or the world's loss."""
        while not self.reason:
            if stop.is_set():
                self.reason = "stopped by a signal"
                break
            try:
                kind, payload = self.inbox.get(timeout=0.5)
            except queue.Empty:
                continue
            if kind == "tick":
                self._tick(payload)
            elif kind == "policy":
                self._policy(payload)
            elif kind == "world" and not str(payload.kind).endswith("PUT"):
                self._world_gone()

    def _world_gone(self) -> None:
        """The world's token vanished: a `stop` it sent just before may still be on its way."""
        due = time.monotonic() + 0.5
        while time.monotonic() < due:
            try:
                kind, payload = self.inbox.get(timeout=max(0.0, due - time.monotonic()))
            except queue.Empty:
                break
            if kind == "tick":
                self._tick(payload)
                if self.reason:
                    return
        self.world_gone = True
        self.reason = "the world service is gone"

    def _tick(self, sample) -> None:
        try:
            message = m.decode(sample.payload.to_bytes(), m.Tick, m.Stop)
        except m.ProtocolError as error:
            log.warning("agent %d: rejected a message on its tick key: %s", self.agent, error)
            return
        if isinstance(message, m.Stop):
            self.reason = f"stopped by the world: {message.reason}"
            return
        reward, raw = self._reward, self._raw  # one agent: arrays of one, reused every tick
        reward[0] = message.reward
        if message.obs is None:
            self.step.finish(reward)
            action = None
        else:
            raw[0] = message.obs
            action = int(self.step(raw, reward, message.new_try, message.tick)[0])
            self.ticks += 1
        self.last_tick = message.tick
        self._actions.put(m.encode(m.Action(self.agent, message.tick, self.welcome.token, action)))
        if self.checkpoint and self.ticks - self._checkpointed_at >= self.config.checkpoint_every:
            self.save()

    def _policy(self, query) -> None:
        try:
            request = m.decode(b"" if query.payload is None else query.payload.to_bytes(), m.PolicyGet, m.PolicySet)
            if isinstance(request, m.PolicySet):
                theta = np.frombuffer(request.params, dtype="<f8").reshape(request.shape)
                self.step.learner.set_params(theta[None])
                self.lineage = dict(request.lineage)
                answer: m.Message = m.Done("policy_set", {"agent": self.agent})
            else:
                answer = self.policy()
        except (m.ProtocolError, ValueError) as error:
            answer = m.Failed(str(error))
        with query:
            query.reply(self.keys.policy(self.agent), m.encode(answer))

    def policy(self) -> m.Policy:
        theta = self.step.learner.get_params()[0]
        learner = self.step.learner
        return m.Policy(self.agent, LearnerSpec(learner.name, learner.config()).as_dict(), list(theta.shape),
                        theta.astype("<f8").tobytes(), self.last_tick, self.lineage)

    # ------------------------------------------------------------ saving and leaving

    def tables(self) -> PolicyTables:
        meta = {
            "learned_by": self.config.learner.name, "learner": self.config.learner.as_dict(),
            "run": self.config.run, "agent": self.agent, "world_seed": self.welcome.world_seed,
            "tick": self.last_tick, "ticks_acted": self.ticks,
            "agents": [{"id": self.agent, "colour": self.config.colour, "lineage": self.lineage}],
        }
        return PolicyTables(self.step.learner.get_params()[None], [self.config.colour], meta)

    def save(self) -> Path | None:
        if self.checkpoint is None:
            return None
        self.checkpoint.parent.mkdir(parents=True, exist_ok=True)
        params_file.save(self.checkpoint, self.tables())
        self._checkpointed_at = self.ticks
        return self.checkpoint

    def close(self) -> None:
        if not self.world_gone and not self.reason.startswith("stopped by the world"):
            self._actions.put(m.encode(m.Leave(self.agent, self.welcome.token)))
        self._token.undeclare()
        for declared in self._declared:
            declared.undeclare()


def run_worker(config: WorkerConfig) -> int:
    """Join, serve, checkpoint and leave; one line on standard error says how it ended."""
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with open_session(config.listen, config.connect) as session:
            try:
                worker = Worker(config, session)
            except WorkerError as error:
                print(f"igrl worker: error: {error}", file=sys.stderr)
                return 3
            began = time.monotonic()
            try:
                worker.serve(stop)
            finally:
                saved = worker.save()
                worker.close()
            where = f"; parameters saved to {saved}" if saved else ""
            print(f"igrl worker: agent {worker.agent} ({m.COLOURS[config.colour]}, {config.learner.name}) "
                  f"acted {worker.ticks} ticks in {time.monotonic() - began:.1f} s, {worker.reason}{where}",
                  file=sys.stderr)
            return 1 if worker.world_gone else 0
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
