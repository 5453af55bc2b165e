"""A run's secret: what every process of a run proves it knows before zenoh lets it talk to
any other (docs/security.md).

igrl uses zenoh's own user-password authentication: every session of a run is configured with
user `igrl`, the secret as its password, and a dictionary holding that one pair, so a link to
any of its processes opens only for a peer that knows the secret; a forger never reaches a
key.  The secret travels in the environment (IGRL_SECRET) or a file only its owner can read
(`--secret-file`), never on a command line, where `ps` shows it.
"""

from __future__ import annotations

import os
import secrets
import stat
import tempfile
from pathlib import Path

from . import tls

VARIABLE = "IGRL_SECRET"
USER = "igrl"
_ALPHABET = set("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_.~+/=")


class SecretError(ValueError):
    """A secret, or a secret file, that cannot be used; the message says why and where."""


def new_secret() -> str:
    """A fresh secret: 256 random bits, URL-safe text."""
    return secrets.token_urlsafe(32)


def check(secret: str, where: str) -> str:
    if not 16 <= len(secret) <= 256 or not set(secret) <= _ALPHABET:
        raise SecretError(f"{where}: a secret is 16 to 256 characters of letters, digits and -_.~+/= "
                          f"(got {len(secret)} characters)")
    return secret


def from_environment() -> str | None:
    """IGRL_SECRET, checked, or None when it is unset or empty."""
    value = os.environ.get(VARIABLE, "").strip()
    return check(value, VARIABLE) if value else None


def read_file(path: str | Path) -> str:
    """The secret in a file that only its owner may read."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text(encoding="ascii").strip()
    except FileNotFoundError:
        raise SecretError(f"{path}: no such secret file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SecretError(f"{path}: cannot be read as a secret file ({error})") from None
    if os.name == "posix" and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SecretError(f"{path}: others than its owner may read it; run chmod 600 {path}")
    return check(text, str(path))


def write_file(path: str | Path, secret: str) -> Path:
    """Write the secret to a new file readable by its owner only (replacing one there)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")  # mode 0600
    with os.fdopen(fd, "w", encoding="ascii") as out:
        out.write(secret + "\n")
    os.replace(temporary, path)
    return path


def auth_config(secret: str) -> tuple[dict, Path]:
    """zenoh's `transport/auth/usrpwd` for this secret, and the dictionary file it names (owner
    only; zenoh reads it when the session opens, so it can be removed right after)."""
    fd, dictionary = tempfile.mkstemp(prefix="igrl-auth-")
    with os.fdopen(fd, "w", encoding="ascii") as out:
        out.write(f"{USER}:{secret}\n")
    return {"user": USER, "password": secret, "dictionary_file": dictionary}, Path(dictionary)


SECRET_FILE_HELP = ("file holding the run's secret, readable by its owner only (igrl run writes RUN_DIR/secret); "
                    "default: the IGRL_SECRET environment variable, else none (anyone who reaches the endpoint "
                    "can talk to this process: docs/security.md)")


def use_file(path: str | Path | None) -> None:
    """Make the secret in `path` this process's (IGRL_SECRET), if a path is given."""
    if path is not None:
        os.environ[VARIABLE] = read_file(path)


def hint() -> str:
    """What to add to a "nobody answered" message: what keeps this process out, if it may be that."""
    if tls.current() is not None:
        return (" (over TLS, a link opens only between certificates of one authority, --tls-ca, and the address "
                "connected to must be in the certificate's subject alternative names)")
    if from_environment() is not None:
        return ""
    return " (a run that igrl run started answers only a process that knows its secret: --secret-file OUT.run/secret)"
