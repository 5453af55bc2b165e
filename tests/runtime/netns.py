"""Two hosts on one machine for tests across machines: two network namespaces joined by a
veth pair (one address each), and certificates made with openssl, as docs/runtime.md shows.

Making namespaces needs root (CAP_NET_ADMIN) and iproute2; `unavailable()` says why not."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

from protocol.session import config

SUBNET = "10.231.0"


def unavailable() -> str | None:
    """Why this machine cannot make the namespaces and certificates here, or None."""
    if os.name != "posix" or os.geteuid() != 0:
        return "making network namespaces needs root (ip netns add)"
    for tool in ("ip", "openssl"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed"
    return None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@dataclass
class Hosts:
    """Namespaces `a` (address SUBNET.1) and `b` (SUBNET.2), linked by a veth pair."""

    a: str
    b: str
    address_a: str = f"{SUBNET}.1"
    address_b: str = f"{SUBNET}.2"

    def inside(self, namespace: str) -> list[str]:
        """The prefix that runs a command in `namespace`."""
        return ["ip", "netns", "exec", namespace]

    @classmethod
    def make(cls, tag: str) -> Hosts:
        """New namespaces igrl-<tag>-a and -b; CalledProcessError (with ip's stderr) if refused.
        The addresses live inside the namespaces, so tests running at once do not collide."""
        hosts = cls(f"igrl-{tag}-a", f"igrl-{tag}-b")
        _ip("netns", "add", hosts.a)
        try:
            _ip("netns", "add", hosts.b)
        except BaseException:
            _ip("netns", "del", hosts.a)
            raise
        try:
            _ip("link", "add", f"ig{tag}a", "netns", hosts.a, "type", "veth", "peer", "name", f"ig{tag}b",
                "netns", hosts.b)
            for namespace, device, address in ((hosts.a, f"ig{tag}a", hosts.address_a),
                                               (hosts.b, f"ig{tag}b", hosts.address_b)):
                _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", device)
                _ip("-n", namespace, "link", "set", device, "up")
                _ip("-n", namespace, "link", "set", "lo", "up")
        except BaseException:
            hosts.remove()
            raise
        return hosts

    def remove(self) -> None:
        """Kill whatever still runs in the namespaces and delete them (the veth pair goes too)."""
        for namespace in (self.a, self.b):
            pids = subprocess.run(["ip", "netns", "pids", namespace], capture_output=True, text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except OSError:
                    pass
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True)


def openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, text=True)


def authority(folder: Path, name: str) -> Path:
    """A certificate authority: folder/name.pem and its key folder/name.key (as docs/runtime.md)."""
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes", "-keyout",
            f"{name}.key", "-out", f"{name}.pem", "-days", "2", "-subj", f"/CN={name}", cwd=folder)
    return folder / f"{name}.pem"


def certificate(folder: Path, name: str, address: str, ca: str = "ca") -> tuple[Path, Path]:
    """A certificate of common name `name` for `address`, signed by authority `ca`: its PEM
    file and its private key (owner only), made as docs/runtime.md shows."""
    (folder / f"{name}.ext").write_text(f"subjectAltName=IP:{address}\nextendedKeyUsage=serverAuth,clientAuth\n")
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes", "-keyout", f"{name}.key",
            "-out", f"{name}.csr", "-subj", f"/CN={name}", cwd=folder)
    openssl("x509", "-req", "-in", f"{name}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}.key", "-CAcreateserial",
            "-out", f"{name}.pem", "-days", "2", "-extfile", f"{name}.ext", cwd=folder)
    (folder / f"{name}.key").chmod(0o600)
    return folder / f"{name}.pem", folder / f"{name}.key"


def without_certificate(ca: Path, endpoint: str, auth: dict | None = None):
    """The zenoh config of a peer that trusts authority `ca` but shows no certificate of its own."""
    conf = config([], [endpoint], auth)
    conf.insert_json5("transport/link/tls", json.dumps({"root_ca_certificate": str(ca)}))
    return conf


def tls_options(folder: Path, name: str, ca: str = "ca") -> list[str]:
    """--tls-ca, --tls-cert and --tls-key of certificate `name` in `folder`."""
    return ["--tls-ca", str(folder / f"{ca}.pem"), "--tls-cert", str(folder / f"{name}.pem"),
            "--tls-key", str(folder / f"{name}.key")]
