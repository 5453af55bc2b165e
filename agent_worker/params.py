"""Parameter tables as files: a versioned .npz, written atomically, checked on load.

A file holds `theta` of shape (replicas, agents, 256, 4) (or 1024 rows, for learners of
raw observations), the agents' colours, and a JSON `meta` object (how the tables were
learned, and where each agent came from).  Loading a file that is not such a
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

from protocol.messages import COLOURS
from protocol.observations import N_RAW_OBSERVATIONS

from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

FORMAT = "igrl-params"
VERSION = 1
TABLE_ROWS = (N_REDUCED_OBSERVATIONS, N_RAW_OBSERVATIONS)  # tables over reduced or raw observations


class ParamsFileError(ValueError):
    """A parameter file that cannot be used; the message says which and why."""


class OutputPathError(ValueError):
    """A place where an output file cannot be written; the message says why."""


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
        if self.theta.ndim != 4 or self.theta.shape[2] not in TABLE_ROWS or self.theta.shape[3] != N_ACTIONS:
            raise ValueError(f"theta must have shape (replicas, agents, 256 or 1024, 4), got {self.theta.shape}")
        if self.colours.shape != (self.theta.shape[1],):
            raise ValueError(f"{self.theta.shape[1]} agents but {self.colours.size} colours")
        if self.colours.size and not np.isin(self.colours, (0, 1)).all():
            raise ValueError(f"agent colours are 0 (yellow) or 1 (blue), got {sorted(set(self.colours.tolist()))}")

    def for_roster(self, colours, replicas: int) -> np.ndarray:
        """Tables for `replicas` worlds of a roster: agent i of colour c takes a copy of the
        (j mod n_c)-th learned agent of colour c, j its rank among the roster's agents of c;
        world r takes replica r mod (replicas learned)."""
        colours = np.asarray(colours)
        source = np.empty(len(colours), dtype=np.int64)
        for c in np.unique(colours):
            learned = np.flatnonzero(self.colours == c)
            if len(learned) == 0:
                name, where = COLOURS[int(c)], self.source or "the given tables"
                raise ValueError(f"{where}: no learned {name} agent to copy for the {name} agents (it holds "
                                 f"{len(self.colours)} agent(s), none {name})")
            wanted = np.flatnonzero(colours == c)
            source[wanted] = learned[np.arange(len(wanted)) % len(learned)]
        worlds = np.arange(replicas) % self.theta.shape[0]
        return self.theta[worlds][:, source]


def save(path: str | os.PathLike, tables: PolicyTables) -> None:
    """Write atomically: a temporary file beside the target, fsync, then rename over it."""
    def write(f) -> None:
        np.savez(
            f,
            format=np.array(FORMAT),
            version=np.array(VERSION),
            theta=tables.theta,
            colours=tables.colours,
            meta=np.array(json.dumps(tables.meta)),
        )

    write_atomically(path, write)


def write_atomically(path: str | os.PathLike, content) -> None:
    """Replace `path` by new content, or leave it as it was: `content` (text, bytes, or a
    function writing to a binary file) goes to a temporary file beside the target, which is
    flushed to disk and renamed over it.  The file gets the umask's usual mode."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; an output is as readable as any other file
        with os.fdopen(fd, "wb") as f:
            if callable(content):
                content(f)
            else:
                f.write(content.encode("utf-8") if isinstance(content, str) else content)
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

    if Path(path).is_dir():
        raise fail("is a directory, not a parameter file")
    if Path(path).exists() and not zipfile.is_zipfile(path):
        raise fail("not an igrl parameter file (those are .npz archives written by igrl train, run or worker)")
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
    except PermissionError:
        raise fail("not readable (permission denied)") from None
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


def check_output(path: str | None, option: str) -> Path | None:
    """An output file that can be written: not a directory, in a directory that exists (or is
    created now) and takes a new file.  Checked by writing and removing a probe file."""
    if path is None:
        return None
    if path == "":
        raise OutputPathError(f"{option}: an empty path; give a file name such as runs/p.npz")
    target = Path(path)
    if target.is_dir():
        raise OutputPathError(f"{option} {path}: is a directory; give a file name inside it")
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise OutputPathError(f"{option} {path}: {_first_file(parent)} is a file, not a directory") from None
    except OSError as error:
        raise OutputPathError(f"{option} {path}: cannot create the directory {parent}: {error.strerror}; "
                              "give a path in a directory you can write") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise OutputPathError(f"{option} {path}: cannot write in {parent}: {error.strerror}; "
                              "give a path in a directory you can write") from None
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputPathError(f"{option} {path}: exists and is not writable; give another name, or make it "
                              "writable")
    return target


def _first_file(path: Path) -> Path:
    """The first component of `path` that exists and is not a directory."""
    for part in reversed([path, *path.parents]):
        if part.exists() and not part.is_dir():
            return part
    return path
