"""TLS identities (protocol.tls): the checks of the options and files, the common name read
from a certificate, and zenoh's access control on real sessions over tls/127.0.0.1: an agent
takes a tick from the world's certificate and from no other; nothing without a certificate
of the run's authority gets a link."""

from __future__ import annotations

import argparse
import queue
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from protocol import tls
from protocol.session import ANY_LOOPBACK_PORT, check_endpoint, default_listen, free_loopback_endpoint, open_session
from tests.runtime.netns import authority, certificate, tls_options, without_certificate

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl is not installed")
IGRL = str(Path(sys.executable).with_name("igrl"))
TICK = "igrl/r/agent/0/tick"


@pytest.fixture(scope="module")
def pki(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("pki")
    authority(folder, "ca")
    authority(folder, "other-ca")
    for name, ca in (("world", "ca"), ("agent", "ca"), ("insider", "ca"), ("stranger", "other-ca")):
        certificate(folder, name, "127.0.0.1", ca)
    return folder


def identity(pki: Path, name: str, ca: str = "ca") -> tls.Identity:
    return tls.identity(*tls_options(pki, name, ca)[1::2])


def use(pki: Path, name: str, world: bool = False) -> None:
    ca, cert, key = tls_options(pki, name)[1::2]
    tls.use_files(argparse.Namespace(tls_ca=ca, tls_cert=cert, tls_key=key), world)


def test_the_common_name_is_the_subjects_not_the_issuers(pki):
    assert tls.common_name(pki / "world.pem") == "world"
    assert tls.common_name(pki / "stranger.pem") == "stranger"
    assert tls.common_name(pki / "ca.pem") == "ca"
    with pytest.raises(tls.TlsError, match="not a certificate"):
        tls.common_name(pki / "world.key")


def test_files_are_checked(pki, tmp_path):
    with pytest.raises(tls.TlsError, match="--tls-ca .*missing.pem: no such file"):
        tls.identity(tmp_path / "missing.pem", pki / "world.pem", pki / "world.key")
    with pytest.raises(tls.TlsError, match="--tls-cert .*world.key: expected a PEM file with a certificate"):
        tls.identity(pki / "ca.pem", pki / "world.key", pki / "world.key")
    with pytest.raises(tls.TlsError, match="--tls-key .*world.pem: expected a PEM file with a private key"):
        tls.identity(pki / "ca.pem", pki / "world.pem", pki / "world.pem")
    encrypted = tmp_path / "encrypted.key"
    subprocess.run(["openssl", "pkey", "-in", pki / "agent.key", "-aes256", "-passout", "pass:x", "-out", encrypted],
                   check=True, capture_output=True)
    encrypted.chmod(0o600)
    with pytest.raises(tls.TlsError, match="the key is encrypted"):
        tls.identity(pki / "ca.pem", pki / "agent.pem", encrypted)
    shared = tmp_path / "shared.key"
    shared.write_bytes((pki / "agent.key").read_bytes())
    for mode in (0o644, 0o640, 0o604, 0o660):  # readable by its group is not its owner's alone either
        shared.chmod(mode)
        with pytest.raises(tls.TlsError, match="others than its owner may read it; run chmod 600"):
            tls.identity(pki / "ca.pem", pki / "agent.pem", shared)
    shared.chmod(0o600)
    assert tls.identity(pki / "ca.pem", pki / "agent.pem", shared).key == shared


def test_options_go_together_and_the_world_alone_holds_cn_world(pki, monkeypatch):
    monkeypatch.setattr(tls, "_current", None)
    with pytest.raises(tls.TlsError, match=r"together \(missing --tls-key\)"):
        tls.use_files(argparse.Namespace(tls_ca="ca.pem", tls_cert="agent.pem", tls_key=None))
    with pytest.raises(tls.TlsError, match="the world's certificate names CN=world, this one CN=agent"):
        use(pki, "agent", world=True)
    with pytest.raises(tls.TlsError, match="CN=world is the world's certificate"):
        use(pki, "world")
    assert tls.current() is None and default_listen() == [ANY_LOOPBACK_PORT]
    use(pki, "agent")
    assert tls.current() == identity(pki, "agent")
    assert default_listen() == []  # a loopback tcp endpoint would take peers without a certificate


def test_endpoints_are_tls_exactly_with_an_identity(pki):
    with pytest.raises(tls.TlsError, match="a tls/ endpoint needs --tls-ca"):
        tls.check_endpoints(["tls/127.0.0.1:7447"], None)
    with pytest.raises(tls.TlsError, match="endpoint tcp/127.0.0.1:0: with --tls-cert every endpoint is tls/"):
        tls.check_endpoints(["tls/127.0.0.1:7447", "tcp/127.0.0.1:0"], identity(pki, "agent"))
    tls.check_endpoints(["tcp/127.0.0.1:7447"], None)
    tls.check_endpoints(["tls/127.0.0.1:7447"], identity(pki, "agent"))


def test_the_world_command_refuses_a_certificate_not_its_own(pki):
    done = subprocess.run([IGRL, "world", "--listen", "tls/127.0.0.1:0", *tls_options(pki, "agent")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "the world's certificate names CN=world, this one CN=agent" in done.stderr


def received(subscriber_queue: queue.SimpleQueue, timeout: float = 10.0) -> bytes:
    return subscriber_queue.get(timeout=timeout).payload.to_bytes()


def test_an_agent_takes_ticks_from_the_world_alone(pki):
    """Over links opened either way: the world's session listens, the agent's connects to it
    (and listens), the insider's (a worker's certificate) connects to both."""
    world_endpoint, agent_endpoint = (free_loopback_endpoint().replace("tcp/", "tls/") for _ in range(2))
    with open_session([world_endpoint], [], secret=None, tls=identity(pki, "world")) as world, \
            open_session([agent_endpoint], [world_endpoint], secret=None, tls=identity(pki, "agent")) as agent, \
            open_session([], [world_endpoint, agent_endpoint], secret=None, tls=identity(pki, "insider")) as insider:
        ticks: queue.SimpleQueue = queue.SimpleQueue()
        others: queue.SimpleQueue = queue.SimpleQueue()
        subscribers = [agent.declare_subscriber(TICK, ticks.put), agent.declare_subscriber("igrl/r/other", others.put)]
        for attempt in range(100):  # until the world's puts reach the agent (links and declarations take a moment)
            world.put(TICK, b"world %d" % attempt)
            try:
                assert received(ticks, 0.1).startswith(b"world")
                break
            except queue.Empty:
                continue
        for attempt in range(100):  # the insider's link to the agent carries its other puts...
            insider.put(TICK, b"forged")
            insider.put("igrl/r/other", b"mark %d" % attempt)
            try:
                received(others, 0.1)
                break
            except queue.Empty:
                continue
        else:
            raise AssertionError("the insider's puts never reached the agent")
        world.put(TICK, b"world last")  # ...and none of its ticks: what came before "world last" is the world's
        while (payload := received(ticks)) != b"world last":
            assert payload.startswith(b"world"), payload
        del subscribers


@pytest.mark.parametrize("ca, name", [("ca", None), ("other-ca", "stranger"), ("ca", "stranger")])
def test_no_link_without_a_certificate_of_the_authority(pki, ca, name):
    """No certificate (trusting the world's authority), one of another authority (trusting
    either): zenoh opens no link, so the world's queryable never answers."""
    endpoint = free_loopback_endpoint().replace("tcp/", "tls/")
    with open_session([endpoint], [], secret=None, tls=identity(pki, "world")) as world:
        asked = []

        def answer(query) -> None:
            asked.append(query)
            query.reply(query.key_expr, b"done")

        queryable = world.declare_queryable("igrl/r/world/control", answer)
        if name is None:
            peer = zenoh.open(without_certificate(pki / "ca.pem", endpoint))
        else:
            peer = open_session([], [endpoint], secret=None,
                                tls=tls.Identity(pki / f"{ca}.pem", pki / f"{name}.pem", pki / f"{name}.key"))
        with peer:
            replies = list(peer.get("igrl/r/world/control", payload=b"status", timeout=2.0))
            assert replies == [] and list(peer.info.peers_zid()) == [] and asked == []
        del queryable


def test_an_endpoint_takes_every_port_and_refuses_one_past_the_last():
    assert check_endpoint("tcp/127.0.0.1:65535") == "tcp/127.0.0.1:65535"
    assert check_endpoint("tls/127.0.0.1:0") == "tls/127.0.0.1:0"
    for bad in ("tcp/127.0.0.1:65536", "tcp/:7447", "tcp/127.0.0.1:", "tcp/127.0.0.1", "smtp/127.0.0.1:25", "tcp/"):
        with pytest.raises(ValueError, match="PROTOCOL/HOST:PORT"):
            check_endpoint(bad)
    assert check_endpoint("unixsock-stream//tmp/igrl.sock") == "unixsock-stream//tmp/igrl.sock"
