"""The world service: one world (B = 1) in lockstep over zenoh, wrapping the same engine
and perception as the in-process runtime (docs/protocol.md has the sequences).

Everything arrives in one inbox, fed by zenoh callbacks that only enqueue: join and
control queries, agents' actions and leaves, agents' liveliness.  The main thread takes
from it.  A tick, while a try is played:

    at the tick boundary: welcome joins, attach agents that are ready, free the cells of
                          agents that left
    send each attached agent its own Tick (raw perception, reward of its last action,
                          whether a try begins)
    wait for every attached agent's Action, until the deadline; a late agent does not act
                          this tick (like a fused agent) and is detached after
                          `max_misses` misses in a row
    resolve the tick with the engine

A malformed, stale or forged message is rejected, logged and counted by kind (metrics):
it never changes the world.
"""

from __future__ import annotations

import logging
import queue
import secrets
import signal
import threading
import time
from collections import Counter
from dataclasses import asdict, dataclass, field

import numpy as np

from protocol import messages as m
from protocol.keys import Keys
from protocol.seeds import world_seed
from protocol.session import RELIABLE, open_session

from .engine import NO_ACTION, CubeWorld
from .maps import MapError, parse_map, render_map
from .perception import perceive
from .rules import Rules, alternating_colours, fits

log = logging.getLogger("igrl.world")
READY_TIMEOUT = 10.0  # seconds a welcomed agent has to declare its liveliness token
MAX_AGENTS = 4096
WAIT, ACK = "wait", "ack"  # what an awaited answer is: an action, or the ack of a reward-only tick


@dataclass(frozen=True)
class WorldConfig:
    """How a world service starts (the orchestrator may reconfigure the grid later)."""

    run: str = "main"
    seed: int = 0
    """Run seed; this world plays world `world` of it (protocol.seeds.world_seed)."""
    world: int = 0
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
    metrics_every: float = 1.0


@dataclass
class Agent:
    id: int
    colour: int
    token: str
    learner: str
    label: str
    welcomed: float
    attached: bool = False
    ready: bool = False
    owed: float = 0.0  # reward of its last action, not yet sent
    new_try: bool = True
    misses: int = 0
    publisher: object = None


class WorldService:
    def __init__(self, config: WorldConfig, session) -> None:
        self.config, self.session = config, session
        self.keys = Keys(config.run)
        self.world_seed = world_seed(config.seed, config.world)
        self.engine = CubeWorld(config.width, config.height, [self.world_seed], [],
                                alternating_colours(config.cubes), config.rules)
        self.agents: dict[int, Agent] = {}
        self._roster: list[Agent] = []  # the attached agents, by id
        self._action_keys: dict[str, int] = {}  # their action keys, parsed once
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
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
        self._declared = [
            s.declare_queryable(self.keys.join, lambda q: self.inbox.put(("join", q))),
            s.declare_queryable(self.keys.control, lambda q: self.inbox.put(("control", q))),
            s.declare_subscriber(self.keys.every_action, lambda x: self.inbox.put(("action", x))),
            s.liveliness().declare_subscriber(self.keys.every_alive, lambda x: self.inbox.put(("alive", x))),
        ]
        self._metrics = s.declare_publisher(self.keys.metrics)
        self._events = s.declare_publisher(self.keys.events, congestion_control=RELIABLE)
        self._view = s.declare_publisher(self.keys.view)
        self._token = s.liveliness().declare_token(self.keys.world_alive)

    # ------------------------------------------------------------ the main loop

    def serve(self) -> None:
        """Handle requests until shut down (a control request, or `stopping` set)."""
        log.info("world %s listening (world seed %d)", self.config.run, self.world_seed)
        while not self.stopping.is_set():
            if self.config.free_run and self._attached() and not self._deferred:
                self._play_try(self.config.free_run, None)
                continue
            if self._deferred:
                self._handle(self._deferred.pop(0))
                continue
            try:
                item = self.inbox.get(timeout=0.2)
            except queue.Empty:
                self._boundary()
                self._publish_metrics()
                continue
            self._handle(item)
        self._stop_everyone("the world shuts down")
        self._await_departures()

    def close(self) -> None:
        for declared in self._declared:
            declared.undeclare()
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
        elif kind == "action":
            self._agent_message(payload, None, None)

    def _attached(self) -> list[Agent]:
        return self._roster

    # ------------------------------------------------------------ joining and leaving

    def _join(self, query) -> None:
        try:
            request = m.decode(_payload(query), m.JoinRequest)
        except m.ProtocolError as error:
            self._reject(error, "join")
            _reply(query, self.keys.join, m.Failed(str(error)))
            return
        present = len(self.agents)
        free = self.engine.width * self.engine.height - self.engine.n_cubes - present
        if self.stopping.is_set() or present >= MAX_AGENTS or free < 1:
            _reply(query, self.keys.join, m.Refused("the world is full" if free < 1 or present >= MAX_AGENTS
                                                    else "the world is shutting down"))
            return
        agent = Agent(self._next_id(), request.colour, secrets.token_hex(8), request.learner, request.label,
                      time.monotonic())
        self.agents[agent.id] = agent
        log.info("agent %d (%s, %s, %r) welcomed", agent.id, m.COLOURS[agent.colour], agent.learner, agent.label)
        _reply(query, self.keys.join, m.Welcome(agent.id, agent.colour, agent.token, self.config.run,
                                                self.world_seed, self.engine.tick, asdict(self.config.rules)))

    def _next_id(self) -> int:
        return max(self.engine.n_agents, max(self.agents, default=-1) + 1)

    def _alive(self, sample) -> None:
        agent = self.agents.get(self.keys.agent_of(sample.key_expr))
        if agent is None:
            return
        if str(sample.kind).endswith("PUT"):
            agent.ready = True
            if not self._playing:
                self._boundary()
        else:
            self._remove(agent, "left", "its worker is gone")

    def _attach_ready(self) -> None:
        """Attach welcomed agents whose worker is ready, in id order (ids are engine slots)."""
        for agent in sorted(self.agents.values(), key=lambda a: a.id):
            if agent.attached:
                continue
            if not agent.ready or agent.id != self.engine.n_agents:
                return
            self.engine.add_agent(agent.colour)
            agent.attached, agent.new_try, agent.misses = True, True, 0
            self._roster.append(agent)
            self._action_keys[self.keys.action(agent.id)] = agent.id
            agent.publisher = self.session.declare_publisher(self.keys.tick(agent.id), congestion_control=RELIABLE)
            self._event("attached", agent)

    def _expire_pending(self) -> None:
        """A welcomed agent that never got ready gives up its id (the slot is used and freed)."""
        now = time.monotonic()
        for agent in sorted(self.agents.values(), key=lambda a: a.id):
            if agent.attached or agent.ready or now - agent.welcomed < READY_TIMEOUT:
                continue
            if agent.id == self.engine.n_agents:
                self.engine.add_agent(agent.colour)
                self.engine.remove_agent(agent.id)
                del self.agents[agent.id]
                log.warning("agent %d never got ready; its id is given up", agent.id)

    def _remove(self, agent: Agent, kind: str, reason: str) -> None:
        """The agent is out: its cell is freed now, or at the next tick boundary while a tick is played."""
        if agent.id not in self.agents:
            return
        if self._playing:
            self._leaving.setdefault(agent.id, (kind, reason))
            self._awaiting.pop(agent.id, None)  # no need to wait out its deadline
            return
        self._drop(agent, kind, reason)

    def _drop(self, agent: Agent, kind: str, reason: str) -> None:
        del self.agents[agent.id]
        if agent.attached:
            self._roster.remove(agent)
            self._action_keys.pop(self.keys.action(agent.id), None)
            self.engine.remove_agent(agent.id)
            if kind != "left" and agent.publisher is not None:
                agent.publisher.put(m.encode(m.Stop(reason)))
            agent.publisher.undeclare()
        elif agent.id == self.engine.n_agents:  # welcomed, never attached: give up the slot
            self.engine.add_agent(agent.colour)
            self.engine.remove_agent(agent.id)
        log.info("agent %d %s: %s", agent.id, kind, reason)
        self._event(kind, agent, reason)

    def _stop_everyone(self, reason: str) -> None:
        self._stopped = [a.id for a in self.agents.values() if a.attached]
        for agent in list(self.agents.values()):
            self._remove(agent, "detached", reason)

    def _await_departures(self, timeout: float = 3.0) -> None:
        """After `stop`, give the agents a moment to go (their tokens vanish) before the world's
        own token does: a worker then sees its `stop` before it sees the world gone."""
        waiting, due = {self.keys.alive(a) for a in self._stopped}, time.monotonic() + timeout
        while waiting and time.monotonic() < due:
            try:
                kind, payload = self.inbox.get(timeout=max(0.0, due - time.monotonic()))
            except queue.Empty:
                break
            if kind == "alive" and not str(payload.kind).endswith("PUT"):
                waiting.discard(str(payload.key_expr))

    # ------------------------------------------------------------ messages from agents

    def _agent_message(self, sample, tick: int | None, answers: dict | None) -> None:
        """An action or a leave; `answers` collects the actions of tick `tick`, if one is played."""
        try:
            message = m.decode(_sample_payload(sample), m.Action, m.Leave)
            agent = self.agents.get(message.agent)
            key = str(sample.key_expr)
            if (self._action_keys.get(key) if key in self._action_keys else self.keys.agent_of(key)) != message.agent \
                    or agent is None or not agent.attached:
                raise m.ProtocolError("agent", f"agent {message.agent} on key {sample.key_expr} is not attached there")
            if not secrets.compare_digest(message.token, agent.token):
                raise m.ProtocolError("token", f"wrong token for agent {message.agent}")
            if isinstance(message, m.Leave):
                self._remove(agent, "left", "it asked to leave")
                return
            expected = None if answers is None else answers.get(message.agent)
            if message.tick != tick or expected not in (WAIT, ACK):
                raise m.ProtocolError("stale", f"action of agent {message.agent} for tick {message.tick}, "
                                      "not awaited now")
            if (message.action is None) != (expected == ACK):
                raise m.ProtocolError("field", "an action answers a perception; None answers a reward only")
            answers[message.agent] = message.action
        except m.ProtocolError as error:
            self._reject(error, str(sample.key_expr))

    def _reject(self, error: m.ProtocolError, where: str) -> None:
        self.rejections[error.kind] += 1
        log.debug("rejected on %s: %s", where, error)

    def _collect(self, tick: int, answers: dict) -> None:
        """Wait until every agent in `answers` (WAIT or ACK) has answered tick `tick`, or the deadline."""
        self._awaiting = answers
        due = time.monotonic() + self.config.deadline
        while any(isinstance(v, str) for v in answers.values()):
            left = due - time.monotonic()
            if left <= 0:
                break
            try:
                item = self.inbox.get(timeout=left)
            except queue.Empty:
                break
            if item[0] == "action":
                self._agent_message(item[1], tick, answers)
            else:
                self._handle(item)
        self._awaiting = {}

    # ------------------------------------------------------------ playing

    def _play_try(self, ticks: int, start) -> list[int]:
        """A try of `ticks` ticks from a map (None: random placement); fusions per tick."""
        self._boundary()
        self._playing = True
        try:
            if start is None:
                self.engine.place_randomly()
            else:  # agents may have joined or left by hand (igrl attach): the map places those it has
                self.engine.load_map(start, agents_may_differ=True)
            for agent in self._attached():
                agent.new_try = True
            fusions = []
            for _ in range(ticks):
                if self.stopping.is_set():
                    break
                fusions.append(self._tick())
            return fusions
        finally:
            self._playing = False
            self._boundary()

    def _boundary(self) -> None:
        """Between ticks: agents that left go, agents that are ready come in."""
        if self._leaving:
            for agent_id, (kind, reason) in list(self._leaving.items()):
                if agent_id in self.agents:
                    self._drop(self.agents[agent_id], kind, reason)
            self._leaving.clear()
        if len(self._roster) != len(self.agents):  # welcomed agents not attached yet
            self._expire_pending()
            self._attach_ready()

    def _tick(self) -> int:
        self._boundary()
        agents = [a for a in self._roster if a.id not in self._leaving] if self._leaving else self._roster
        tick = self.engine.tick
        raw = perceive(self.engine).raw[0].tolist()
        answers = {}
        for agent in agents:
            agent.publisher.put(m.encode(m.Tick(tick, raw[agent.id], agent.owed, agent.new_try)))
            agent.owed, agent.new_try = 0.0, False
            answers[agent.id] = WAIT
        self._collect(tick, answers)
        actions = np.full((1, self.engine.n_agents), NO_ACTION, dtype=np.int64)
        for agent_id, action in answers.items():
            agent = self.agents.get(agent_id)
            if agent is None or agent_id in self._leaving:
                continue
            if action == WAIT:
                self._missed(agent)
            else:
                actions[0, agent_id] = action
                agent.misses = 0
        result = self.engine.step(actions)
        rewards = result.rewards[0].tolist()
        for agent in self._roster:
            agent.owed = rewards[agent.id]
        fusions = int(result.fusions[0])
        self.fusions += fusions
        self._window.append(fusions)
        self._ticks_since += 1
        if self.view:
            self._view.put(m.encode(m.View(self.engine.tick, render_map(self.engine.snapshot()))))
        self._publish_metrics()
        return fusions

    def _missed(self, agent: Agent) -> None:
        agent.misses += 1
        self.missed += 1
        if agent.misses >= self.config.max_misses:
            self._remove(agent, "detached", f"missed {agent.misses} deadlines in a row")

    def _flush(self) -> int:
        """Send every attached agent the reward of its last action, and wait for the acks."""
        answers = {}
        for agent in self._attached():
            agent.publisher.put(m.encode(m.Tick(self.engine.tick, None, agent.owed, False)))
            agent.owed = 0.0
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
        efficiency = 1000.0 * sum(window) / len(window) if window else None
        self._metrics.put(m.encode(m.Metrics(self.engine.tick, self.fusions, rate, len(self._attached()),
                                             dict(self.rejections), self.missed, efficiency)))
        self._window = window
        self._ticks_since = 0
        self._metrics_at = now

    def _event(self, kind: str, agent: Agent, reason: str = "") -> None:
        self._events.put(m.encode(m.Event(kind, agent.id, agent.colour, self.engine.tick, reason, agent.label)))

    # ------------------------------------------------------------ control

    def _control(self, query) -> None:
        try:
            request = m.decode(_payload(query), m.Control)
            result = getattr(self, f"_op_{request.op}")(request.args)
            _reply(query, self.keys.control, m.Done(request.op, result))
        except m.ProtocolError as error:
            self._reject(error, "control")
            _reply(query, self.keys.control, m.Failed(str(error)))
        except (ValueError, KeyError, TypeError, MapError) as error:
            _reply(query, self.keys.control, m.Failed(f"{type(error).__name__}: {error}"))

    def _op_configure(self, args: dict) -> dict:
        width, height, cubes = int(args["width"]), int(args["height"]), [int(c) for c in args["cubes"]]
        if any(c not in (0, 1) for c in cubes):
            raise ValueError("cube colours are 0 (yellow) or 1 (blue)")
        if not fits(width, height, len(self._attached()), len(cubes)):
            raise ValueError(f"{len(self._attached())} agents and {len(cubes)} cubes do not fit {width}x{height}")
        self.engine = self.engine.resized(width, height, cubes)
        if args.get("tick") is not None:
            self.engine.tick = int(args["tick"])
        return {"tick": self.engine.tick}

    def _op_try(self, args: dict) -> dict:
        ticks = int(args["ticks"])
        if not 1 <= ticks <= 10_000_000:
            raise ValueError(f"a try lasts 1..10000000 ticks, got {ticks}")
        start = parse_map(args["map"], "control try map") if args.get("map") is not None else None
        missed = self.missed
        fusions = self._play_try(ticks, start)
        return {"fusions": fusions, "tick": self.engine.tick, "missed": self.missed - missed}

    def _op_flush(self, args: dict) -> dict:
        return {"acked": self._flush(), "tick": self.engine.tick}

    def _op_status(self, args: dict) -> dict:
        return {
            "tick": self.engine.tick, "world_seed": self.world_seed, "width": self.engine.width,
            "height": self.engine.height, "fusions": self.fusions, "missed": self.missed,
            "rejections": dict(self.rejections),
            "agents": [{"agent": a.id, "colour": a.colour, "learner": a.learner, "label": a.label,
                        "attached": a.attached} for a in sorted(self.agents.values(), key=lambda a: a.id)],
        }

    def _op_remove(self, args: dict) -> dict:
        agent = self.agents.get(int(args["agent"]))
        if agent is None:
            raise ValueError(f"no agent {args['agent']} in the world")
        self._remove(agent, "detached", str(args.get("reason", "removed by the orchestrator")))
        return {}

    def _op_view(self, args: dict) -> dict:
        self.view = bool(args.get("on", True))
        return {"on": self.view}

    def _op_shutdown(self, args: dict) -> dict:
        self.stopping.set()
        return {"tick": self.engine.tick}


def _payload(query) -> bytes:
    return b"" if query.payload is None else query.payload.to_bytes()


def _sample_payload(sample) -> bytes:
    return sample.payload.to_bytes()


def _reply(query, key: str, message: m.Message) -> None:
    with query:
        query.reply(key, m.encode(message))


def run_world(config: WorldConfig) -> int:
    """Open a session, serve until shut down or signalled, close everything."""
    with open_session(config.listen, config.connect) as session:
        service = WorldService(config, session)
        previous = {s: signal.signal(s, lambda *_: service.stopping.set()) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            service.serve()
        finally:
            service.close()
            for s, handler in previous.items():
                signal.signal(s, handler)
    return 0
