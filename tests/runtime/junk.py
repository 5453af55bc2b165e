"""A process that sprays junk at a run: python -m tests.runtime.junk RUN ENDPOINT SECONDS.

On every key the world listens on (actions and leaves of agents 0..9, join and control
queries, agents' liveliness) it sends, in turn: garbage bytes, wrong versions, wrong types,
oversized payloads, wrong tokens, another agent's id, actions out of range and for stale
ticks, in the scalar form and the batched one (`actions`).  Prints how many messages it sent."""

from __future__ import annotations

import os
import sys
import time

import msgpack

from protocol.keys import Keys
from protocol.messages import PROTOCOL_VERSION
from protocol.session import ANY_LOOPBACK_PORT, RELIABLE, open_session


def payloads() -> list[bytes]:
    good = {"v": PROTOCOL_VERSION, "type": "action", "agent": 0, "tick": 0, "token": "0" * 16, "action": 1}
    return [b"", b"\xc1\xc1", os.urandom(64), msgpack.packb([1, 2, 3]), msgpack.packb({**good, "v": 9}),
            msgpack.packb({**good, "type": "bogus"}), msgpack.packb({**good, "action": "east"}),
            msgpack.packb({**good, "action": 7}), msgpack.packb({**good, "agent": 5}), b"\x00" * 70_000,
            msgpack.packb(good), msgpack.packb({**good, "tick": 10**6}),
            msgpack.packb({"v": PROTOCOL_VERSION, "type": "leave", "agent": 0, "token": "f" * 16}),
            msgpack.packb({"v": PROTOCOL_VERSION, "type": "join", "colour": 7, "learner": "x", "label": "",
                           "batch": 1}),
            msgpack.packb({"v": PROTOCOL_VERSION, "type": "control", "op": "explode", "args": {}}),
            # the batched forms: a wrong length, an action over 3, a stale tick, the wrong token
            msgpack.packb({**good, "type": "actions", "actions": b"\x01"}),
            msgpack.packb({**good, "type": "actions", "actions": b"\x07\x07\x07"}),
            msgpack.packb({**good, "type": "actions", "actions": b"\x01\x01\x01", "tick": 10**6}),
            msgpack.packb({**good, "type": "actions", "actions": b"\x01\x01\x01"})]


def main(run: str, endpoint: str, seconds: float) -> int:
    keys = Keys(run)
    junk = payloads()
    sent = 0
    with open_session([ANY_LOOPBACK_PORT], [endpoint]) as session:
        publishers = [session.declare_publisher(keys.action(a), congestion_control=RELIABLE) for a in range(10)]
        tokens = [session.liveliness().declare_token(keys.alive(a)) for a in (97, 98, 99)]
        due = time.monotonic() + seconds
        while time.monotonic() < due:
            for payload in junk:
                for publisher in publishers:
                    publisher.put(payload)
                session.get(keys.join, lambda reply: None, payload=payload, timeout=1)
                session.get(keys.control, lambda reply: None, payload=payload, timeout=1)
                sent += len(publishers) + 2
            time.sleep(0.01)
        for token in tokens:
            token.undeclare()
    print(sent, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], float(sys.argv[3])))
