"""protocol/link_frames.py: the bare frames of a local link (docs/protocol.md, section 6, "Bare
frames"), their bytes as documented, and every malformed frame refused as a field error."""

from __future__ import annotations

import numpy as np
import pytest

from protocol import link_frames
from protocol import messages as m

TICKS_VECTOR = "0101010000000000" "0700000000000000" "0000000000000000" "000000000000f03f" "0c00ff03"
ACK_VECTOR = "02000000000000000700000000000000"


def test_a_ticks_frame_is_its_header_then_rewards_then_observations_as_documented():
    frame = link_frames.ticks_frame(7, np.array([12, 1023]), np.array([0.0, 1.0]), True)
    assert frame.hex() == TICKS_VECTOR
    tick, obs, reward, new_try = link_frames.read_ticks(frame, 2)
    assert (tick, obs.tolist(), reward.tolist(), new_try) == (7, [12, 1023], [0.0, 1.0], True)
    assert obs.dtype == np.int64 and reward.dtype == np.float64


def test_a_reward_only_tick_and_its_acknowledgement_carry_no_arrays_but_the_rewards():
    frame = link_frames.ticks_frame(7, None, np.array([0.5, 0.0]), False)
    assert len(frame) == 16 + 16
    tick, obs, reward, new_try = link_frames.read_ticks(frame, 2)
    assert (tick, obs, reward.tolist(), new_try) == (7, None, [0.5, 0.0], False)
    ack = link_frames.actions_frame(7, None)
    assert ack.hex() == ACK_VECTOR and link_frames.read_actions(ack, 2) == (7, None)


def test_an_actions_frame_carries_one_byte_per_world():
    frame = link_frames.actions_frame(9, np.array([3, 0, 2]))
    assert frame[16:] == bytes([3, 0, 2])
    tick, actions = link_frames.read_actions(frame, 3)
    assert tick == 9 and actions.tolist() == [3, 0, 2] and actions.dtype == np.int64


def test_bare_frames_are_told_from_msgpack_by_their_first_byte():
    assert link_frames.is_bare(link_frames.ticks_frame(0, None, np.zeros(1), False))
    assert link_frames.is_bare(link_frames.actions_frame(0, None))
    assert not link_frames.is_bare(m.encode(m.Stop("bye")))
    assert not link_frames.is_bare(m.encode(m.Leave(0, "t")))
    assert not link_frames.is_bare(b"")


def _ticks(tick=5, obs=(1, 2), reward=(0.0, 1.0), new_try=False) -> bytearray:
    return bytearray(link_frames.ticks_frame(tick, None if obs is None else np.array(obs), np.array(reward), new_try))


@pytest.mark.parametrize("frame, batch", [
    (_ticks()[:-1], 2),                          # a byte short
    (_ticks() + b"\0", 2),                       # a byte over
    (_ticks(), 3),                               # another batch
    (_ticks()[:15], 2),                          # no whole header
    (bytearray(b"\x02") + _ticks()[1:], 2),      # the kind of an answer
    (bytearray(b"\x01\x02") + _ticks()[2:], 2),  # new_try neither 0 nor 1
    (_ticks(tick=-1), 2),                        # a negative tick
    (_ticks(obs=(1, 1024)), 2),                  # an observation over 1023
    (_ticks(reward=(0.0, float("nan"))), 2),     # a reward that is not finite
    (_ticks(reward=(float("inf"), 0.0)), 2),
])
def test_a_malformed_ticks_frame_is_a_field_error(frame, batch):
    with pytest.raises(m.ProtocolError) as error:
        link_frames.read_ticks(bytes(frame), batch)
    assert error.value.kind == "field"


def _actions(tick=5, actions=(1, 2)) -> bytearray:
    return bytearray(link_frames.actions_frame(tick, None if actions is None else np.array(actions)))


@pytest.mark.parametrize("frame, batch", [
    (_actions()[:-1], 2),
    (_actions() + b"\0", 2),
    (_actions(actions=None) + b"\0", 2),        # an acknowledgement with more
    (bytearray(b"\x01") + _actions()[1:], 2),    # the kind of a tick
    (bytearray(b"\x02\x02") + _actions()[2:], 2),
    (_actions(tick=-3), 2),
    (_actions(actions=(1, 4)), 2),               # an action over 3
    (_actions()[:8], 2),
])
def test_a_malformed_actions_frame_is_a_field_error(frame, batch):
    with pytest.raises(m.ProtocolError) as error:
        link_frames.read_actions(bytes(frame), batch)
    assert error.value.kind == "field"


def test_the_protocol_pages_bare_frame_vectors_are_these():
    """docs/protocol.md, section 6, "Bare frames": the test vectors a client checks itself against."""
    from pathlib import Path

    page = " ".join((Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text().split())
    ticks = " ".join(f"`{TICKS_VECTOR[i:i + 16]}`" for i in range(0, len(TICKS_VECTOR), 16))
    ack = " ".join(f"`{ACK_VECTOR[i:i + 16]}`" for i in range(0, len(ACK_VECTOR), 16))
    assert f"observations 12 and 1023 (B = 2) is {ticks};" in page
    assert f"reward-only tick 7 is {ack}." in page
