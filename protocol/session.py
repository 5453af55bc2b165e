"""Opening a zenoh session the way every igrl process does.

By default a process is an embedded zenoh peer on loopback with multicast scouting off:
the world service listens on an endpoint, the orchestrator and workers connect to it (and
listen on a port of their own, so that peers find one another through the world's gossip),
and nothing else needs installing.  Across machines, give the world a listen endpoint on a
reachable address (`--listen tcp/0.0.0.0:7447`), and the others `--connect tcp/HOST:7447`
and `--listen tcp/THEIR-ADDRESS:0`.

Latency settings (measured in bench/bench_lockstep.py): unicast low-latency transport
(with QoS off, which it needs) and a single zenoh runtime thread, set through the
ZENOH_RUNTIME environment variable before the first session opens.  Peers with zenoh's
default settings still connect to these.
"""

from __future__ import annotations

import json
import os
import socket

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ANY_LOOPBACK_PORT = "tcp/127.0.0.1:0"
"""What workers and the orchestrator listen on by default: peers reach one another through
the world's gossip (a policy request goes straight to the worker), and a peer that does not
listen cannot be reached.  On other hosts, listen on an address the others can reach."""
ONE_THREAD = "(app: (worker_threads: 1), acc: (handover: app), tx: (handover: app), rx: (handover: app), " \
             "net: (handover: app))"


def tune_environment(env: dict | None = None) -> dict:
    """Set the single-thread zenoh runtime in `env` (default: this process) unless set."""
    env = os.environ if env is None else env
    if not env.get("ZENOH_RUNTIME"):  # an empty value makes zenoh panic: set or unset, never empty
        env["ZENOH_RUNTIME"] = ONE_THREAD
    return env


def config(listen: list[str] | tuple[str, ...] = (), connect: list[str] | tuple[str, ...] = ()):
    """A peer config with these endpoints, multicast scouting off, low-latency transport."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("transport/unicast/lowlatency", "true")
    conf.insert_json5("transport/unicast/qos/enabled", "false")
    return conf


def open_session(listen=(), connect=()):
    """A zenoh session (close it, or use it in a `with`)."""
    tune_environment()
    import zenoh

    return zenoh.open(config(listen, connect))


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
