"""Parameter tables as files: a versioned .npz, written atomically, checked on load.

A file holds `theta` of shape (replicas, agents, 256, 4), the agents' colours, and a
JSON `meta` object (how the tables were learned).  Loading a file that is not such a
table, or of another version, raises ParamsFileError naming the file and the problem.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

FORMAT = "igrl-params"
VERSION = 1


class ParamsFileError(ValueError):
    """A parameter file that cannot be used; the message says which and why."""


@dataclass
class PolicyTables:
    """Learned tables of several replicas of one roster."""

    theta: np.ndarray  # (replicas, agents, 256, 4)
    colours: np.ndarray  # (agents,)
    meta: dict = field(default_factory=dict)
    source: str = ""
    """The file the tables were read from, if any."""

    def __post_init__(self) -> None:
        self.theta = np.asarray(self.theta, dtype=np.float64)
        self.colours = np.asarray(self.colours, dtype=np.int8)
        expected = (N_REDUCED_OBSERVATIONS, N_ACTIONS)
        if self.theta.ndim != 4 or self.theta.shape[2:] != expected:
            raise ValueError(f"theta must have shape (replicas, agents, 256, 4), got {self.theta.shape}")
        if self.colours.shape != (self.theta.shape[1],):
            raise ValueError(f"{self.theta.shape[1]} agents but {self.colours.size} colours")

    def for_roster(self, colours, replicas: int) -> np.ndarray:
        """Tables for `replicas` worlds of a roster: agent i of colour c takes a copy of the
        (j mod n_c)-th learned agent of colour c, j its rank among the roster's agents of c;
        world r takes replica r mod (replicas learned)."""
        colours = np.asarray(colours)
        source = np.empty(len(colours), dtype=np.int64)
        for c in np.unique(colours):
            learned = np.flatnonzero(self.colours == c)
            if len(learned) == 0:
                raise ValueError(f"no learned agent of colour {c} to copy")
            wanted = np.flatnonzero(colours == c)
            source[wanted] = learned[np.arange(len(wanted)) % len(learned)]
        worlds = np.arange(replicas) % self.theta.shape[0]
        return self.theta[worlds][:, source]


def save(path: str | os.PathLike, tables: PolicyTables) -> None:
    """Write atomically: a temporary file beside the target, fsync, then rename over it."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(
                f,
                format=np.array(FORMAT),
                version=np.array(VERSION),
                theta=tables.theta,
                colours=tables.colours,
                meta=np.array(json.dumps(tables.meta)),
            )
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load(path: str | os.PathLike) -> PolicyTables:
    """Read and check a parameter file."""
    def fail(why: str) -> ParamsFileError:
        return ParamsFileError(f"{path}: {why}")

    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            missing = {"format", "version", "theta", "colours", "meta"} - names
            if missing:
                raise fail(f"not an igrl parameter file (missing {', '.join(sorted(missing))})")
            if str(data["format"]) != FORMAT:
                raise fail(f"not an igrl parameter file (format {str(data['format'])!r})")
            version = int(data["version"])
            if version != VERSION:
                raise fail(f"parameter file version {version}; this igrl reads version {VERSION}")
            theta, colours, meta = data["theta"], data["colours"], json.loads(str(data["meta"]))
    except FileNotFoundError:
        raise fail("no such file") from None
    except (zipfile.BadZipFile, OSError, EOFError, ValueError) as error:
        if isinstance(error, ParamsFileError):
            raise
        raise fail(f"not a readable parameter file ({error})") from None
    if not np.issubdtype(theta.dtype, np.floating) or not np.isfinite(theta).all():
        raise fail("theta holds non-finite or non-float values")
    try:
        return PolicyTables(theta, colours, meta, str(path))
    except ValueError as error:
        raise fail(str(error)) from None
