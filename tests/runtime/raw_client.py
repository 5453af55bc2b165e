"""A third party's agent written from docs/protocol.md alone: zenoh and msgpack, no igrl code.

    python -m tests.runtime.raw_client RUN ENDPOINT TICKS [BATCH [VERSION [REPEAT [DELAY_MS]]]]

Joins the run as a yellow agent playing BATCH worlds (default 1) with protocol VERSION
(default 2), answers TICKS ticks (always east; `ticks` messages with packed arrays when
BATCH > 1), each answer sent REPEAT times (default 1; the copies are stale) after DELAY_MS
milliseconds (default 0), leaves, and prints one line: `played N`, or `refused REASON` /
`error REASON`."""

from __future__ import annotations

import json
import sys
import time

import msgpack
import zenoh


def main(run: str, endpoint: str, ticks: int, batch: int = 1, version: int = 2, repeat: int = 1,
         delay_ms: int = 0) -> int:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    with zenoh.open(conf) as session:
        join = msgpack.packb({"v": version, "type": "join", "colour": 0, "learner": "raw", "label": "raw",
                              "batch": batch})
        welcome, due = None, time.monotonic() + 10
        while welcome is None and time.monotonic() < due:
            for reply in session.get(f"igrl/{run}/world/join", payload=join, timeout=5):
                if reply.ok is not None:
                    welcome = msgpack.unpackb(reply.ok.payload.to_bytes())
            time.sleep(0.05)
        if welcome is None or welcome["type"] != "welcome":
            print(welcome["type"] if welcome else "error", welcome["reason"] if welcome else "no answer", flush=True)
            return 0
        me, token = welcome["agent"], welcome["token"]
        assert len(welcome["world_seeds"]) == batch
        ticks_in = session.declare_subscriber(f"igrl/{run}/agent/{me}/tick")
        actions = session.declare_publisher(f"igrl/{run}/agent/{me}/action")
        alive = session.liveliness().declare_token(f"igrl/{run}/agent/{me}/alive")
        played = 0
        while played < ticks:
            message = msgpack.unpackb(ticks_in.recv().payload.to_bytes())
            if message["type"] == "stop":
                break
            answer = {"v": version, "agent": me, "tick": message["tick"], "token": token}
            if message["type"] == "tick":
                answer.update(type="action", action=None if message["obs"] is None else 1)
            else:  # "ticks": one uint8 action per world
                answer.update(type="actions", actions=None if message["obs"] is None else b"\x01" * batch)
            time.sleep(delay_ms / 1000)
            for _ in range(repeat):
                actions.put(msgpack.packb(answer))
            played += message["obs"] is not None
        actions.put(msgpack.packb({"v": version, "type": "leave", "agent": me, "token": token}))
        alive.undeclare()
        print(f"played {played}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], *map(int, sys.argv[3:])))
