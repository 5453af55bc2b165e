"""The hot messages of a local link as bare arrays: a world's ticks and its agent's answer.

On a local link (protocol.local_link) only the world and the one worker that showed the agent's
token write into the socket's stream, so a tick there needs no MAC and an answer no token: each
is a fixed header of 16 bytes, then the per-world arrays, with no msgpack to build or parse
(docs/protocol.md, section 6, "Bare frames").  A `stop` and a `leave` stay msgpack on the link;
a bare frame is told apart by its first byte, which never starts a msgpack map.

    ticks:   kind 1, new_try (0/1), has obs (0/1), 5 bytes (zeros, ignored), tick (int64), reward float64[B],
             then obs uint16[B] if it has them (a reward-only tick has none)
    actions: kind 2, has actions (0/1), 6 bytes (zeros, ignored), tick (int64), then actions uint8[B] if it
             has them (an acknowledgement of a reward-only tick has none)

All little-endian.  The receiver checks sizes and ranges, the arrays with the checks of the `ticks` and
`actions` messages (messages.tick_arrays, world_actions); what fails is a ProtocolError ("field").
"""

from __future__ import annotations

import struct

import numpy as np

from .messages import ProtocolError, tick_arrays, world_actions

TICKS, ACTIONS = 1, 2
_TICKS_HEADER = struct.Struct("<BBB5xq")
_ACTIONS_HEADER = struct.Struct("<BB6xq")
HEADER_BYTES = 16


def is_bare(payload: bytes) -> bool:
    """A bare frame (else a msgpack message)."""
    return len(payload) > 0 and payload[0] in (TICKS, ACTIONS)


def ticks_frame(tick: int, obs: np.ndarray | None, reward: np.ndarray, new_try: bool) -> bytes:
    """An agent's tick of B worlds: its raw perceptions (None for a reward-only tick) and rewards."""
    head = _TICKS_HEADER.pack(TICKS, new_try, obs is not None, tick)
    if obs is None:
        return head + reward.astype("<f8").tobytes()
    return head + reward.astype("<f8").tobytes() + obs.astype("<u2").tobytes()


def read_ticks(payload: bytes, batch: int) -> tuple[int, np.ndarray | None, np.ndarray, bool]:
    """(tick, obs (batch,) int64 or None, rewards (batch,) float64, new_try) of a ticks frame."""
    if len(payload) < HEADER_BYTES or payload[0] != TICKS:
        raise ProtocolError("field", "a bare frame from the world is a ticks frame (kind 1)")
    _, new_try, has_obs, tick = _TICKS_HEADER.unpack_from(payload)
    body = memoryview(payload)[HEADER_BYTES:]
    reward, obs = body[:8 * batch], body[8 * batch:]
    if new_try > 1 or has_obs > 1 or tick < 0 or (not has_obs and len(obs)):
        raise ProtocolError("field", f"a ticks frame of this world holds {batch} rewards (float64) and, unless "
                            f"reward-only, {batch} observations (uint16); got {len(payload)} bytes")
    observations, rewards = tick_arrays(obs if has_obs else None, reward, batch)
    return tick, observations, rewards, bool(new_try)


def actions_frame(tick: int, actions: np.ndarray | None) -> bytes:
    """An agent's answer to a ticks frame: its action in each world, or None to acknowledge."""
    head = _ACTIONS_HEADER.pack(ACTIONS, actions is not None, tick)
    return head if actions is None else head + actions.astype(np.uint8).tobytes()


def read_actions(payload: bytes, batch: int) -> tuple[int, np.ndarray | None]:
    """(tick, actions (batch,) int64 or None) of an actions frame."""
    if len(payload) < HEADER_BYTES or payload[0] != ACTIONS:
        raise ProtocolError("field", "a bare frame from an agent is an actions frame (kind 2)")
    _, has_actions, tick = _ACTIONS_HEADER.unpack_from(payload)
    body = memoryview(payload)[HEADER_BYTES:]
    if has_actions > 1 or tick < 0 or (not has_actions and len(body)):
        raise ProtocolError("field", f"an actions frame of this world holds {batch} actions (uint8) or none; "
                            f"got {len(payload)} bytes")
    return tick, world_actions(body, batch) if has_actions else None
