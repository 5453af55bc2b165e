"""The agent worker: one agent per process, over zenoh, holding its own parameters and
learning online from its own stream through the same agent-side step as in-process.  The
world may run B worlds: the worker then plays its agent in all of them, with one table per
world (the in-process layout), one message in and one out per tick.

    join (query world/join) -> welcome: agent id, token, the world seeds
    declare agent/<id>/tick subscriber, agent/<id>/policy queryable, then the liveliness
    token agent/<id>/alive: the world attaches the agent when it sees the token
    the main thread receives its ticks itself (`protocol.inbox`: no hand-over from zenoh's
    thread on the hot path), over the world's local link where it can open it
    (`protocol.local_link`: a worker on the world's machine), else over zenoh; policy queries
    are answered on zenoh's thread, under the lock that the tick holds
    per tick: observe the rewards, begin a try if asked, act -> actions on agent/<id>/action
    Stop, a signal, or the world's liveliness gone -> checkpoint, Leave, exit
    (a worker of `igrl run`, given a name to stand by under: the world gone -> checkpoint, then
    wait for the orchestrator's Rejoin on worker/<name>/rejoin and join its next world)

Parameters are checkpointed atomically every `checkpoint_every` ticks, on a signal and
on exit, as a params file `igrl evaluate` reads, with the agent's lineage in its metadata.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from protocol import link_frames, local_link
from protocol import messages as m
from protocol import secret as run_secret
from protocol.inbox import CLOSED, HOT, LINKED, REJECTED, Inbox, LinkInbox
from protocol.keys import Keys
from protocol.provenance import provenance
from protocol.session import ANY_LOOPBACK_PORT, DEFAULT_ENDPOINT, RELIABLE, ask, open_session

from . import params as params_file
from .params import PolicyTables
from .registry import LearnerSpec, make_learner
from .step import AgentStep

log = logging.getLogger("igrl.worker")

STAND_BY_TIMEOUT = 60.0
"""Seconds a worker of `igrl run` whose world is gone waits for the order to rejoin the next one."""
ORPHANED_AFTER = 10.0
"""... and seconds without the run's orchestrator (its liveliness token) after which it stops waiting."""
LINK_CLOSED_GRACE = 2.0
"""Seconds a worker whose local link the world closed waits to see whether the world is gone."""


class WorkerError(RuntimeError):
    """The worker cannot join or go on; the message says why, for the user."""


@dataclass(frozen=True)
class WorkerConfig:
    run: str = "main"
    colour: int = 0
    learner: LearnerSpec = field(default_factory=LearnerSpec)
    params: np.ndarray | None = None
    """(k, n_obs, n_actions) tables to start from, world b from table b mod k; None: the learner's own."""
    lineage: dict = field(default_factory=dict)
    """Where the starting parameters came from (file, agent, run, tick)."""
    checkpoint: Path | None = None
    checkpoint_every: int = 10_000
    label: str = ""
    connect: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    listen: tuple[str, ...] = (ANY_LOOPBACK_PORT,)
    join_timeout: float = 10.0
    stand_by: str = ""
    """When the world is gone, wait under this name for the orchestrator's order to rejoin its
    next world (`igrl run` restarting it), rather than exit; empty: exit."""


def starting_params(path: str, colour: int, agent: int | None = None,
                    replica: int | None = None) -> tuple[np.ndarray, dict]:
    """One agent's tables from a params file, (k, n_obs, n_actions): `agent` (default: the
    file's first agent of this colour) of replica `replica` (default: every replica, world b
    of the run taking replica b mod k), and the lineage that says so."""
    tables = params_file.load(path)
    if replica is not None and not 0 <= replica < tables.theta.shape[0]:
        raise params_file.ParamsFileError(f"{path}: no replica {replica} (it has {tables.theta.shape[0]})")
    if agent is None:
        same = np.flatnonzero(tables.colours == colour)
        if len(same) == 0:
            raise params_file.ParamsFileError(f"{path}: no agent of colour {m.COLOURS[colour]} to start from")
        agent = int(same[0])
    if not 0 <= agent < tables.theta.shape[1]:
        raise params_file.ParamsFileError(f"{path}: no agent {agent} (it has {tables.theta.shape[1]})")
    chosen = tables.theta[:, agent] if replica is None else tables.theta[replica:replica + 1, agent]
    return chosen, {"parent_file": str(path), "parent_agent": agent,
                    "parent_replica": "all" if replica is None else replica}


def tables_for_worlds(theta: np.ndarray, batch: int) -> np.ndarray:
    """(k, n_obs, n_actions) tables for `batch` worlds: world b takes table b mod k."""
    theta = np.asarray(theta, dtype=np.float64)
    return theta[np.arange(batch) % len(theta)]


class Worker:
    def __init__(self, config: WorkerConfig, session) -> None:
        self.config, self.session = config, session
        self.keys = Keys(config.run)
        self.lock = threading.Lock()  # the learner: ticks on the main thread, policy queries on zenoh's
        self.lineage = dict(config.lineage)
        self.ticks = 0
        self.last_tick = 0
        self.rejections: Counter = Counter()  # messages on its tick key refused, by kind
        self._signed = 0  # the number of the last message of its world taken
        self.reason = ""
        self.world_gone = False
        self._checkpointed_at = 0
        self.welcome = self._join()
        self.agent = self.welcome.agent
        self.checkpoint = None if config.checkpoint is None else \
            Path(str(config.checkpoint).replace("{agent}", str(self.agent)))
        self.seeds = np.asarray(self.welcome.world_seeds, dtype=np.uint64)
        self.batch = len(self.seeds)
        params = None if config.params is None else tables_for_worlds(config.params, self.batch)
        self.step = AgentStep(make_learner(config.learner, self.batch, self.seeds, self.agent, params))
        self.origin = self.step.learner.get_params()  # the tables it joined with (policy_get origin)
        self._raw, self._reward = np.zeros(1, dtype=np.int64), np.zeros(1)  # a world of one: reused
        self._ticks = (m.Tick, m.Stop) if self.batch == 1 else (m.Ticks, m.Stop)  # the world's form, as it takes ours
        s, agent = session, self.agent
        link = self._open_link()
        if link is None:
            self.inbox = Inbox(s, self.keys.tick(agent), self.keys.tick(agent), 0.5)
            self._actions = s.declare_publisher(self.keys.action(agent), congestion_control=RELIABLE)
        else:
            self.inbox = LinkInbox(s, self.keys.tick(agent))
            self._actions = self.inbox.add(link, self.keys.tick(agent))
        self.linked = link is not None
        self._declared = [
            s.declare_queryable(self.keys.policy(agent), self._policy),
            s.liveliness().declare_subscriber(self.keys.world_alive, self.inbox.callback("world"), history=True),
        ]
        self._token = s.liveliness().declare_token(self.keys.alive(agent))  # last: the world attaches us now

    def _join(self) -> m.Welcome:
        request = m.encode(m.JoinRequest(self.config.colour, self.config.learner.name, self.config.label,
                                         m.ANY_BATCH))
        answer = ask(self.session, self.keys.join, request, self.config.join_timeout)
        if answer is not None:
            reply = m.decode(answer, m.Welcome, m.Refused, m.Failed)
            if isinstance(reply, m.Welcome):
                return reply
            raise WorkerError(f"the world of run {self.config.run!r} refused the agent: {reply.reason}")
        raise WorkerError(f"no world service of run {self.config.run!r} answered at "
                          f"{', '.join(self.config.connect) or 'the listen endpoints'} "
                          f"within {self.config.join_timeout:g} s{run_secret.hint()}")

    def _open_link(self):
        """The world's local link, opened for this agent (a socket), or None: the world offers
        none, this machine cannot open it (another machine's), or the world said no."""
        hello = m.encode(m.LinkRequest(self.agent, self.welcome.token))
        sock, answer = local_link.open_link(self.welcome.link, hello, self.config.join_timeout)
        if sock is None:
            return None
        try:
            reply = m.decode(answer, m.Done, m.Failed)
        except m.ProtocolError:
            reply = None
        if not isinstance(reply, m.Done):
            log.warning("agent %d: the world's local link refused it (%s): playing over zenoh", self.agent,
                        getattr(reply, "reason", "no valid answer"))
            sock.close()
            return None
        return sock

    # ------------------------------------------------------------ the loop

    def serve(self, stop) -> None:
        """Answer ticks until stopped by the world, by `stop` (an Event) or the world's loss."""
        while not self.reason:
            if stop.is_set():
                self.reason = "stopped by a signal"
                break
            item = self.inbox.next(None)
            if item is None:  # interrupted: look at `stop`
                continue
            if item[0] in (HOT, LINKED):
                with self.lock:
                    self._tick(item[1][1], item[0] == LINKED)
            elif item[0] == REJECTED:
                self._rejected(item[1][1])
            elif item[0] == CLOSED:
                self._link_closed()
            elif not str(item[1].kind).endswith("PUT"):
                self._world_gone()

    def _world_gone(self) -> None:
        """The world's token vanished: a `stop` it sent just before may still be on its way."""
        due = time.monotonic() + 0.5
        while not self.reason and (item := self.inbox.next(due)) is not None:
            if item[0] in (HOT, LINKED):
                with self.lock:
                    self._tick(item[1][1], item[0] == LINKED)
        if not self.reason:
            self.world_gone = True
            self.reason = "the world service is gone"

    def _link_closed(self) -> None:
        """The world closed this agent's link without a stop: it is gone (its token goes too,
        within a moment), or it detached the agent and its stop was cut off."""
        due = time.monotonic() + LINK_CLOSED_GRACE
        while (item := self.inbox.next(due)) is not None:
            if item[0] == "world" and not str(item[1].kind).endswith("PUT"):
                self.world_gone = True
                self.reason = "the world service is gone"
                return
        self.reason = "the world closed its local link"

    def _tick(self, payload: bytes, linked: bool = False) -> None:
        """A message on its tick key: a bare ticks frame if it came on its link, else a message
        of its world's, signed."""
        try:
            if linked and link_frames.is_bare(payload):
                tick, raw, reward, new_try = link_frames.read_ticks(payload, self.batch)
            else:
                number = m.check_signed(payload, self.welcome.tick_key, self._signed)  # from its world, new, or refused
                message = m.decode(payload, *self._ticks)
                self._signed = number
                if type(message) is m.Stop:
                    self.reason = f"stopped by the world: {message.reason}"
                    return
                tick, raw, reward, new_try = self._arrays(message)
        except m.ProtocolError as error:
            self._rejected(error)
            return
        if raw is None:
            self.step.finish(reward)
            actions = None
        else:
            actions = self.step(raw, reward, new_try, tick)
            self.ticks += 1
        self.last_tick = tick
        if self.linked:
            self._actions.put(link_frames.actions_frame(tick, actions))
        else:
            self._actions.put(m.encode(m.answer_for(self.agent, tick, self.welcome.token, actions, self.batch)))
        if self.checkpoint and self.ticks - self._checkpointed_at >= self.config.checkpoint_every:
            self.save()

    def _arrays(self, message: m.Tick | m.Ticks) -> tuple[int, np.ndarray | None, np.ndarray, bool]:
        """(tick, raw perceptions or None, rewards, new_try) of a `tick` or `ticks`."""
        if type(message) is m.Ticks:
            raw, reward = message.arrays(self.batch)
            return message.tick, raw, reward, message.new_try
        reward = self._reward
        reward[0] = message.reward
        if message.obs is None:
            return message.tick, None, reward, message.new_try
        self._raw[0] = message.obs
        return message.tick, self._raw, reward, message.new_try

    def _rejected(self, error: m.ProtocolError) -> None:
        self.rejections[error.kind] += 1
        log.log(logging.WARNING if self.rejections[error.kind] == 1 else logging.DEBUG,
                "agent %d: rejected a message on its tick key (%d of kind %s so far): %s", self.agent,
                self.rejections[error.kind], error.kind, error)

    def _policy(self, query) -> None:
        try:
            request = m.decode(b"" if query.payload is None else query.payload.to_bytes(), m.PolicyGet, m.PolicySet)
            self._check_world(request.world)
            with self.lock:
                if isinstance(request, m.PolicySet):
                    self.set_tables(m.tables_of(request.shape, request.params), request.world)
                    self.lineage = dict(request.lineage)
                    answer: m.Message = m.Done("policy_set", {"agent": self.agent})
                else:
                    answer = self.policy(request.world, request.origin)
        except (m.ProtocolError, ValueError) as error:
            answer = m.Failed(str(error))
        with query:
            query.reply(self.keys.policy(self.agent), m.encode(answer))

    def _check_world(self, world: int | None) -> None:
        if world is not None and world >= self.batch:
            raise ValueError(f"no world {world}: this agent plays worlds 0..{self.batch - 1}")

    def set_tables(self, theta: np.ndarray, world: int | None) -> None:
        """Replace one world's table (`world`), or every world's: one table copied to all, or
        one per world.  Every world's trace restarts (set tables between tries)."""
        if world is not None and len(theta) != 1:
            raise ValueError(f"one table for world {world}, got {len(theta)}")
        if len(theta) not in (1, self.batch):
            raise ValueError(f"{len(theta)} tables for an agent of {self.batch} worlds: give 1 or {self.batch}")
        learner = self.step.learner
        if world is None:
            learner.set_params(np.broadcast_to(theta, (self.batch, *theta.shape[1:])))
        else:
            current = learner.get_params()
            current[world] = theta[0]
            learner.set_params(current)

    def policy(self, world: int | None = None, origin: bool = False) -> m.Policy:
        theta = self.origin if origin else self.step.learner.get_params()
        if world is not None:
            theta = theta[world:world + 1]
        learner = self.step.learner
        return m.Policy(self.agent, LearnerSpec(learner.name, learner.config()).as_dict(), list(theta.shape),
                        m.policy_bytes(theta), self.last_tick, self.lineage, world)

    # ------------------------------------------------------------ saving and leaving

    def tables(self) -> PolicyTables:
        meta = {
            "learned_by": self.config.learner.name, "learner": self.config.learner.as_dict(),
            "run": self.config.run, "agent": self.agent, "world_seeds": [int(s) for s in self.seeds],
            "tick": self.last_tick, "ticks_acted": self.ticks,
            "agents": [{"id": self.agent, "colour": self.config.colour, "lineage": self.lineage}],
            "provenance": provenance(),
        }
        return PolicyTables(self.step.learner.get_params()[:, None], [self.config.colour], meta)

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
        self.inbox.close()


def stand_by(session, config: WorkerConfig, stop: threading.Event,
             parse: Callable[[list[str]], WorkerConfig]) -> WorkerConfig | None:
    """Wait on worker/<name>/rejoin for the orchestrator's Rejoin: the configuration its
    arguments say (with this worker's session and name), or None when stopped, when no order
    came within STAND_BY_TIMEOUT, or when the orchestrator was gone for ORPHANED_AFTER (a
    restart opens it a new session: its token goes for a moment).  An order that cannot be
    followed is answered with the reason, and the worker waits on."""
    keys = Keys(config.run)
    orders: queue.SimpleQueue = queue.SimpleQueue()
    orchestrator = {"present": False, "since": time.monotonic()}

    def seen(sample) -> None:
        orchestrator.update(present=str(sample.kind).endswith("PUT"), since=time.monotonic())

    watch = session.liveliness().declare_subscriber(keys.orchestrator_alive, seen, history=True)
    queryable = session.declare_queryable(keys.rejoin(config.stand_by), orders.put)
    due = time.monotonic() + STAND_BY_TIMEOUT
    try:
        while not stop.is_set() and time.monotonic() < due:
            if not orchestrator["present"] and time.monotonic() - orchestrator["since"] > ORPHANED_AFTER:
                return None
            try:
                query = orders.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                order = m.decode(b"" if query.payload is None else query.payload.to_bytes(), m.Rejoin)
                new = parse(order.args)
                if new.run != config.run:
                    raise ValueError(f"this worker plays run {config.run!r}, not {new.run!r}")
                answer: m.Message = m.Done("rejoin", {})
            except (m.ProtocolError, ValueError, OSError) as error:
                new, answer = None, m.Failed(str(error))
            with query:
                query.reply(query.key_expr, m.encode(answer))
            if new is not None:
                return dataclasses.replace(new, connect=config.connect, listen=config.listen, stand_by=config.stand_by)
        return None
    finally:
        queryable.undeclare()
        watch.undeclare()


def run_worker(config: WorkerConfig, prog: str = "igrl worker",
               parse: Callable[[list[str]], WorkerConfig] | None = None) -> int:
    """Join, serve, checkpoint and leave; one line on standard error, under the name `prog`,
    says how it ended.  With `config.stand_by`, a world gone is followed by a wait for the
    order to rejoin the next one (its arguments read by `parse`), and so on."""
    stop = threading.Event()
    running: list[Worker] = []

    def on_signal(*_) -> None:
        stop.set()
        for worker in running:  # the main thread may be waiting for a tick
            worker.inbox.interrupt()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with open_session(config.listen, config.connect) as session:
            while True:
                worker = _play(config, session, stop, running, prog)
                if worker is None:
                    return 3
                if not (worker.world_gone and config.stand_by and parse is not None):
                    return 1 if worker.world_gone else 0
                print(f"{prog}: standing by as {config.stand_by} for the order to rejoin the run's next world",
                      file=sys.stderr, flush=True)
                next_config = stand_by(session, config, stop, parse)
                if next_config is None:
                    print(f"{prog}: {'stopped by a signal' if stop.is_set() else 'no order to rejoin came'}",
                          file=sys.stderr)
                    return 1
                config = next_config
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _play(config: WorkerConfig, session, stop: threading.Event, running: list[Worker], prog: str) -> Worker | None:
    """One agent's life in one world: join, serve, checkpoint, leave (None: it could not join)."""
    try:
        worker = Worker(config, session)
    except WorkerError as error:
        print(f"{prog}: error: {error}", file=sys.stderr)
        return None
    running[:] = [worker]
    began = time.monotonic()
    try:
        worker.serve(stop)
    finally:
        saved = worker.save()
        worker.close()
    where = f"; parameters saved to {saved}" if saved else ""
    refused = "".join(f", {n} {kind}" for kind, n in sorted(worker.rejections.items()))
    print(f"{prog}: agent {worker.agent} ({m.COLOURS[config.colour]}, {config.learner.name}) "
          f"acted {worker.ticks} ticks in {time.monotonic() - began:.1f} s "
          f"{'over the local link' if worker.linked else 'over zenoh'}, {worker.reason}{where}"
          + (f"; refused on its tick key{refused[1:]}" if refused else ""), file=sys.stderr, flush=True)
    return worker
