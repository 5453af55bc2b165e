"""The wire contract: every message survives the codec, every malformed one is refused with
its kind, keys parse, and the protocol page's test vectors hold."""

from pathlib import Path

import msgpack
import pytest

from protocol import messages as m
from protocol.draws import key, uniform
from protocol.keys import Keys, check_run_id

EXAMPLES = [
    m.JoinRequest(1, "olpomdp", "w1"), m.Welcome(3, 1, "ab" * 8, "main", 2**64 - 1, 7, {"fusion_reward": 5.0}),
    m.Refused("full"), m.Tick(12, 1023, 5.0, True), m.Tick(12, None, 0.0, False), m.Action(3, 12, "ab" * 8, 2),
    m.Action(3, 12, "ab" * 8, None), m.Leave(3, "ab" * 8), m.Stop("bye"), m.PolicyGet(),
    m.PolicySet([256, 4], b"\0" * 8192, {"cloned_from": 0}),
    m.Policy(3, {"name": "olpomdp", "config": {}}, [256, 4], b"\0" * 8192, 99, {}),
    m.Control("try", {"ticks": 5, "map": None}), m.Done("try", {"fusions": [0, 1]}), m.Failed("no"),
    m.Metrics(5, 2, 1000.0, 2, {"garbage": 1}, 0, None), m.Event("attached", 3, 1, 5, "", "w1"),
    m.View(5, "...\n.Y.\n...\n"),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda x: type(x).__name__)
def test_every_message_round_trips(message):
    assert m.decode(m.encode(message)) == message
    assert m.decode(m.encode(message), type(message)) == message


def test_every_type_has_an_example():
    assert {type(x) for x in EXAMPLES} == set(m.TYPES.values())


GOOD = {"v": 1, "type": "action", "agent": 0, "tick": 4, "token": "t", "action": 1}


@pytest.mark.parametrize("payload, kind", [
    (b"", "garbage"), (b"\xc1", "garbage"), (msgpack.packb([1]), "garbage"), (msgpack.packb({1: 2}), "garbage"),
    (b"\x00" * (m.MAX_MESSAGE_BYTES + 1), "oversized"), (msgpack.packb({**GOOD, "v": 2}), "version"),
    (msgpack.packb({**GOOD, "type": "nope"}), "type"), (msgpack.packb({**GOOD, "type": "tick"}), "type"),
    (msgpack.packb({**GOOD, "action": 4}), "field"), (msgpack.packb({**GOOD, "action": True}), "field"),
    (msgpack.packb({**GOOD, "tick": -1}), "field"), (msgpack.packb({k: v for k, v in GOOD.items() if k != "token"}),
                                                    "field"),
    (msgpack.packb({"v": 1, "type": "control", "op": "try", "args": []}), "field"),
    (msgpack.packb({"v": 1, "type": "control", "op": "explode", "args": {}}), "field"),
])
def test_malformed_messages_are_refused_with_their_kind(payload, kind):
    with pytest.raises(m.ProtocolError) as error:
        m.decode(payload, m.Action, m.Leave, m.Control)
    assert error.value.kind == kind and error.value.kind in m.REJECTION_KINDS


def test_keys_of_a_run():
    keys = Keys("r-1")
    assert keys.tick(3) == "igrl/r-1/agent/3/tick" and keys.every_action == "igrl/r-1/agent/*/action"
    assert keys.agent_of("igrl/r-1/agent/12/action") == 12
    assert keys.agent_of("igrl/r-1/agent/abc/action") is None and keys.agent_of("igrl/other/agent/1/action") is None
    for bad in ("", "a/b", "x" * 65, "a*"):
        with pytest.raises(ValueError):
            check_run_id(bad)


def test_the_protocol_pages_test_vectors_hold():
    page = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    seed = int(key(0, 0, 0)[0])
    draw = key(seed, 1, 0, 0)
    for text in (f"`key(0, 0, 0) = {seed}`", f"`key({seed}, 1, 0, 0) = {int(draw[0])}`",
                 f"`{float(uniform(draw)[0])!r}`", f"`key(1, 0, 0) = {int(key(1, 0, 0)[0])}`"):
        assert text in page, text


def test_rewards_are_finite_numbers():
    tick = {"v": 1, "type": "tick", "tick": 1, "obs": 1, "new_try": False}
    for reward in (float("nan"), float("inf"), "5", None):
        with pytest.raises(m.ProtocolError, match="reward"):
            m.decode(msgpack.packb({**tick, "reward": reward}), m.Tick)
    assert m.decode(msgpack.packb({**tick, "reward": 5}), m.Tick).reward == 5.0
