"""Opening a zenoh session the way every igrl process does.

By default a process is an embedded zenoh peer on loopback with multicast scouting off:
the world service listens on an endpoint, the orchestrator and workers connect to it (and
listen on a port of their own, so that peers find one another through the world's gossip),
and nothing else needs installing.  Across machines, give the world a listen endpoint on a
reachable address (`--listen tls/192.0.2.7:7447`), and the others `--connect tls/HOST:7447`
and `--listen tls/THEIR-ADDRESS:0`, each with a TLS identity (protocol.tls).

Latency: a single zenoh runtime thread, set through the ZENOH_RUNTIME environment variable
before the first session opens (measured in bench/bench_lockstep.py).  zenoh's low-latency
transport was about 10% faster still, but it cannot fragment: a message over 64 KB resets
the link and loses what was in flight on it (a junk flood, or the view of a large grid), so
igrl keeps zenoh's default transport.
"""

from __future__ import annotations

import json
import os
import queue
import re
import socket
import sys
import time

import zenoh

from . import secret as run_secret
from . import tls as run_tls

SECRET_FROM_ENVIRONMENT = "from IGRL_SECRET"  # open_session's default: the environment's secret, if any
TLS_OF_THE_PROCESS = "from protocol.tls.use_files"  # open_session's default: this process's TLS identity, if any
RELIABLE = zenoh.CongestionControl.BLOCK
"""For ticks, actions and events: a publisher waits for room rather than dropping (zenoh's
default for puts drops when the queues fill)."""

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ANY_LOOPBACK_PORT = "tcp/127.0.0.1:0"
"""What workers and the orchestrator listen on by default: peers reach one another through
the world's gossip (a policy request goes straight to the worker), and a peer that does not
listen cannot be reached.  On other hosts, listen on an address the others can reach."""
_ZENOH_SOURCE = re.compile(r" at \S+\.rs:\d+\.?")  # in zenoh's errors: where in its Rust source
ONE_THREAD = "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), " \
             "net: (handover: app))"


def tune_environment(env: dict | None = None) -> dict:
    """Set the single-thread zenoh runtime in `env` (default: this process) unless set."""
    env = os.environ if env is None else env
    if not env.get("ZENOH_RUNTIME"):  # an empty value makes zenoh panic: set or unset, never empty
        env["ZENOH_RUNTIME"] = ONE_THREAD
    return env


class SessionError(OSError):
    """zenoh could not open a session (an endpoint taken or unreachable, a certificate it refused)."""


def default_listen() -> list[str]:
    """What a worker, `igrl attach` or `igrl watch` listens on unless told: a free loopback
    port, or, with a TLS identity, nothing (a loopback tcp endpoint would take peers without a
    certificate; one that must be reached gives --listen tls/ITS-ADDRESS:0)."""
    return [] if run_tls.current() is not None else [ANY_LOOPBACK_PORT]


def config(listen: list[str] | tuple[str, ...] = (), connect: list[str] | tuple[str, ...] = (),
           auth: dict | None = None, tls: run_tls.Identity | None = None):
    """A peer config with these endpoints and multicast scouting off (and zenoh's user-password
    authentication, `auth`: protocol.secret; and mutual TLS with its access control, `tls`)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    # Of two peers that learn of each other, only one opens the link: two links opened at once,
    # each authenticated, could both be dropped (seen with a run's secret).
    conf.insert_json5("scouting/gossip/autoconnect_strategy", '{"peer": {"to_peer": "greater-zid"}}')
    if auth is not None:
        conf.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    if tls is not None:
        conf.insert_json5("transport/link/tls", json.dumps(tls.zenoh_tls()))
        conf.insert_json5("access_control", json.dumps(run_tls.access_control()))
    return conf


def open_session(listen=(), connect=(), secret: str | None = SECRET_FROM_ENVIRONMENT,
                 tls: run_tls.Identity | None = TLS_OF_THE_PROCESS):
    """A zenoh session (close it, or use it in a `with`), authenticated by the run's secret
    (default: IGRL_SECRET, when set; None: none), so that it reaches only the processes of the
    run and they only it; with a TLS identity (default: this process's, protocol.tls; None:
    none), over tls/ endpoints only.  The interpreter's thread switch interval drops to 0.5 ms:
    zenoh's callback thread hands messages over to the main thread, and a main thread busy
    between two messages would otherwise make it wait up to 5 ms.  SessionError when zenoh
    cannot open it."""
    tune_environment()
    sys.setswitchinterval(0.0005)
    if secret is SECRET_FROM_ENVIRONMENT:
        secret = run_secret.from_environment()
    if tls is TLS_OF_THE_PROCESS:
        tls = run_tls.current()
    run_tls.check_endpoints([*listen, *connect], tls)
    auth, dictionary = run_secret.auth_config(secret) if secret is not None else (None, None)
    try:
        return zenoh.open(config(listen, connect, auth, tls))
    except zenoh.ZError as error:
        where = ", ".join([*(f"listening on {e}" for e in listen), *(f"connecting to {e}" for e in connect)])
        raise SessionError(f"zenoh could not open a session ({where or 'no endpoint'}): "
                           f"{_ZENOH_SOURCE.sub('', str(error))}") from None
    finally:
        if dictionary is not None:
            dictionary.unlink()


def free_loopback_endpoint() -> str:
    """A TCP endpoint on 127.0.0.1 with a port no one listens on right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def check_endpoint(endpoint: str) -> str:
    """An endpoint like tcp/127.0.0.1:7447 (protocol/host:port), or a ValueError."""
    proto, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if proto not in ("tcp", "udp", "quic", "tls", "unixsock-stream", "ws") or not address:
        raise ValueError(f"endpoint {endpoint!r}: expected PROTOCOL/HOST:PORT, e.g. {DEFAULT_ENDPOINT}")
    if proto != "unixsock-stream" and (not host or not port.isdigit() or not 0 <= int(port) <= 65535):
        raise ValueError(f"endpoint {endpoint!r}: expected PROTOCOL/HOST:PORT, e.g. {DEFAULT_ENDPOINT}")
    return endpoint


def ask(session, key: str, payload: bytes, timeout: float, alive=None):
    """Query `key` and return the first successful reply's payload as bytes, or None after
    `timeout` seconds.  A query that finds no queryable returns at once; it is then sent
    again (zenoh may still be connecting), but a query that reached one and timed out is
    not, so a request with side effects is never made twice.  While it waits, `alive()` is
    called every half second: it raises to give up (a process the answer depends on died)."""
    due = time.monotonic() + timeout
    while True:
        left = due - time.monotonic()
        if left <= 0:
            return None
        sent = time.monotonic()
        replies: queue.SimpleQueue = queue.SimpleQueue()
        session.get(key, zenoh.handlers.Callback(replies.put, lambda: replies.put(None)), payload=payload,
                    timeout=left)
        while (reply := _next_reply(replies, alive)) is not None:
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        if time.monotonic() - sent >= 0.9 * left:
            return None
        if alive is not None:  # no queryable answered: the process behind it may be gone
            alive()
        time.sleep(0.05)


def token_present(session, key: str, timeout: float, alive=None) -> bool:
    """Whether a liveliness token on `key` (a world's, say) is seen within `timeout` seconds;
    `alive()`, called between looks, raises to give up sooner."""
    due = time.monotonic() + timeout
    while time.monotonic() < due:
        if alive is not None:
            alive()
        if list(session.liveliness().get(key, timeout=0.5)):
            return True
        time.sleep(0.05)
    return False


def _next_reply(replies: queue.SimpleQueue, alive):
    """The next reply of a query, or None when the query is over."""
    while True:
        try:
            return replies.get(timeout=0.5)
        except queue.Empty:
            if alive is not None:
                alive()
