"""The wire contract: every message survives the codec, every malformed one is refused with
its kind, keys parse, and the protocol page's test vectors hold."""

import hashlib
import hmac
import re
from pathlib import Path

import msgpack
import numpy as np
import pytest

from protocol import messages as m
from protocol.draws import key, uniform
from protocol.keys import Keys, check_run_id

EXAMPLES = [
    m.JoinRequest(1, "olpomdp", "w1"), m.JoinRequest(0, "olpomdp", "w2", m.ANY_BATCH),
    m.Welcome(3, 1, "ab" * 8, "main", [2**64 - 1, 5], 7, {"fusion_reward": 5.0}),
    m.Welcome(3, 1, "ab" * 8, "main", [5], 7, {}, bytes(32), "/tmp/igrl-link-x/world.sock"),
    m.Refused("full"), m.Tick(12, 1023, 5.0, True), m.Tick(12, None, 0.0, False), m.Action(3, 12, "ab" * 8, 2),
    m.Action(3, 12, "ab" * 8, None), m.Ticks(12, b"\1\0\2\0", b"\0" * 16, True), m.Ticks(12, None, b"\0" * 16, False),
    m.Actions(3, 12, "ab" * 8, b"\1\2"), m.Actions(3, 12, "ab" * 8, None),
    m.Leave(3, "ab" * 8), m.LinkRequest(3, "ab" * 8), m.Stop("bye"), m.PolicyGet(), m.PolicyGet(2),
    m.PolicySet([1, 256, 4], b"\0" * 8192, {"cloned_from": 0}), m.PolicySet([1, 256, 4], b"\0" * 8192, {}, 1),
    m.Policy(3, {"name": "olpomdp", "config": {}}, [2, 256, 4], b"\0" * 16384, 99, {}),
    m.Control("try", {"ticks": 5, "map": None}), m.Done("try", {"fusions": b"\0" * 8}), m.Failed("no"),
    m.Metrics(5, 2, 1000.0, 2, {"garbage": 1}, 0, None), m.Event("attached", 3, 1, 5, "", "w1"),
    m.Event("left", 3, 1, 9, "its worker is gone", "w1", 7),
    m.View(5, "...\n.Y.\n...\n"), m.Rejoin(["--run", "main", "--colour", "blue"]),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda x: type(x).__name__)
def test_every_message_round_trips(message):
    assert m.decode(m.encode(message)) == message
    assert m.decode(m.encode(message), type(message)) == message


def test_every_type_has_an_example():
    assert {type(x) for x in EXAMPLES} == set(m.TYPES.values())


V = m.PROTOCOL_VERSION
GOOD = {"v": V, "type": "action", "agent": 0, "tick": 4, "token": "t", "action": 1}


@pytest.mark.parametrize("payload, kind", [
    (b"", "garbage"), (b"\xc1", "garbage"), (msgpack.packb([1]), "garbage"), (msgpack.packb({1: 2}), "garbage"),
    (b"\x00" * (m.MAX_MESSAGE_BYTES + 1), "oversized"), (msgpack.packb({**GOOD, "v": 1}), "version"),
    (msgpack.packb({**GOOD, "type": "nope"}), "type"), (msgpack.packb({**GOOD, "type": "tick"}), "type"),
    (msgpack.packb({**GOOD, "action": 4}), "field"), (msgpack.packb({**GOOD, "action": True}), "field"),
    (msgpack.packb({**GOOD, "tick": -1}), "field"), (msgpack.packb({k: v for k, v in GOOD.items() if k != "token"}),
                                                    "field"),
    (msgpack.packb({"v": V, "type": "control", "op": "try", "args": []}), "field"),
    (msgpack.packb({"v": V, "type": "control", "op": "explode", "args": {}}), "field"),
    (msgpack.packb({"v": V, "type": "rejoin", "args": "--colour blue"}), "field"),
    (msgpack.packb({"v": V, "type": "rejoin", "args": ["--colour", 1]}), "field"),
    (msgpack.packb({"v": V, "type": "rejoin", "args": ["x"] * 65}), "field"),
])
def test_malformed_messages_are_refused_with_their_kind(payload, kind):
    with pytest.raises(m.ProtocolError) as error:
        m.decode(payload, m.Action, m.Leave, m.Control, m.Rejoin)
    assert error.value.kind == kind and error.value.kind in m.REJECTION_KINDS


def test_junk_is_refused_before_it_is_decoded():
    """Anything that does not start as a msgpack map (fixmap, map 16, map 32) is `garbage` at
    its first byte: a flood of junk costs the world no decoding (docs/protocol.md, section 8)."""
    for first in range(256):
        payload = bytes([first]) + b"\x00" * 8
        if first in (*range(0x80, 0x90), 0xDE, 0xDF):
            continue
        with pytest.raises(m.ProtocolError, match="does not start as one") as error:
            m.decode(payload, m.Action)
        assert error.value.kind == "garbage"
    for size in (0, 1, 20, 70000):  # maps of every length encoding start as maps
        big = {"v": V, "type": "action", **{f"k{i}": 0 for i in range(size)}}
        with pytest.raises(m.ProtocolError) as error:
            m.decode(msgpack.packb(big), m.Action)
        assert "does not start as one" not in str(error.value)


def test_fields_a_type_does_not_have_are_ignored_in_maps_of_every_length_encoding():
    """15 pairs is the largest fixmap (first byte 0x8f), 16 the smallest map 16 (0xde)."""
    action = m.Action(0, 4, "t", 1)
    for extra in (0, 9, 10, 11, 40):
        payload = msgpack.packb({**GOOD, **{f"x{i}": i for i in range(extra)}})
        assert m.decode(payload, m.Action) == action, (extra, hex(payload[0]))
    assert {msgpack.packb({**GOOD, **{f"x{i}": i for i in range(n)}})[0] for n in (9, 10)} == {0x8F, 0xDE}


def test_a_message_of_exactly_the_limit_is_decoded_one_byte_more_is_oversized():
    def padded(size: int) -> bytes:
        payload = msgpack.packb({**GOOD, "pad": "x" * (size - len(msgpack.packb({**GOOD, "pad": ""})) - 2)})
        assert len(payload) == size
        return payload

    assert m.decode(padded(m.MAX_MESSAGE_BYTES), m.Action) == m.Action(0, 4, "t", 1)
    with pytest.raises(m.ProtocolError) as error:
        m.decode(padded(m.MAX_MESSAGE_BYTES + 1), m.Action)
    assert error.value.kind == "oversized"


TICK_VECTOR = ("87a17602a474797065a47469636ba47469636b07a36f62730ca6726577617264cb3ff0000000000000a76e65775f74727"
               "9c2a36d6163c41800000000000000034f8f22aad444bb54ae9c3824f8179d18")
"""docs/protocol.md, section 6: tick 7, obs 12, reward 1.0, no new try, message 3, key bytes 0..31."""


def test_a_signed_tick_is_the_documented_recipe_and_its_test_vector():
    key = bytes(range(32))
    recipe = msgpack.packb({"v": V, "type": "tick", "tick": 7, "obs": 12, "reward": 1.0, "new_try": False,
                            "mac": (3).to_bytes(8, "big") + bytes(16)})[:-16]
    recipe += hmac.new(key, recipe, hashlib.sha256).digest()[:16]
    assert m.encode_signed(m.Tick(7, 12, 1.0, False), key, 3) == recipe == bytes.fromhex(TICK_VECTOR)
    assert m.check_signed(recipe, key, 2) == 3
    assert m.decode(recipe, m.Tick) == m.Tick(7, 12, 1.0, False)  # the mac field is ignored by decode


@pytest.mark.parametrize("how", ["replayed", "older", "wrong key", "a byte changed", "unsigned", "mac not last",
                                 "cut short"])
def test_a_tick_not_signed_by_its_world_for_a_new_number_is_refused(how):
    key = bytes(range(32))
    good = m.encode_signed(m.Ticks(9, bytes(4), bytes(16), True), key, 5)
    payload, after = {
        "replayed": (good, 5), "older": (good, 7), "wrong key": (m.encode_signed(m.Ticks(9, bytes(4), bytes(16), True),
                                                                                  bytes(32), 5), 4),
        "a byte changed": (good[:12] + bytes([good[12] ^ 1]) + good[13:], 4),
        "unsigned": (m.encode(m.Ticks(9, bytes(4), bytes(16), True)), 4),
        "mac not last": (msgpack.packb({"mac": good[-24:], **msgpack.unpackb(good[:-24] + bytes(24))}), 4),
        "cut short": (good[:-1], 4),
    }[how]
    with pytest.raises(m.ProtocolError) as error:
        m.check_signed(payload, key, after)
    assert error.value.kind == "mac"


def test_keys_of_a_run():
    keys = Keys("r-1")
    assert keys.tick(3) == "igrl/r-1/agent/3/tick" and keys.every_action == "igrl/r-1/agent/*/action"
    assert keys.agent_of("igrl/r-1/agent/12/action") == 12
    assert keys.agent_of("igrl/r-1/agent/abc/action") is None and keys.agent_of("igrl/other/agent/1/action") is None
    for bad in ("", "a/b", "x" * 65, "a*"):
        with pytest.raises(ValueError):
            check_run_id(bad)
    assert check_run_id("x" * 64) == "x" * 64 and check_run_id("A_z-9") == "A_z-9"  # the longest, every kind


def test_every_key_of_a_run_is_the_protocol_pages():
    """docs/protocol.md section 4: the keys table, key by key, is what the code declares."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    table = re.findall(r"^\| `(igrl/<run>/[^`]+)` \|", page, flags=re.M)
    keys = Keys("r")
    ours = [keys.world_alive, keys.join, keys.control, keys.metrics, keys.events, keys.view, keys.orchestrator_alive,
            keys.tick(7), keys.action(7), keys.alive(7), keys.policy(7), keys.rejoin("w")]
    documented = [k.replace("igrl/r/", "igrl/<run>/").replace("/7/", "/<id>/").replace("/w/", "/<name>/")
                  for k in ours]
    assert documented == table


def test_the_protocol_pages_test_vectors_hold():
    page = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    seed = int(key(0, 0, 0)[0])
    draw = key(seed, 1, 0, 0)
    for text in (f"`key(0, 0, 0) = {seed}`", f"`key({seed}, 1, 0, 0) = {int(draw[0])}`",
                 f"`{float(uniform(draw)[0])!r}`", f"`key(1, 0, 0) = {int(key(1, 0, 0)[0])}`"):
        assert text in page, text


def test_rewards_are_finite_numbers():
    tick = {"v": V, "type": "tick", "tick": 1, "obs": 1, "new_try": False}
    for reward in (float("nan"), float("inf"), "5", None):
        with pytest.raises(m.ProtocolError, match="reward"):
            m.decode(msgpack.packb({**tick, "reward": reward}), m.Tick)
    assert m.decode(msgpack.packb({**tick, "reward": 5}), m.Tick).reward == 5.0


def test_a_world_of_one_speaks_tick_and_action_and_a_batch_ticks_and_actions():
    one = m.tick_for(7, np.array([517]), np.array([5.0]), True)
    assert one == m.Tick(7, 517, 5.0, True)
    assert m.answer_for(2, 7, "t", np.array([3]), 1) == m.Action(2, 7, "t", 3)
    batch = m.decode(m.encode(m.tick_for(7, np.array([517, 1023, 0]), np.array([0.0, 5.0, 0.0]), False)), m.Ticks)
    obs, reward = batch.arrays(3)
    assert obs.tolist() == [517, 1023, 0] and reward.tolist() == [0.0, 5.0, 0.0] and obs.dtype == np.int64
    answer = m.decode(m.encode(m.answer_for(2, 7, "t", np.array([0, 3, 1]), 3)), m.Actions)
    assert m.actions_of(answer, 3).tolist() == [0, 3, 1]
    assert m.actions_of(m.Actions(2, 7, "t", None), 3) is None


@pytest.mark.parametrize("bad, says", [
    (m.Ticks(1, b"\0" * 4, b"\0" * 16, False), "holds 3 observations"),
    (m.Ticks(1, b"\0" * 6, b"\0" * 8, False), "holds 3 observations"),
    (m.Ticks(1, b"\0" * 4, b"\0" * 24, False), "holds 3 observations"),  # the rewards right, not the obs
    (m.Ticks(1, np.array([0, 1024, 0], "<u2").tobytes(), b"\0" * 24, False), "over 1023"),
    (m.Ticks(1, None, np.array([0, np.nan, 0], "<f8").tobytes(), False), "non-finite"),
])
def test_a_ticks_message_of_the_wrong_size_or_range_is_refused(bad, says):
    with pytest.raises(m.ProtocolError, match=says) as error:
        m.decode(m.encode(bad), m.Ticks).arrays(3)
    assert error.value.kind == "field"


@pytest.mark.parametrize("actions, says", [(b"\0\1", "must hold 3"), (b"\0\1\4", "over 3")])
def test_an_actions_message_of_the_wrong_size_or_range_is_refused(actions, says):
    with pytest.raises(m.ProtocolError, match=says) as error:
        m.actions_of(m.decode(m.encode(m.Actions(0, 1, "t", actions)), m.Actions), 3)
    assert error.value.kind == "field"


def test_tables_and_try_results_may_be_larger_than_other_messages():
    big = m.encode(m.Policy(0, {}, [64, 256, 4], b"\0" * (64 * 256 * 4 * 8), 0, {}))
    assert len(big) > m.MAX_MESSAGE_BYTES and m.decode(big, m.Policy).tables().shape == (64, 256, 4)
    assert isinstance(m.decode(big, m.Policy, m.Failed), m.Policy)  # the limit is the largest accepted type's
    with pytest.raises(m.ProtocolError) as error:
        m.decode(big, m.Action)
    assert error.value.kind == "oversized"
    with pytest.raises(m.ProtocolError, match="float64"):
        m.Policy(0, {}, [2, 256, 4], b"\0" * 8, 0, {}).tables()


def test_the_protocol_pages_message_test_vectors_hold():
    page = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    for obs, rewards, new_try, actions in (([517], [5.0], True, [1]), ([517, 3], [0.0, 5.0], False, [1, 2])):
        tick = m.encode(m.tick_for(41, np.array(obs), np.array(rewards), new_try))
        answer = m.encode(m.answer_for(3, 41, "00112233445566aa", np.array(actions), len(actions)))
        assert f"`{tick.hex()}`" in page and f"`{answer.hex()}`" in page


def test_a_rejoin_order_carries_at_most_64_arguments():
    sixty_four = [f"--a{i}" for i in range(64)]
    assert m.decode(m.encode(m.Rejoin(sixty_four)), m.Rejoin).args == sixty_four
    with pytest.raises(m.ProtocolError, match="at most 64 strings") as error:
        m.decode(m.encode(m.Rejoin([*sixty_four, "--one-more"])), m.Rejoin)
    assert error.value.kind == "field"


def test_a_string_field_takes_its_longest_length_and_refuses_one_more():
    """docs/protocol.md section 5: a join's `label` is at most 256 characters, a token 64."""
    longest = m.JoinRequest(0, "olpomdp", "é" * 256)  # characters, not bytes
    assert m.decode(m.encode(longest), m.JoinRequest) == longest
    with pytest.raises(m.ProtocolError, match="'label' must be a string of at most 256 characters") as error:
        m.decode(m.encode(m.JoinRequest(0, "olpomdp", "x" * 257)), m.JoinRequest)
    assert error.value.kind == "field"
    assert m.decode(m.encode(m.Leave(3, "t" * 64)), m.Leave).token == "t" * 64
    with pytest.raises(m.ProtocolError, match="'token' must be a string of at most 64"):
        m.decode(m.encode(m.Leave(3, "t" * 65)), m.Leave)


@pytest.mark.parametrize("colour", [-1, 2, True, "blue"])
def test_a_join_of_a_colour_other_than_0_or_1_is_refused(colour):
    """Colours on the wire are indices into ("yellow", "blue") (docs/protocol.md, section 5)."""
    join = {"v": V, "type": "join", "colour": 1, "learner": "mine", "label": "", "batch": 0}
    assert m.decode(msgpack.packb(join), m.JoinRequest).colour == 1
    with pytest.raises(m.ProtocolError) as error:
        m.decode(msgpack.packb({**join, "colour": colour}), m.JoinRequest)
    assert error.value.kind == "field"


def test_lists_shorter_than_their_shortest_are_refused():
    """A table's shape has three numbers; a welcome names at least one world's seed."""
    table = m.policy_bytes(np.zeros((1, 256, 4)))
    assert m.decode(m.encode(m.PolicySet([1, 256, 4], table)), m.PolicySet).shape == [1, 256, 4]
    for shape in ([256, 4], []):
        with pytest.raises(m.ProtocolError) as error:
            m.decode(msgpack.packb({"v": V, "type": "policy_set", "shape": shape, "params": table, "lineage": {}}),
                     m.PolicySet)
        assert error.value.kind == "field"
    welcome = m.Welcome(0, 0, "t", "run", [7], 0, {}, bytes(32), "")
    assert m.decode(m.encode(welcome), m.Welcome).world_seeds == [7]
    with pytest.raises(m.ProtocolError) as error:
        m.decode(m.encode(m.Welcome(0, 0, "t", "run", [], 0, {}, bytes(32), "")), m.Welcome)
    assert error.value.kind == "field"
