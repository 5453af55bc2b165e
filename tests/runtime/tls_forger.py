"""A peer that tries to steer a TLS run (run it on host B, IGRL_SECRET set to the run's secret):

    python -m tests.runtime.tls_forger KIND PKI RUN BATCH ENDPOINT LISTEN DIR

KIND `nocert` trusts the run's authority but shows no certificate; `stranger` shows one of
another authority; both ask the world to join, for its status and for each agent's policy,
and put forged ticks and stops on the agents' tick keys.  KIND `insider` holds a worker's
own certificate (and listens on LISTEN, so that the workers may link to it directly): it
takes every real tick it sees and puts a forged copy (the same tick, a reward of 1 in every
world) and, now and then, a stop.  Each touches DIR/ready-KIND once it is under way, stops
when DIR/done appears, and prints one JSON line: what was answered, whether it ever had a
link, the real ticks it saw and the forgeries it sent."""

from __future__ import annotations

import json
import queue
import sys
from pathlib import Path

import numpy as np
import zenoh

from protocol import messages as m
from protocol import secret as run_secret
from protocol import tls
from protocol.keys import Keys
from protocol.session import ask, open_session
from tests.runtime.netns import without_certificate


def session_of(kind: str, pki: Path, endpoint: str, listen: str):
    if kind == "nocert":  # a client of the run's authority with no certificate of its own
        auth, dictionary = run_secret.auth_config(run_secret.from_environment())
        try:
            return zenoh.open(without_certificate(pki / "ca.pem", endpoint, auth))
        finally:
            dictionary.unlink()
    name = {"stranger": "stranger", "insider": "agent"}[kind]
    identity = tls.Identity(pki / "ca.pem", pki / f"{name}.pem", pki / f"{name}.key")
    return open_session([listen] if kind == "insider" else [], [endpoint], tls=identity)


def forgeries(keys: Keys, batch: int) -> list[tuple[str, bytes]]:
    ones = np.ones(batch).tobytes()
    out = []
    for agent in (0, 1):
        out.append((keys.tick(agent), m.encode(m.Ticks(1, bytes(2 * batch), ones, True))))
        out.append((keys.tick(agent), m.encode(m.Stop("forged"))))
    return out


def main(kind: str, pki: str, run: str, batch: str, endpoint: str, listen: str, folder: str) -> int:
    keys, width, done = Keys(run), int(batch), Path(folder) / "done"
    answered, linked, seen, forged = [], False, 0, 0
    real: queue.SimpleQueue = queue.SimpleQueue()
    with session_of(kind, Path(pki), endpoint, listen) as session:
        if kind == "insider":
            subscriber = session.declare_subscriber(f"{keys.root}/agent/*/tick", real.put,  # noqa: F841 (kept)
                                                    allowed_origin=zenoh.Locality.REMOTE)  # not its own forgeries
        ready = False
        while not done.exists():
            linked = linked or bool(list(session.info.peers_zid()))
            if kind == "insider":
                ready = ready or bool(list(session.liveliness().get(keys.world_alive, timeout=0.5)))
                while True:
                    try:
                        sample = real.get(timeout=0.05)
                    except queue.Empty:
                        break
                    try:
                        message = m.decode(sample.payload.to_bytes(), m.Ticks, m.Stop)
                    except m.ProtocolError:  # not a tick (the world's empty wake-ups)
                        continue
                    if isinstance(message, m.Ticks):
                        seen += 1
                        copy = m.Ticks(message.tick, message.obs, np.ones(width).tobytes(), message.new_try)
                        session.put(str(sample.key_expr), m.encode(copy))
                        forged += 1
                        if seen % 50 == 0:
                            session.put(str(sample.key_expr), m.encode(m.Stop("forged")))
                            forged += 1
            else:
                for request, key in ((m.JoinRequest(0, "olpomdp", "forged", m.ANY_BATCH), keys.join),
                                     (m.Control("status"), keys.control), (m.PolicyGet(), keys.policy(0)),
                                     (m.PolicyGet(), keys.policy(1))):
                    if ask(session, key, m.encode(request), 0.2) is not None:
                        answered.append(type(request).__name__)
                for key, payload in forgeries(keys, width):
                    session.put(key, payload)
                    forged += 1
                ready = True
            if ready:
                (Path(folder) / f"ready-{kind}").touch()
    print(json.dumps({"answered": answered, "linked": linked, "seen": seen, "forged": forged}))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
