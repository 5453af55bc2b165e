"""Every message of the runtime as a small named type, and the one codec (msgpack).

A message on the wire is a msgpack map with the protocol version under "v", the message
type under "type", and the type's fields (docs/protocol.md lists them all).  A world of
B > 1 worlds trades one `ticks` / `actions` message per agent and tick whose per-world
fields are packed binary arrays (`obs` uint16, `reward` float64, `actions` uint8, little-
endian, one entry per world); a world of one keeps the scalar `tick` / `action`.  `decode`
turns any payload into a message of an accepted type or raises ProtocolError, whose
`kind` says why (the world counts rejections by kind):

    garbage    not a msgpack map
    oversized  longer than MAX_MESSAGE_BYTES
    version    another protocol version
    type       an unknown type, or one not accepted on this key
    field      a field missing, of the wrong type or out of range
    agent      an agent id that does not match the key it came on, or an unknown agent
    token      a wrong token for that agent
    stale      an action for another tick than the one being played
"""

from __future__ import annotations

import hmac
import math
import threading
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import msgpack
import numpy as np

PROTOCOL_VERSION = 2
"""2: worlds batched (join `batch`, welcome `world_seeds`, `ticks` / `actions`, tables per world)."""
MAX_MESSAGE_BYTES = 1 << 16
MAX_TABLE_BYTES = 1 << 26
"""The limit of the messages that carry tables or a try's fusions (policy, policy_set, done)."""
MAX_BATCH = 4096
"""Worlds one world service runs at most: a `ticks` message stays under MAX_MESSAGE_BYTES."""
ANY_BATCH = 0
"""A join's batch for an agent that plays as many worlds as the world has (igrl's worker)."""
REJECTION_KINDS = ("garbage", "oversized", "version", "type", "field", "agent", "token", "stale")
COLOURS = ("yellow", "blue")
YELLOW, BLUE = 0, 1  # colours on the wire: indices into COLOURS


class ProtocolError(ValueError):
    """A message refused; `kind` is one of REJECTION_KINDS (the world's), or "mac" (a worker's:
    a tick or stop its world did not sign)."""

    def __init__(self, kind: str, detail: str) -> None:
        super().__init__(f"{kind}: {detail}")
        self.kind, self.detail = kind, detail


# ------------------------------------------------------------------ field checks


_MISSING = object()


def _get(d: dict, name: str) -> Any:
    value = d.get(name, _MISSING)
    if value is _MISSING:
        raise ProtocolError("field", f"missing field {name!r}")
    return value


# The checks test `type(value) is ...`: msgpack gives exact ints, floats, strs and bools, and a
# bool is not an int here.  They are on the hot path of every tick, hence terse.

def int_field(d: dict, name: str, low: int, high: int) -> int:
    value = d.get(name, _MISSING)
    if type(value) is not int or not low <= value <= high:
        _get(d, name)
        raise ProtocolError("field", f"{name!r} must be an integer in {low}..{high}, got {value!r}")
    return value


def optional_int_field(d: dict, name: str, low: int, high: int) -> int | None:
    value = d.get(name, _MISSING)
    return None if value is None else int_field(d, name, low, high)


def float_field(d: dict, name: str) -> float:
    value = d.get(name, _MISSING)
    if type(value) is float:
        if math.isfinite(value):
            return value
    elif type(value) is int:
        return float(value)
    _get(d, name)
    raise ProtocolError("field", f"{name!r} must be a finite number, got {value!r}")


def bool_field(d: dict, name: str) -> bool:
    value = d.get(name, _MISSING)
    if type(value) is not bool:
        _get(d, name)
        raise ProtocolError("field", f"{name!r} must be true or false, got {value!r}")
    return value


def str_field(d: dict, name: str, longest: int = 256) -> str:
    value = d.get(name, _MISSING)
    if type(value) is not str or len(value) > longest:
        _get(d, name)
        raise ProtocolError("field", f"{name!r} must be a string of at most {longest} characters")
    return value


def table_field(d: dict, name: str) -> dict:
    value = _get(d, name)
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ProtocolError("field", f"{name!r} must be a map with string keys")
    return value


def bytes_field(d: dict, name: str) -> bytes:
    value = _get(d, name)
    if type(value) is not bytes:
        raise ProtocolError("field", f"{name!r} must be binary")
    return value


def optional_bytes_field(d: dict, name: str) -> bytes | None:
    return None if d.get(name, _MISSING) is None else bytes_field(d, name)


def seeds_field(d: dict, name: str) -> list[int]:
    return ints_field(d, name, 0, U64, MAX_BATCH, shortest=1)


def ints_field(d: dict, name: str, low: int, high: int, longest: int, shortest: int = 0) -> list[int]:
    value = _get(d, name)
    if type(value) is not list or not shortest <= len(value) <= longest or not all(
            type(v) is int and low <= v <= high for v in value):
        raise ProtocolError("field", f"{name!r} must be a list of {shortest} to {longest} integers in {low}..{high}")
    return value


U64 = 2**64 - 1
I63 = 2**63 - 1


# ------------------------------------------------------------------ messages


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


@dataclass(slots=True)
class Message:
    TYPE: ClassVar[str] = ""
    MAX_BYTES: ClassVar[int] = MAX_MESSAGE_BYTES

    @classmethod
    def read(cls, d: dict) -> Message:
        """The message from its decoded map (fields checked)."""
        raise NotImplementedError

    def body(self) -> dict:
        """The message's own fields, by name."""
        names = _FIELD_NAMES.get(type(self))
        if names is None:
            names = _FIELD_NAMES[type(self)] = tuple(f.name for f in fields(self))
        return {name: getattr(self, name) for name in names}


@dataclass(slots=True)
class JoinRequest(Message):
    """worker -> world (query on world/join): an agent asks to join."""

    TYPE: ClassVar[str] = "join"
    colour: int
    learner: str
    label: str = ""
    batch: int = 1
    """The worlds the agent plays at once: the world's batch, or ANY_BATCH."""

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "colour", 0, 1), str_field(d, "learner"), str_field(d, "label"),
                   int_field(d, "batch", 0, MAX_BATCH))


@dataclass(slots=True)
class Welcome(Message):
    """world -> worker (reply to join): the agent's id, its token and what it needs to act."""

    TYPE: ClassVar[str] = "welcome"
    agent: int
    colour: int
    token: str
    run: str
    world_seeds: list
    """One seed per world, in world order: the batch is their number."""
    tick: int
    rules: dict = field(default_factory=dict)
    tick_key: bytes = b""
    """The key of the MAC the world puts on this agent's ticks and stops (section 6), sent to it alone."""
    link: str = ""
    """The path of the world's local link socket (protocol.local_link); empty: none."""

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), int_field(d, "colour", 0, 1), str_field(d, "token", 64),
                   str_field(d, "run", 64),
                   seeds_field(d, "world_seeds"), int_field(d, "tick", 0, I63), table_field(d, "rules"),
                   bytes_field(d, "tick_key") if "tick_key" in d else b"",
                   str_field(d, "link", 4096) if "link" in d else "")


@dataclass(slots=True)
class Refused(Message):
    """world -> worker (reply to join): no place for the agent."""

    TYPE: ClassVar[str] = "refused"
    reason: str

    @classmethod
    def read(cls, d):
        return cls(str_field(d, "reason", 1024))


@dataclass(slots=True)
class Tick(Message):
    """world -> one agent (agent/<id>/tick): its raw perception of the state (None: no
    action wanted, only the reward), the reward of its last action, and whether a try begins."""

    TYPE: ClassVar[str] = "tick"
    tick: int
    obs: int | None
    reward: float
    new_try: bool

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "tick", 0, I63), optional_int_field(d, "obs", 0, 1023), float_field(d, "reward"),
                   bool_field(d, "new_try"))


@dataclass(slots=True)
class Action(Message):
    """agent -> world (agent/<id>/action): the answer to a tick (None answers a tick whose
    obs was None)."""

    TYPE: ClassVar[str] = "action"
    agent: int
    tick: int
    token: str
    action: int | None

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), int_field(d, "tick", 0, I63), str_field(d, "token", 64),
                   optional_int_field(d, "action", 0, 3))


@dataclass(slots=True)
class Ticks(Message):
    """world of B > 1 worlds -> one agent (agent/<id>/tick): a Tick for every world at once,
    `obs` (nil for a reward-only tick) as B uint16 and `reward` as B float64, little-endian."""

    TYPE: ClassVar[str] = "ticks"
    tick: int
    obs: bytes | None
    reward: bytes
    new_try: bool

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "tick", 0, I63), optional_bytes_field(d, "obs"), bytes_field(d, "reward"),
                   bool_field(d, "new_try"))

    def arrays(self, batch: int) -> tuple[np.ndarray | None, np.ndarray]:
        """(obs as int64 or None, rewards as float64), each of `batch` worlds, or ProtocolError."""
        return tick_arrays(self.obs, self.reward, batch)


def tick_arrays(obs: bytes | None, reward: bytes, batch: int) -> tuple[np.ndarray | None, np.ndarray]:
    """The packed observations (uint16, or None) and rewards (float64) of an agent's tick of `batch`
    worlds as (int64 or None, float64) arrays, or ProtocolError ("field"): of a `ticks` message,
    or of a local link's bare ticks frame (protocol.link_frames)."""
    if len(reward) != 8 * batch or (obs is not None and len(obs) != 2 * batch):
        raise ProtocolError("field", f"a ticks message of this world holds {batch} observations (uint16) and "
                            f"{batch} rewards (float64)")
    rewards = np.frombuffer(reward, dtype="<f8")
    if not np.isfinite(rewards).all():
        raise ProtocolError("field", "'reward' holds a non-finite number")
    if obs is None:
        return None, rewards
    observations = np.frombuffer(obs, dtype="<u2").astype(np.int64)
    if observations.max() > 1023:
        raise ProtocolError("field", "'obs' holds an observation over 1023")
    return observations, rewards


@dataclass(slots=True)
class Actions(Message):
    """agent -> world of B > 1 worlds (agent/<id>/action): the answer to a `ticks`, one action
    per world as B uint8 (nil answers a reward-only tick)."""

    TYPE: ClassVar[str] = "actions"
    agent: int
    tick: int
    token: str
    actions: bytes | None

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), int_field(d, "tick", 0, I63), str_field(d, "token", 64),
                   optional_bytes_field(d, "actions"))


def tick_for(tick: int, obs: np.ndarray | None, reward: np.ndarray, new_try: bool) -> Tick | Ticks:
    """What the world sends one agent: a `tick` in a world of one, a `ticks` in a batch."""
    if len(reward) == 1:
        return Tick(tick, None if obs is None else int(obs[0]), float(reward[0]), new_try)
    return Ticks(tick, None if obs is None else obs.astype("<u2").tobytes(), reward.astype("<f8").tobytes(), new_try)


def answer_for(agent: int, tick: int, token: str, actions: np.ndarray | None, batch: int) -> Action | Actions:
    """An agent's answer to `tick_for`'s message, in the same form."""
    if batch == 1:
        return Action(agent, tick, token, None if actions is None else int(actions[0]))
    return Actions(agent, tick, token, None if actions is None else actions.astype(np.uint8).tobytes())


def actions_of(message: Action | Actions, batch: int) -> np.ndarray | None:
    """The world actions of an answer, (batch,) int64, or None for an acknowledgement."""
    if type(message) is Action:
        return None if message.action is None else np.array([message.action], dtype=np.int64)
    return None if message.actions is None else world_actions(message.actions, batch)


def world_actions(packed: bytes, batch: int) -> np.ndarray:
    """An agent's packed actions (uint8) in `batch` worlds as (batch,) int64, or ProtocolError
    ("field"): of an `actions` message, or of a local link's bare actions frame."""
    if len(packed) != batch:
        raise ProtocolError("field", f"'actions' must hold {batch} actions (uint8), got {len(packed)} bytes")
    actions = np.frombuffer(packed, dtype=np.uint8)
    if actions.max() > 3:
        raise ProtocolError("field", "'actions' holds an action over 3")
    return actions.astype(np.int64)


@dataclass(slots=True)
class Leave(Message):
    """agent -> world (agent/<id>/action): the agent leaves; its cell is freed at the next tick."""

    TYPE: ClassVar[str] = "leave"
    agent: int
    token: str

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), str_field(d, "token", 64))


@dataclass(slots=True)
class LinkRequest(Message):
    """agent -> world (the first frame on a local link): this link carries the agent's hot messages."""

    TYPE: ClassVar[str] = "link"
    agent: int
    token: str

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), str_field(d, "token", 64))


@dataclass(slots=True)
class Stop(Message):
    """world -> one agent (agent/<id>/tick): the agent is out of the world (detached, removed,
    or the world shuts down); the worker saves its parameters and exits."""

    TYPE: ClassVar[str] = "stop"
    reason: str

    @classmethod
    def read(cls, d):
        return cls(str_field(d, "reason", 1024))


@dataclass(slots=True)
class PolicyGet(Message):
    """anyone -> worker (query on agent/<id>/policy): send the current parameters."""

    TYPE: ClassVar[str] = "policy_get"
    world: int | None = None
    """One world's table, or every world's (None)."""
    origin: bool = False
    """The tables the agent joined with, instead of its current ones (what a replay starts it from)."""

    @classmethod
    def read(cls, d):
        return cls(optional_int_field(d, "world", 0, MAX_BATCH - 1),
                   bool_field(d, "origin") if "origin" in d else False)


@dataclass(slots=True)
class PolicySet(Message):
    """orchestrator -> worker (query on agent/<id>/policy): replace the parameters."""

    TYPE: ClassVar[str] = "policy_set"
    MAX_BYTES: ClassVar[int] = MAX_TABLE_BYTES
    shape: list
    """[k, n_obs, n_actions]: k = 1 for one table (world `world`, or every world), k = B for one per world."""
    params: bytes
    lineage: dict = field(default_factory=dict)
    world: int | None = None

    @classmethod
    def read(cls, d):
        return cls(ints_field(d, "shape", 1, 1 << 20, 3, shortest=3), bytes_field(d, "params"),
                   table_field(d, "lineage"),
                   optional_int_field(d, "world", 0, MAX_BATCH - 1))


@dataclass(slots=True)
class Policy(Message):
    """worker -> asker (reply on agent/<id>/policy): parameters as float64 little-endian of
    shape (n_obs, n_actions), row by row, with what made them."""

    TYPE: ClassVar[str] = "policy"
    MAX_BYTES: ClassVar[int] = MAX_TABLE_BYTES
    agent: int
    learner: dict
    shape: list
    """[k, n_obs, n_actions]: k = 1 for the world asked for, the batch for every world."""
    params: bytes
    tick: int
    lineage: dict = field(default_factory=dict)
    world: int | None = None

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "agent", 0, I63), table_field(d, "learner"),
                   ints_field(d, "shape", 1, 1 << 20, 3, shortest=3),
                   bytes_field(d, "params"), int_field(d, "tick", 0, I63), table_field(d, "lineage"),
                   optional_int_field(d, "world", 0, MAX_BATCH - 1))

    def tables(self) -> np.ndarray:
        """The tables, (k, n_obs, n_actions) float64, or ProtocolError."""
        return tables_of(self.shape, self.params)


def tables_of(shape: list, params: bytes) -> np.ndarray:
    """float64 little-endian tables of `shape` from `params`, checked."""
    if len(params) != 8 * math.prod(shape):
        raise ProtocolError("field", f"'params' must hold {math.prod(shape)} float64 for shape {shape}, "
                            f"got {len(params)} bytes")
    return np.frombuffer(params, dtype="<f8").reshape(shape).copy()


def policy_bytes(theta: np.ndarray) -> bytes:
    """Tables as `params` bytes (float64 little-endian, row by row)."""
    return np.ascontiguousarray(theta, dtype="<f8").tobytes()


@dataclass(slots=True)
class Rejoin(Message):
    """orchestrator -> a worker it started whose world is gone (query on worker/<name>/rejoin):
    join the run's next world with these command-line arguments (those of `python -m
    agent_worker`, but the zenoh ones: the worker keeps its session)."""

    TYPE: ClassVar[str] = "rejoin"
    args: list[str]

    @classmethod
    def read(cls, d):
        args = _get(d, "args")
        if type(args) is not list or len(args) > 64 or not all(type(a) is str and len(a) <= 1 << 16 for a in args):
            raise ProtocolError("field", "'args' must be a list of at most 64 strings")
        return cls(args)


CONTROL_OPS = ("configure", "try", "flush", "status", "remove", "expect", "view", "shutdown")


@dataclass(slots=True)
class Control(Message):
    """orchestrator -> world (query on world/control): one operation, `args` as docs/protocol.md says."""

    TYPE: ClassVar[str] = "control"
    op: str
    args: dict = field(default_factory=dict)

    @classmethod
    def read(cls, d):
        op = str_field(d, "op", 32)
        if op not in CONTROL_OPS:
            raise ProtocolError("field", f"unknown control op {op!r}; known: {', '.join(CONTROL_OPS)}")
        return cls(op, table_field(d, "args"))


@dataclass(slots=True)
class Done(Message):
    """world -> orchestrator (reply to control): the operation's result."""

    TYPE: ClassVar[str] = "done"
    MAX_BYTES: ClassVar[int] = MAX_TABLE_BYTES
    op: str
    result: dict = field(default_factory=dict)

    @classmethod
    def read(cls, d):
        return cls(str_field(d, "op", 32), table_field(d, "result"))


@dataclass(slots=True)
class Failed(Message):
    """any replier -> asker: the request was refused, and why."""

    TYPE: ClassVar[str] = "error"
    reason: str

    @classmethod
    def read(cls, d):
        return cls(str_field(d, "reason", 4096))


@dataclass(slots=True)
class Metrics(Message):
    """world -> anyone (world/metrics)."""

    TYPE: ClassVar[str] = "metrics"
    tick: int
    fusions: int
    ticks_per_second: float
    agents: int
    rejections: dict
    missed: int
    efficiency: float | None = None

    @classmethod
    def read(cls, d):
        efficiency = None if _get(d, "efficiency") is None else float_field(d, "efficiency")
        return cls(int_field(d, "tick", 0, I63), int_field(d, "fusions", 0, I63), float_field(d, "ticks_per_second"),
                   int_field(d, "agents", 0, I63), table_field(d, "rejections"), int_field(d, "missed", 0, I63),
                   efficiency)


@dataclass(slots=True)
class Event(Message):
    """world -> anyone (world/events): an agent attached, left or was detached."""

    TYPE: ClassVar[str] = "event"
    kind: str
    agent: int
    colour: int
    tick: int
    reason: str = ""
    label: str = ""
    acted: int | None = None
    """`left` and `detached`: the last tick whose action the world took from the agent (None: none)."""

    @classmethod
    def read(cls, d):
        return cls(str_field(d, "kind", 32), int_field(d, "agent", 0, I63), int_field(d, "colour", 0, 1),
                   int_field(d, "tick", 0, I63),
                   str_field(d, "reason", 1024), str_field(d, "label"), optional_int_field(d, "acted", 0, I63))


@dataclass(slots=True)
class View(Message):
    """world -> anyone (world/view, opt-in): the whole grid in the map text format."""

    TYPE: ClassVar[str] = "view"
    tick: int
    map: str

    @classmethod
    def read(cls, d):
        return cls(int_field(d, "tick", 0, I63), str_field(d, "map", MAX_MESSAGE_BYTES))


TYPES: dict[str, type[Message]] = {
    cls.TYPE: cls for cls in (JoinRequest, Welcome, Refused, Tick, Action, Ticks, Actions, Leave, LinkRequest, Stop,
                              PolicyGet, PolicySet, Policy, Control, Done, Failed, Metrics, Event, View, Rejoin)
}

# ------------------------------------------------------------------ codec

_local = threading.local()


def encode(message: Message) -> bytes:
    """The message as msgpack bytes, with the protocol version and its type."""
    packer = getattr(_local, "packer", None)
    if packer is None:
        packer = _local.packer = msgpack.Packer(use_bin_type=True)
    return packer.pack({"v": PROTOCOL_VERSION, "type": message.TYPE, **message.body()})


MAC_BYTES = 16
_MAC_TAIL = b"\xa3mac\xc4\x18"  # the key "mac", then a bin 8 of 24 bytes: the number, then the MAC


def encode_signed(message: Message, key: bytes, number: int) -> bytes:
    """The message with a last field `mac` of 24 bytes: the message's number (uint64, big-endian,
    rising from 1 for each agent), then the first 16 bytes of HMAC-SHA256(key, every byte of the
    payload before those 16), which end the payload (section 6)."""
    packer = getattr(_local, "packer", None)
    if packer is None:
        packer = _local.packer = msgpack.Packer(use_bin_type=True)
    head = packer.pack({"v": PROTOCOL_VERSION, "type": message.TYPE, **message.body(),
                        "mac": number.to_bytes(8, "big") + bytes(MAC_BYTES)})[:-MAC_BYTES]
    return head + hmac.digest(key, head, "sha256")[:MAC_BYTES]


def check_signed(payload: bytes, key: bytes, after: int) -> int:
    """The number of a message signed with `key` and numbered past `after` (a copy of one taken
    already is not), or ProtocolError ("mac")."""
    head, mac = payload[:-MAC_BYTES], payload[-MAC_BYTES:]
    if len(payload) < MAC_BYTES + 8 + len(_MAC_TAIL) or head[-8 - len(_MAC_TAIL):-8] != _MAC_TAIL \
            or not hmac.compare_digest(hmac.digest(key, head, "sha256")[:MAC_BYTES], mac):
        raise ProtocolError("mac", "no valid MAC of this agent's world on it")
    number = int.from_bytes(head[-8:], "big")
    if number <= after:
        raise ProtocolError("mac", f"message {number} of the world again (a copy; {after} taken)")
    return number


_MAP_FIRST_BYTES = frozenset([*range(0x80, 0x90), 0xDE, 0xDF])
"""The first byte of a msgpack map: fixmap (up to 15 pairs), map 16, map 32."""


def decode(payload: bytes, *accepted: type[Message]) -> Message:
    """Bytes -> a message of one of the accepted types, or ProtocolError.  The size limit is the
    largest of the accepted types' (MAX_MESSAGE_BYTES, or MAX_TABLE_BYTES for tables)."""
    limit = max((t.MAX_BYTES for t in accepted), default=MAX_MESSAGE_BYTES)
    if len(payload) > limit:
        raise ProtocolError("oversized", f"{len(payload)} bytes, more than {limit}")
    if not payload or payload[0] not in _MAP_FIRST_BYTES:  # junk refused by size and type before decoding
        raise ProtocolError("garbage", "a message is a msgpack map; this does not start as one")
    try:
        data = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as error:  # msgpack raises many kinds on junk
        raise ProtocolError("garbage", f"not msgpack ({type(error).__name__})") from None
    if not isinstance(data, dict):
        raise ProtocolError("garbage", f"a message is a msgpack map, got {type(data).__name__}")
    version = data.get("v")
    if type(version) is not int or version != PROTOCOL_VERSION:
        raise ProtocolError("version", f"protocol version {version!r}; this igrl speaks {PROTOCOL_VERSION}")
    kind = TYPES.get(data.get("type")) if isinstance(data.get("type"), str) else None
    if kind is None or (accepted and kind not in accepted):
        wanted = ", ".join(t.TYPE for t in accepted) if accepted else "a known type"
        raise ProtocolError("type", f"message type {data.get('type')!r} where {wanted} is expected")
    return kind.read(data)
