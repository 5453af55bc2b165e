"""Which igrl made a result: its version, the git commit of its source when it runs from a
checkout, and whether the compiled kernels or their pure-Python twins ran
(`protocol.backend`).  `igrl --version` prints it; parameter files, `results.json` and the
CLI's JSON outputs carry it as `provenance`."""

from __future__ import annotations

import functools
import os
import subprocess
from importlib import metadata
from pathlib import Path

from . import backend

SOURCE = Path(__file__).resolve().parent.parent
"""The directory of igrl's packages: a checkout's root, or site-packages when installed."""


@functools.cache
def version() -> str:
    """igrl's installed version ("unknown" for a source tree on sys.path that was never installed)."""
    try:
        return metadata.version("igrl")
    except metadata.PackageNotFoundError:
        return "unknown"


@functools.cache
def commit() -> str | None:
    """`git rev-parse --short HEAD` of the checkout igrl runs from, with "-dirty" when tracked
    files differ from it; None when igrl does not run from a checkout (an installed wheel) or
    git is not there."""
    try:
        top, head = _git("rev-parse", "--show-toplevel", "--short", "HEAD").splitlines()
        if Path(top).resolve() != SOURCE:  # site-packages inside some other repository
            return None
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    return head + ("-dirty" if dirty else "")


def _git(*args: str) -> str:
    # GIT_OPTIONAL_LOCKS=0: git status does not take the index lock that a git command being run in
    # the same checkout may hold.
    return subprocess.run(["git", *args], cwd=SOURCE, capture_output=True, text=True, check=True, timeout=10,
                          env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"}).stdout.strip()


def provenance() -> dict:
    """{"igrl": version, "commit": commit or None, "backend": "compiled" or "pure-python"}."""
    return {"igrl": version(), "commit": commit(), "backend": backend.active()}


def describe() -> str:
    """One line, as `igrl --version` prints it: igrl 0.1.0 (commit 1a2b3c4, kernels: compiled)."""
    where = f"commit {commit()}, " if commit() else ""
    return f"igrl {version()} ({where}kernels: {backend.active()})"
