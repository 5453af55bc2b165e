"""The world service: B worlds in lockstep over zenoh, driving the same lockstep core as
the in-process runtime (`world_service.lockstep`; docs/protocol.md has the sequences).

Everything arrives in one inbox (`protocol.inbox`): agents' actions and leaves, which the
main thread receives itself (from a zenoh FIFO channel, or from the local links of the
workers on this machine, `protocol.local_link`), and join and control queries and agents'
liveliness, which zenoh callbacks only enqueue.  A tick, while a try is played:

    at the tick boundary: welcome joins, attach agents that are ready, free the cells of
                          agents that left
    send each attached agent its own tick (its raw perception and the reward of its last
                          action in every world, whether a try begins): one message per
                          agent, packed arrays when B > 1
    wait for every attached agent's Action, until the deadline; a late agent does not act
                          this tick (like a fused agent) and is detached after
                          `max_misses` misses in a row
    resolve the tick with the engine: one kernel call over the B worlds

A malformed, stale or forged message is rejected, logged and counted by kind (metrics):
it never changes the world.
"""

from __future__ import annotations

import logging
import secrets
import signal
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from protocol import link_frames, local_link
from protocol import messages as m
from protocol.inbox import HOT, LINK, LINKED, REJECTED, Inbox, LinkInbox
from protocol.keys import Keys
from protocol.seeds import world_seeds
from protocol.session import RELIABLE, open_session

from . import control
from .admission import Admission, Agent
from .engine import CubeWorld
from .lockstep import Lockstep
from .maps import render_map
from .rules import Rules, alternating_colours

log = logging.getLogger("igrl.world")
WAIT, ACK = "wait", "ack"  # what an awaited answer is: an action, or the ack of a reward-only tick


@dataclass(frozen=True)
class WorldConfig:
    """How a world service starts (the orchestrator may reconfigure the grid later)."""

    run: str = "main"
    seed: int = 0
    """Run seed; this service plays worlds world .. world + batch - 1 of it (protocol.seeds)."""
    world: int = 0
    batch: int = 1
    width: int = 8
    height: int = 8
    cubes: int = 2
    rules: Rules = field(default_factory=Rules)
    deadline: float = 2.0
    """Seconds an agent has to answer a tick."""
    max_misses: int = 3
    """Deadlines missed in a row before an agent is detached."""
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    free_run: int = 0
    """Without an orchestrator: play tries of this many ticks from random placement, on and
    on, while agents are attached (0: wait for control requests)."""
    view: bool = False
    """Publish the whole grid on world/view after every tick."""
    orchestrated: bool = False
    """Shut down when the orchestrator's liveliness token, once seen, is gone (igrl run); and
    attach agents only where the run can replay it: at the start of a try, or those the
    orchestrator said it is starting (control `expect`) with any waiting ahead of them."""
    metrics_every: float = 1.0
    local_link: bool = False
    """Offer the workers on this machine a local link (protocol.local_link) for their ticks and actions."""


class WorldService:
    def __init__(self, config: WorldConfig, session) -> None:
        self.config, self.session = config, session
        self.keys = Keys(config.run)
        self.world_seeds = world_seeds(config.seed, config.batch, config.world)
        self.core = Lockstep(CubeWorld(config.width, config.height, self.world_seeds, [],
                                       alternating_colours(config.cubes), config.rules))
        self.batch = config.batch
        self._answers = (m.Action, m.Leave) if self.batch == 1 else (m.Actions, m.Leave)
        self.admission = Admission(self.keys, self.batch)
        self.rejections: Counter = Counter()
        self.fusions = 0
        self.missed = 0
        self.view = config.view
        self.stopping = threading.Event()
        self._deferred: list = []  # control queries that arrived during a try
        self._stopped: list[int] = []  # agents sent `stop` at shutdown
        self._leaving: dict[int, tuple[str, str]] = {}  # agents out at the next tick boundary
        self._awaiting: dict = {}  # the answers being collected, agent id -> WAIT, ACK or the answer
        self._playing = False
        self._window: list[int] = []
        self._metrics_at = time.monotonic()
        self._ticks_since = 0
        s = session
        self._listener, self.link_path = local_link.listen() if config.local_link and local_link.AVAILABLE \
            else (None, "")
        if self._listener is not None:
            self.inbox = LinkInbox(s, self.keys.every_action, self._listener, send_timeout=config.deadline)
        else:
            self.inbox = Inbox(s, self.keys.every_action, self.keys.action("wake"),
                               min(0.2, max(0.001, config.deadline / 4)))
        self._declared = [
            s.declare_queryable(self.keys.join, self.inbox.callback("join")),
            s.declare_queryable(self.keys.control, self.inbox.callback("control")),
            s.liveliness().declare_subscriber(self.keys.every_alive, self.inbox.callback("alive")),
        ]
        if config.orchestrated:
            self._declared.append(s.liveliness().declare_subscriber(
                self.keys.orchestrator_alive, self.inbox.callback("orchestrator"), history=True))
        self._metrics = s.declare_publisher(self.keys.metrics)
        self._events = s.declare_publisher(self.keys.events, congestion_control=RELIABLE)
        self._view = s.declare_publisher(self.keys.view)
        self._token = s.liveliness().declare_token(self.keys.world_alive)

    @property
    def engine(self) -> CubeWorld:
        return self.core.world

    @property
    def agents(self) -> dict[int, Agent]:
        return self.admission.agents

    # ------------------------------------------------------------ the main loop

    def serve(self) -> None:
        """Handle requests until shut down (a control request, or `stopping` set)."""
        log.info("world %s listening (%d worlds, first world seed %d)", self.config.run, self.batch,
                 int(self.world_seeds[0]))
        while not self.stopping.is_set():
            if self.config.free_run and self.attached() and not self._deferred:
                self.play_try(self.config.free_run, None)
                continue
            if self._deferred:
                self._handle(self._deferred.pop(0))
                continue
            item = self.inbox.next(time.monotonic() + 0.2)
            if item is None:
                self._boundary()
                self._publish_metrics()
                continue
            self._handle(item)
        self._stop_everyone("the world shuts down")
        self._await_departures()

    def close(self) -> None:
        for declared in self._declared:
            declared.undeclare()
        self.inbox.close()
        if self._listener is not None:
            self._listener.close()
            local_link.remove(self.link_path)
        self._token.undeclare()

    def _handle(self, item) -> None:
        kind, payload = item
        if kind == "control":
            if self._playing:
                self._deferred.append(item)
            else:
                self._control(payload)
        elif kind == "join":
            self._join(payload)
        elif kind == "alive":
            self._alive(payload)
        elif kind == HOT:
            self._agent_message(payload, None, None)
        elif kind == LINKED:
            self._linked_message(payload, None, None)
        elif kind == LINK:
            self._link(*payload)
        elif kind == REJECTED:
            self._reject(payload[1], "a local link")
        elif kind == "orchestrator" and not str(payload.kind).endswith("PUT"):
            log.warning("the orchestrator is gone: shutting down")
            self.stopping.set()

    def attached(self) -> list[Agent]:
        return self.admission.roster

    # ------------------------------------------------------------ joining and leaving

    def _join(self, query) -> None:
        try:
            request = m.decode(_payload(query), m.JoinRequest)
        except m.ProtocolError as error:
            self._reject(error, "join")
            _reply(query, self.keys.join, m.Failed(str(error)))
            return
        free = self.engine.width * self.engine.height - self.engine.n_cubes
        refusal = self.admission.refusal(request, free, self.stopping.is_set())
        if refusal is not None:
            _reply(query, self.keys.join, m.Refused(refusal))
            return
        agent = self.admission.welcome(request, self.engine.n_agents, time.monotonic())
        log.info("agent %d (%s, %s, %r) welcomed", agent.id, m.COLOURS[agent.colour], agent.learner, agent.label)
        _reply(query, self.keys.join, m.Welcome(agent.id, agent.colour, agent.token, self.config.run,
                                                [int(s) for s in self.world_seeds], self.engine.tick,
                                                self.config.rules.as_dict(), agent.tick_key, self.link_path))

    def _link(self, link, hello: bytes) -> None:
        """A worker's local link: it carries the hot messages of the agent whose token it shows,
        welcomed and not yet attached (the worker links before it declares its liveliness)."""
        try:
            request = m.decode(hello, m.LinkRequest)
            agent = self.agents.get(request.agent)
            if agent is None or agent.attached or agent.link is not None:
                raise m.ProtocolError("agent", f"agent {request.agent} is not waiting to be attached")
            if not secrets.compare_digest(request.token, agent.token):
                raise m.ProtocolError("token", f"wrong token for agent {request.agent}")
        except m.ProtocolError as error:
            self._reject(error, "a local link")
            link.put(m.encode(m.Failed(str(error))))
            link.undeclare()
            return
        link.key = self.keys.action(agent.id)
        agent.link = link
        link.put(m.encode(m.Done("link", {"agent": agent.id})))

    def _alive(self, sample) -> None:
        agent = self.agents.get(self.keys.agent_of(sample.key_expr))
        if agent is None:
            return
        if str(sample.kind).endswith("PUT"):
            agent.ready = True
            self.admit()
        else:
            self.remove(agent, "left", "its worker is gone")

    def admit(self) -> None:
        """Between tries, attach whoever may attach now."""
        if not self._playing:
            self._boundary()

    def _attach_ready(self, try_start: bool = False) -> None:
        """Attach welcomed agents whose worker is ready, in id order (ids are engine slots).
        Orchestrated, others than those expected only at a try's start (docs/runtime.md)."""
        only_expected = self.config.orchestrated and not try_start
        while (agent := self.admission.next_to_attach(self.engine.n_agents, only_expected)) is not None:
            self.core.add_agent(agent.colour)  # its first tick begins a try
            self.admission.attach(agent)
            agent.publisher = agent.link or \
                self.session.declare_publisher(self.keys.tick(agent.id), congestion_control=RELIABLE)
            self._event("attached", agent)

    def _expire_pending(self) -> None:
        """A welcomed agent that never got ready gives up its id, and one that went before its
        turn its slot, in id order (the slot is used and freed)."""
        while True:
            if (colour := self.admission.take_gone(self.engine.n_agents)) is not None:
                self._give_up_slot(colour)
            elif (agent := self.admission.next_expired(self.engine.n_agents, time.monotonic())) is not None:
                self._give_up_slot(agent.colour)
                self._forget(agent)
                log.warning("agent %d never got ready; its id is given up", agent.id)
                self._event("expired", agent, "its worker never got ready")
            else:
                return

    def _give_up_slot(self, colour: int) -> None:
        self.core.remove_agent(self.core.add_agent(colour))

    def remove(self, agent: Agent, kind: str, reason: str) -> None:
        """The agent is out: its cell is freed now, or at the next tick boundary while a tick is played."""
        if agent.id not in self.agents:
            return
        if self._playing:
            self._leaving.setdefault(agent.id, (kind, reason))
            self._awaiting.pop(agent.id, None)  # no need to wait out its deadline
            return
        self._drop(agent, kind, reason)

    def _forget(self, agent: Agent) -> None:
        """The agent is no longer the world's; a link it opened before it was attached closes
        with it (once attached, its link is its publisher, closed with that)."""
        self.admission.forget(agent)
        if agent.link is not None and not agent.attached:
            agent.link.undeclare()

    def _drop(self, agent: Agent, kind: str, reason: str) -> None:
        self._forget(agent)
        if agent.attached:
            self.core.remove_agent(agent.id)
            if kind != "left" and agent.publisher is not None:
                agent.publisher.put(agent.sign(m.Stop(reason)))
            agent.publisher.undeclare()
        elif agent.id == self.engine.n_agents:  # welcomed, never attached: give up the slot
            self._give_up_slot(agent.colour)
        else:  # behind a lower id still waiting
            self.admission.gone_before_its_turn(agent)
        log.info("agent %d %s: %s", agent.id, kind, reason)
        self._event(kind, agent, reason)

    def _stop_everyone(self, reason: str) -> None:
        self._stopped = [a.id for a in self.agents.values() if a.attached]
        for agent in list(self.agents.values()):
            self.remove(agent, "detached", reason)

    def _await_departures(self, timeout: float = 3.0) -> None:
        """After `stop`, give the agents a moment to go (their tokens vanish) before the world's
        own token does: a worker then sees its `stop` before it sees the world gone."""
        waiting, due = {self.keys.alive(a) for a in self._stopped}, time.monotonic() + timeout
        while waiting:
            item = self.inbox.next(due)
            if item is None:
                break
            kind, payload = item
            if kind == "alive" and not str(payload.kind).endswith("PUT"):
                waiting.discard(str(payload.key_expr))

    # ------------------------------------------------------------ messages from agents

    def _agent_message(self, hot: tuple[str, bytes], tick: int | None, answers: dict | None) -> None:
        """An action or a leave (its key, its bytes); `answers` collects the actions of tick
        `tick`, if one is played."""
        key, payload = hot
        try:
            message = m.decode(payload, *self._answers)
            agent = self._sender(key, message.agent)
            if not secrets.compare_digest(message.token, agent.token):
                raise m.ProtocolError("token", f"wrong token for agent {message.agent}")
            if isinstance(message, m.Leave):
                self.remove(agent, "left", "it asked to leave")
                return
            expected = self._awaited(agent.id, message.tick, tick, answers)
            self._take(agent.id, m.actions_of(message, self.batch), expected, answers)
        except m.ProtocolError as error:
            self._reject(error, key)

    def _linked_message(self, hot: tuple[str, bytes], tick: int | None, answers: dict | None) -> None:
        """A frame of an agent's local link: bare actions (its link shows whose), or a message
        as over zenoh."""
        key, payload = hot
        if not link_frames.is_bare(payload):
            self._agent_message(hot, tick, answers)
            return
        try:
            agent = self._sender(key, self.admission.sender_of(key))
            frame_tick, actions = link_frames.read_actions(payload, self.batch)
            self._take(agent.id, actions, self._awaited(agent.id, frame_tick, tick, answers), answers)
        except m.ProtocolError as error:
            self._reject(error, key)

    def _sender(self, key: str, agent_id: int | None) -> Agent:
        """The attached agent `agent_id`, whose messages come on `key`, or ProtocolError."""
        agent = self.agents.get(agent_id)
        if self.admission.sender_of(key) != agent_id or agent is None or not agent.attached:
            raise m.ProtocolError("agent", f"agent {agent_id} on key {key} is not attached there")
        return agent

    @staticmethod
    def _awaited(agent_id: int, message_tick: int, tick: int | None, answers: dict | None) -> str:
        """WAIT or ACK: what `answers` awaits of the agent for tick `tick`, or ProtocolError (stale)."""
        expected = None if answers is None else answers.get(agent_id)
        if message_tick != tick or not isinstance(expected, str):  # WAIT or ACK; else answered already
            raise m.ProtocolError("stale", f"action of agent {agent_id} for tick {message_tick}, not awaited now")
        return expected

    @staticmethod
    def _take(agent_id: int, actions: np.ndarray | None, expected: str, answers: dict) -> None:
        if (actions is None) != (expected == ACK):
            raise m.ProtocolError("field", "an action answers a perception; None answers a reward only")
        answers[agent_id] = actions

    def _reject(self, error: m.ProtocolError, where: str) -> None:
        self.rejections[error.kind] += 1
        log.debug("rejected on %s: %s", where, error)

    def _collect(self, tick: int, answers: dict) -> None:
        """Wait until every agent in `answers` (WAIT or ACK) has answered tick `tick`, or the deadline."""
        self._awaiting = answers
        due = time.monotonic() + self.config.deadline
        while any(isinstance(v, str) for v in answers.values()):
            item = self.inbox.next(due)
            if item is None:
                break
            if item[0] == LINKED:
                self._linked_message(item[1], tick, answers)
            elif item[0] == HOT:
                self._agent_message(item[1], tick, answers)
            else:
                self._handle(item)
        self._awaiting = {}

    # ------------------------------------------------------------ playing

    def play_try(self, ticks: int, start, place: bool = True) -> np.ndarray:
        """A try of `ticks` ticks from a map (None: random placement), or, without `place`, more
        ticks of the current one; fusions per tick and world."""
        self._boundary(try_start=True)
        self._playing = True
        try:
            if place:  # agents may have joined or left by hand (igrl attach): a map places those it has
                self.core.begin_try(start, agents_may_differ=True)
            fusions = np.zeros((ticks, self.batch), dtype=np.int64)
            for t in range(ticks):
                if self.stopping.is_set():
                    return fusions[:t]
                fusions[t] = self._tick()
            return fusions
        finally:
            self._playing = False
            self._boundary()

    def _boundary(self, try_start: bool = False) -> None:
        """Between ticks: agents that left go, agents that are ready come in."""
        if self._leaving:
            for agent_id, (kind, reason) in list(self._leaving.items()):
                if agent_id in self.agents:
                    self._drop(self.agents[agent_id], kind, reason)
            self._leaving.clear()
        if self.admission.pending:  # welcomed agents not attached yet
            self._expire_pending()
            self._attach_ready(try_start)

    def _tick(self) -> np.ndarray:
        self._boundary()
        roster = self.admission.roster
        agents = [a for a in roster if a.id not in self._leaving] if self._leaving else roster
        core = self.core
        tick = core.tick
        raw = core.perceive()
        answers = {}
        for agent in agents:
            a = agent.id
            agent.send_tick(tick, raw[:, a], core.owed(a), core.starts(a))
            answers[a] = WAIT
        self._collect(tick, answers)
        actions = core.no_actions()
        for agent_id, action in answers.items():
            agent = self.agents.get(agent_id)
            if agent is None or agent_id in self._leaving:
                continue
            if type(action) is str:  # WAIT: no answer in time
                self._missed(agent)
            else:
                actions[:, agent_id] = action
                agent.misses, agent.acted = 0, tick
        fusions = core.resolve(actions)
        total = int(fusions.sum())
        self.fusions += total
        self._window.append(total)
        self._ticks_since += 1
        if self.view:
            self._view.put(m.encode(m.View(self.engine.tick, render_map(self.engine.snapshot(0)))))
        self._publish_metrics()
        return fusions

    def _missed(self, agent: Agent) -> None:
        agent.misses += 1
        self.missed += 1
        if agent.misses >= self.config.max_misses:
            self.remove(agent, "detached", f"missed {agent.misses} deadlines in a row")

    def flush(self) -> int:
        """Send every attached agent the reward of its last action, and wait for the acks."""
        answers = {}
        for agent in self.attached():
            agent.send_tick(self.engine.tick, None, self.core.owed(agent.id), False)
            answers[agent.id] = ACK
        self._playing = True
        try:
            self._collect(self.engine.tick, answers)
        finally:
            self._playing = False
            self._boundary()
        return sum(1 for v in answers.values() if v is None)

    def _publish_metrics(self) -> None:
        now = time.monotonic()
        if now < self._metrics_at + self.config.metrics_every:
            return
        rate = self._ticks_since / (now - self._metrics_at)
        window = self._window[-1000:]
        efficiency = 1000.0 * sum(window) / len(window) / self.batch if window else None
        self._metrics.put(m.encode(m.Metrics(self.engine.tick, self.fusions, rate, len(self.attached()),
                                             dict(self.rejections), self.missed, efficiency)))
        self._window = window
        self._ticks_since = 0
        self._metrics_at = now

    def _event(self, kind: str, agent: Agent, reason: str = "") -> None:
        acted = agent.acted if kind in ("left", "detached") else None
        self._events.put(m.encode(m.Event(kind, agent.id, agent.colour, self.engine.tick, reason, agent.label, acted)))

    # ------------------------------------------------------------ control

    def _control(self, query) -> None:
        try:
            request = m.decode(_payload(query), m.Control)
            result = control.OPS[request.op](self, request.args)
            _reply(query, self.keys.control, m.Done(request.op, result))
        except m.ProtocolError as error:
            self._reject(error, "control")
            _reply(query, self.keys.control, m.Failed(str(error)))


def _payload(query) -> bytes:
    return b"" if query.payload is None else query.payload.to_bytes()


def _reply(query, key: str, message: m.Message) -> None:
    with query:
        query.reply(key, m.encode(message))


def run_world(config: WorldConfig) -> int:
    """Open a session, serve until shut down or signalled, close everything."""
    with open_session(config.listen, config.connect) as session:
        service = WorldService(config, session)
        def on_signal(*_) -> None:
            service.stopping.set()
            service.inbox.interrupt()

        previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            service.serve()
        finally:
            service.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
    return 0
