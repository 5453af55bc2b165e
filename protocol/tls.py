"""TLS for runs across machines (docs/security.md, docs/runtime.md "Across machines").

A process given a TLS identity (`--tls-ca`, `--tls-cert`, `--tls-key`: the certificate
authority of the run, its own certificate and private key, PEM files) talks over zenoh's
`tls/HOST:PORT` endpoints only, with mutual authentication: it shows its certificate on every
link, opened or accepted, and takes a link only from a peer whose certificate the same
authority signed.  The links are encrypted.

One identity is told apart: the world's certificate names the common name `world`, and
every process with a TLS identity accepts puts on the agents' tick keys (`tick` and `stop`)
only from a peer showing that certificate (zenoh's access control, which sees the common name
of each link's peer, either way the link was opened).  A worker holding its own certificate
therefore cannot feed another worker a forged tick.
"""

from __future__ import annotations

import argparse
import base64
import binascii
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

WORLD_NAME = "world"
"""The common name of the world's certificate: the one peer whose ticks an agent takes."""
TICK_KEYS = "igrl/*/agent/*/tick"
_PEM = re.compile(rb"-----BEGIN ([A-Z0-9 ]+)-----\s*(.*?)\s*-----END \1-----", re.S)
_COMMON_NAME = bytes.fromhex("550403")  # the OID 2.5.4.3, in DER


class TlsError(ValueError):
    """A TLS option or file that cannot be used; the message says which and why."""


@dataclass(frozen=True)
class Identity:
    """A process's TLS identity: the run's certificate authority, its certificate and key."""

    ca: Path
    cert: Path
    key: Path

    def zenoh_tls(self) -> dict:
        """zenoh's `transport/link/tls`: this certificate on both sides of every link, the peer's
        checked against the authority (and, on connecting, against the address connected to)."""
        return {"root_ca_certificate": str(self.ca), "enable_mtls": True, "verify_name_on_connect": True,
                "listen_certificate": str(self.cert), "listen_private_key": str(self.key),
                "connect_certificate": str(self.cert), "connect_private_key": str(self.key)}


def access_control() -> dict:
    """zenoh's `access_control` for a process with a TLS identity: puts (and deletes) on any
    agent's tick key come in only from the peer with the world's certificate; all else is allowed.
    Of the subjects a link matches, one allowing is enough (zenoh's rule): the world's link
    matches both, every other link only `anyone`."""
    ticks = {"messages": ["put", "delete"], "flows": ["ingress"], "key_exprs": [TICK_KEYS]}
    return {
        "enabled": True,
        "default_permission": "allow",
        "rules": [{"id": "ticks", "permission": "deny", **ticks},
                  {"id": "ticks-of-the-world", "permission": "allow", **ticks}],
        "subjects": [{"id": "anyone"}, {"id": "world", "cert_common_names": [WORLD_NAME]}],
        "policies": [{"rules": ["ticks"], "subjects": ["anyone"]},
                     {"rules": ["ticks-of-the-world"], "subjects": ["world"]}],
    }


def identity(ca: str | Path, cert: str | Path, key: str | Path) -> Identity:
    """A checked identity: three readable PEM files of the right kinds, the key unencrypted
    and readable by its owner only."""
    found = Identity(Path(ca).absolute(), Path(cert).absolute(), Path(key).absolute())
    _pem(found.ca, "--tls-ca", ("CERTIFICATE",))
    _pem(found.cert, "--tls-cert", ("CERTIFICATE",))
    kind = _pem(found.key, "--tls-key", ("PRIVATE KEY", "EC PRIVATE KEY", "RSA PRIVATE KEY", "ENCRYPTED PRIVATE KEY"))
    if kind == "ENCRYPTED PRIVATE KEY":
        raise TlsError(f"--tls-key {key}: the key is encrypted, which zenoh cannot read; "
                       f"write it unencrypted (openssl pkey -in {key} -out PLAIN.key) and keep it private")
    if os.name == "posix" and found.key.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise TlsError(f"--tls-key {key}: others than its owner may read it; run chmod 600 {key}")
    return found


def common_name(path: str | Path) -> str | None:
    """The common name (CN) in the subject of the first certificate of a PEM file, or None."""
    der = _blocks(Path(path).read_bytes()).get("CERTIFICATE")
    try:
        tbs = _elements(_elements(_elements(der)[0][1])[0][1])  # Certificate -> TBSCertificate's fields
        subject = tbs[5 if tbs[0][0] == 0xA0 else 4][1]  # [version], serial, algorithm, issuer, validity, subject
        for _, names in _elements(subject):  # each a SET of (OID, value)
            for _, pair in _elements(names):
                (_, oid), (_, value) = _elements(pair)[:2]
                if oid == _COMMON_NAME:
                    return value.decode("utf-8", errors="replace")
    except (TypeError, IndexError, ValueError):
        raise TlsError(f"{path}: not a certificate igrl can read (PEM, X.509)") from None
    return None


def add_arguments(group: argparse._ArgumentGroup) -> None:
    group.add_argument("--tls-ca", metavar="PEM", help="certificate of the run's certificate authority: with "
                       "--tls-cert and --tls-key, this process talks over tls/HOST:PORT endpoints only, and takes "
                       "links only from peers with a certificate this authority signed (docs/runtime.md)")
    group.add_argument("--tls-cert", metavar="PEM", help="this process's certificate, signed by --tls-ca (the "
                       f"world's names CN={WORLD_NAME}; its subject alternative names, the addresses it listens on)")
    group.add_argument("--tls-key", metavar="PEM", help="this process's private key, readable by its owner only")


_current: Identity | None = None


def use_files(args: argparse.Namespace, world: bool = False) -> None:
    """Make the identity of `args` (--tls-ca, --tls-cert, --tls-key) this process's, if given.
    The world's certificate must name CN=world, and no one else's may."""
    global _current
    given = {"--tls-ca": args.tls_ca, "--tls-cert": args.tls_cert, "--tls-key": args.tls_key}
    if not any(given.values()):
        return
    if not all(given.values()):
        missing = ", ".join(name for name, value in given.items() if not value)
        raise TlsError(f"give --tls-ca, --tls-cert and --tls-key together (missing {missing})")
    found = identity(args.tls_ca, args.tls_cert, args.tls_key)
    name = common_name(found.cert)
    if world and name != WORLD_NAME:
        raise TlsError(f"--tls-cert {args.tls_cert}: the world's certificate names CN={WORLD_NAME}, this one "
                       f"CN={name}; agents take ticks only from CN={WORLD_NAME} (docs/runtime.md)")
    if not world and name == WORLD_NAME:
        raise TlsError(f"--tls-cert {args.tls_cert}: CN={WORLD_NAME} is the world's certificate; another process "
                       "holding it could send every agent ticks: give this one a certificate of its own")
    _current = found


def current() -> Identity | None:
    """This process's TLS identity (use_files), or None."""
    return _current


def check_endpoints(endpoints: list[str] | tuple[str, ...], tls: Identity | None) -> None:
    """TlsError unless every endpoint is tls/ with an identity, and none is without one."""
    for endpoint in endpoints:
        secure = endpoint.startswith("tls/")
        if tls is None and secure:
            raise TlsError(f"endpoint {endpoint}: a tls/ endpoint needs --tls-ca, --tls-cert and --tls-key")
        if tls is not None and not secure:
            raise TlsError(f"endpoint {endpoint}: with --tls-cert every endpoint is tls/HOST:PORT (give --listen "
                           "and --connect so): another would take links from peers without a certificate")


def _pem(path: Path, option: str, kinds: tuple[str, ...]) -> str:
    """The kind of the first PEM block of `path`, one of `kinds`, or TlsError."""
    try:
        blocks = _blocks(path.read_bytes())
    except FileNotFoundError:
        raise TlsError(f"{option} {path}: no such file") from None
    except OSError as error:
        raise TlsError(f"{option} {path}: cannot be read ({error.strerror or error})") from None
    kind = next((k for k in blocks if k in kinds), None)
    if kind is None:
        raise TlsError(f"{option} {path}: expected a PEM file with a {kinds[0].lower()} (-----BEGIN {kinds[0]}-----), "
                       f"found {', '.join(blocks) or 'no PEM block'}")
    return kind


def _blocks(text: bytes) -> dict[str, bytes]:
    """The DER of the first PEM block of each kind in `text`."""
    found: dict[str, bytes] = {}
    for kind, body in _PEM.findall(text):
        try:
            found.setdefault(kind.decode(), base64.b64decode(body, validate=False))
        except (binascii.Error, ValueError):
            continue
    return found


def _elements(der: bytes) -> list[tuple[int, bytes]]:
    """(tag, content) of each DER element in `der`, in order; ValueError when truncated."""
    out, pos = [], 0
    while pos < len(der):
        tag, size = der[pos], der[pos + 1]
        pos += 2
        if size & 0x80:
            count = size & 0x7F
            size, pos = int.from_bytes(der[pos:pos + count], "big"), pos + count
        if pos + size > len(der):
            raise ValueError("truncated DER")
        out.append((tag, der[pos:pos + size]))
        pos += size
    return out
