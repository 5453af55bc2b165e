"""Who is in the world service's worlds: agents welcomed (an id and a token each), made ready
by their worker (its liveliness token), attached in id order (ids are the engine's slots,
so an agent attaches only once every lower id has), and out.  Pure bookkeeping, no I/O: the
world service does the messaging around it (`world_service.service`)."""

from __future__ import annotations

import secrets
from dataclasses import dataclass

from protocol import link_frames
from protocol import messages as m
from protocol.keys import Keys

READY_TIMEOUT = 1.5  # seconds a welcomed agent has to declare its liveliness token
MAX_AGENTS = 4096
MAX_PENDING = 64  # welcomed agents not yet attached
MAX_EXPECTED = 64  # workers an orchestrator announced (control expect) and not attached yet


@dataclass
class Agent:
    id: int
    colour: int
    token: str
    learner: str
    label: str
    welcomed: float
    tick_key: bytes = b""
    """The key of the MAC on this agent's ticks and stops (messages.encode_signed)."""
    signed: int = 0
    """Ticks and stops sent to it so far: the last one's number."""

    attached: bool = False
    ready: bool = False
    misses: int = 0
    acted: int | None = None
    """The last tick whose action the world took from it (what a replay needs of a leave)."""
    publisher: object = None
    link: object = None
    """Its worker's local link (protocol.local_link.Link), if it has one: its publisher once attached."""

    def sign(self, message) -> bytes:
        """The next message to this agent, numbered and signed."""
        self.signed += 1
        return m.encode_signed(message, self.tick_key, self.signed)

    def send_tick(self, tick: int, obs, reward, new_try: bool) -> None:
        """Its tick (`obs` None: reward-only) as a bare frame on its local link, or signed."""
        if self.publisher is self.link:
            self.publisher.put(link_frames.ticks_frame(tick, obs, reward, new_try))
        else:
            self.publisher.put(self.sign(m.tick_for(tick, obs, reward, new_try)))


class Admission:
    def __init__(self, keys: Keys, batch: int) -> None:
        self.keys, self.batch = keys, batch
        self.agents: dict[int, Agent] = {}
        self.roster: list[Agent] = []  # the attached agents, by id
        self.expected: set[str] = set()  # labels of the workers an orchestrator is starting (control expect)
        self._action_keys: dict[str, int] = {}  # their action keys, parsed once
        self._next_id = 0  # ids are never handed out twice
        self._gone: dict[int, int] = {}  # id -> colour: welcomed agents that went before their slot's turn

    @property
    def pending(self) -> bool:
        """Some welcomed agents are not attached yet, or a slot is to be given up in its turn."""
        return len(self.roster) != len(self.agents) or bool(self._gone)

    def refusal(self, request: m.JoinRequest, free_cells: int, stopping: bool) -> str | None:
        """Why a join cannot be welcomed, or None."""
        if request.batch not in (self.batch, m.ANY_BATCH):
            worlds = f"{self.batch} world{'s' if self.batch != 1 else ''}"
            return (f"this world plays {worlds} at once and an agent plays its part in all of them: join "
                    f"with batch = {self.batch} (this join has {request.batch}; docs/protocol.md, section 5)")
        if stopping:
            return "the world is shutting down"
        if free_cells < len(self.agents) + 1 or len(self.agents) >= MAX_AGENTS:
            return "the world is full"
        if len(self.agents) - len(self.roster) >= MAX_PENDING:
            return f"{MAX_PENDING} agents are joining already; try again in a moment"
        return None

    def welcome(self, request: m.JoinRequest, slots: int, now: float) -> Agent:
        """A new agent with the next id (past the engine's `slots` and every id welcomed before)."""
        agent_id = max(slots, self._next_id)
        self._next_id = agent_id + 1
        agent = Agent(agent_id, request.colour, secrets.token_hex(8), request.learner, request.label, now,
                      secrets.token_bytes(32))
        self.agents[agent.id] = agent
        return agent

    def _first_waiting(self, slots: int) -> Agent | None:
        """The welcomed agent of lowest id not attached, if its id is the engine's next slot."""
        waiting = [a for a in self.agents.values() if not a.attached]
        first = min(waiting, key=lambda a: a.id, default=None)
        return first if first is not None and first.id == slots else None

    def expect(self, label: str) -> None:
        """A worker with this label is coming: attach it once ready (see next_to_attach)."""
        if len(self.expected) >= MAX_EXPECTED:
            raise ValueError(f"{MAX_EXPECTED} workers are expected already")
        self.expected.add(label)

    def next_to_attach(self, slots: int, only_expected: bool = False) -> Agent | None:
        """The next agent to attach: the first waiting one, once ready; `only_expected`, only
        while an expected agent is waiting, at or behind it (ids attach in order)."""
        agent = self._first_waiting(slots)
        if agent is None or not agent.ready:
            return None
        if only_expected and not any(a.label in self.expected for a in self.agents.values() if not a.attached):
            return None
        return agent

    def next_expired(self, slots: int, now: float) -> Agent | None:
        agent = self._first_waiting(slots)
        return agent if agent is not None and not agent.ready and now - agent.welcomed >= READY_TIMEOUT else None

    def gone_before_its_turn(self, agent: Agent) -> None:
        """A welcomed agent behind a lower id still waiting is out: its slot is given up in its turn."""
        self._gone[agent.id] = agent.colour

    def take_gone(self, slots: int) -> int | None:
        """The colour of the agent that went before the engine's next slot came, if one did."""
        return self._gone.pop(slots, None)

    def attach(self, agent: Agent) -> None:
        agent.attached, agent.misses = True, 0
        self.expected.discard(agent.label)
        self.roster.append(agent)
        self._action_keys[self.keys.action(agent.id)] = agent.id

    def forget(self, agent: Agent) -> None:
        """The agent is out."""
        del self.agents[agent.id]
        if agent.attached:
            self.roster.remove(agent)
            self._action_keys.pop(self.keys.action(agent.id), None)

    def sender_of(self, key: str) -> int | None:
        """The agent id an action key belongs to (None when the key names no agent)."""
        return self._action_keys.get(key) if key in self._action_keys else self.keys.agent_of(key)
