"""Running an experiment's units (`orchestrator.experiments`): one after another, over `jobs`
processes, or one share of them on this machine (`share`, for a cluster's job array), each
finished unit appended to `units.jsonl` in the experiment's folder.  The pieces are the same
wherever a unit was played, so the folders of the shares join (`merge`) into the results of one
run, and a run that was stopped continues from the units it had finished."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path

from protocol.provenance import provenance

from .checks import UsageError
from .experiments import Memo, Scale, Settings, Unit, play, units
from .runtime import RuntimeFactory, in_process
from .zenoh_runtime import OverZenoh, RuntimeFailure

UNITS_FILE = "units.jsonl"


@dataclass(frozen=True)
class Share:
    """Share `index` (1..count) of an experiment's units."""

    index: int
    count: int

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


def share_of(all_units: list[Unit], share: Share | None) -> list[Unit]:
    """The units of one share: the costliest first, each to the share with the least work so
    far (ties to the lowest), so that shares take about as long; the same split on every host."""
    if share is None:
        return all_units
    loads = [0.0] * share.count
    owner: dict[tuple, int] = {}
    for unit in sorted(all_units, key=lambda u: -u.cost):
        k = loads.index(min(loads))
        owner[unit.key] = k
        loads[k] += unit.cost
    return [u for u in all_units if owner[u.key] == share.index - 1]


@dataclass(frozen=True)
class Where:
    """Where units play, as a value a process of the pool can be sent: in this process, or
    over a world service and worker processes with their logs in `logs`."""

    runtime: str = "in-process"
    logs: Path | None = None

    def factory(self, unit_index: int) -> RuntimeFactory:
        if self.runtime == "in-process":
            return in_process
        return OverZenoh(self.logs, prefix=f"u{unit_index}-")


# ---------------------------------------------------------------- the units file


def settings_json(settings: Settings) -> dict:
    return json.loads(json.dumps(asdict(settings)))


def settings_of(data: dict, where: str) -> Settings:
    try:
        scale = dict(data["scale"])
        scale["cells"] = tuple(tuple(c) for c in scale["cells"])
        scale["groups"] = tuple(tuple(g) for g in scale["groups"])
        return Settings(data["name"], tuple(data["seeds"]), Scale(**scale), tuple(data["alphas"]),
                        tuple(data["betas"]), bool(data["quick"]), bool(data.get("with_auto", False)))
    except (KeyError, TypeError, ValueError) as e:
        raise UsageError(f"{where}: not an experiment's settings ({e})") from None


@dataclass
class UnitsFile:
    """A folder's `units.jsonl`: a header line (the settings, the share), then one line per
    finished unit, written and flushed as each finishes."""

    path: Path
    settings: Settings
    share: Share | None
    pieces: dict[tuple, dict] = field(default_factory=dict)
    seconds: dict[tuple, float] = field(default_factory=dict)

    @classmethod
    def read(cls, path: Path) -> UnitsFile:
        """A units file; a last line cut short by a kill is left out."""
        try:
            lines = path.read_text().splitlines()
        except OSError as e:
            raise UsageError(f"{path}: cannot read it ({e.strerror})") from None
        try:
            header = json.loads(lines[0])
        except (IndexError, json.JSONDecodeError):
            raise UsageError(f"{path}:1: not the header of an experiment's units") from None
        share = Share(*header["share"]) if header.get("share") else None
        found = cls(path, settings_of(header.get("settings", {}), f"{path}:1"), share)
        for number, line in enumerate(lines[1:], 2):
            try:
                entry = json.loads(line)
                key = tuple(entry["key"])
                found.pieces[key], found.seconds[key] = entry["piece"], float(entry["seconds"])
            except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                if number == len(lines):
                    break  # the unit being written when the run was killed: played again
                raise UsageError(f"{path}:{number}: not a finished unit") from None
        return found

    def write(self) -> None:
        """The header and every unit held, written anew."""
        self.start()
        with open(self.path, "a") as f:
            for key, piece in self.pieces.items():
                f.write(self._line(key, piece, self.seconds[key]))

    def start(self) -> None:
        header = {"experiment": self.settings.name, "settings": settings_json(self.settings),
                  "share": [self.share.index, self.share.count] if self.share else None, "provenance": provenance()}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text(json.dumps(header) + "\n")

    def add(self, key: tuple, piece: dict, seconds: float) -> None:
        self.pieces[key], self.seconds[key] = piece, seconds
        with open(self.path, "a") as f:
            f.write(self._line(key, piece, seconds))
            f.flush()
            os.fsync(f.fileno())

    @staticmethod
    def _line(key: tuple, piece: dict, seconds: float) -> str:
        return json.dumps({"key": list(key), "piece": piece, "seconds": round(seconds, 3)}) + "\n"


# ---------------------------------------------------------------- playing


class Tally:
    """Progress over units of unequal cost: a line per finished unit with the share of the
    work done and the time left at the rate so far."""

    def __init__(self, name: str, todo: list[Unit], done_before: int, report: Callable[[str], None]) -> None:
        self.name, self.report = name, report
        self.total_units, self.done_units = len(todo) + done_before, done_before
        self.total, self.done = sum(u.cost for u in todo), 0.0
        self.began = time.monotonic()

    def finished(self, unit: Unit) -> None:
        self.done_units += 1
        self.done += unit.cost
        elapsed = time.monotonic() - self.began
        left = elapsed * (self.total - self.done) / self.done if self.done else 0.0
        pct = 100 * self.done / self.total if self.total else 100.0
        self.report(f"{self.name}: {self.done_units}/{self.total_units} units, {pct:.0f}% of the work, "
                    f"{_duration(left)} left ({unit.label} done)")


def _duration(seconds: float) -> str:
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


_MEMO: Memo = {}
"""The 2a2c tables learned in this process of the pool (one pool per experiment)."""


def _play_in_pool(settings: Settings, key: tuple, where: Where, index: int) -> tuple[tuple, dict, float]:
    began = time.perf_counter()
    piece = play(settings, key, where.factory(index), _MEMO)
    return key, piece, time.perf_counter() - began


def _join_pool(parent: int) -> None:
    """A process of the pool leaves interrupts to the experiment's process, which stops it, and
    exits when that process is gone (killed), rather than play on for no one."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


@contextmanager
def _interruptible() -> Iterator[None]:
    """SIGINT and SIGTERM raise KeyboardInterrupt here (the experiment stops, its pool with it,
    its finished units kept), also where the shell started it with SIGINT ignored (in the
    background), as igrl train takes them; the handlers before are restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame) -> None:
        raise KeyboardInterrupt

    before = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)


def play_units(settings: Settings, todo: list[Unit], index: dict[tuple, int], where: Where,
               jobs: int) -> Iterator[tuple[Unit, dict, float]]:
    """Each unit of `todo` with its piece and seconds, as they finish: in this process with one
    job, else over `jobs` processes (the costliest units first, so that none is left alone at the
    end).  A process of the pool that dies raises PoolDied; the units finished are kept."""
    by_key = {u.key: u for u in todo}
    if jobs <= 1 or len(todo) <= 1:
        memo: Memo = {}
        for unit in todo:
            began = time.perf_counter()
            piece = play(settings, unit.key, where.factory(index[unit.key]), memo)
            yield unit, piece, time.perf_counter() - began
        return
    order = sorted(todo, key=lambda u: -u.cost)
    pool = ProcessPoolExecutor(min(jobs, len(todo)), multiprocessing.get_context("spawn"),
                               initializer=_join_pool, initargs=(os.getpid(),))
    try:
        pending = {pool.submit(_play_in_pool, settings, u.key, where, index[u.key]) for u in order}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                try:
                    key, piece, seconds = future.result()
                except BrokenProcessPool:
                    raise PoolDied() from None
                yield by_key[tuple(key)], piece, seconds
    finally:
        for process in multiprocessing.active_children():
            process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)


class PoolDied(RuntimeFailure):
    def __init__(self) -> None:
        super().__init__("a process of the experiment's pool died (killed, or out of memory); the units it had "
                         "finished are kept: run the same command again to go on")


def default_jobs() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_units(settings: Settings, folder: Path, where: Where, jobs: int, share: Share | None = None,
              report: Callable[[str], None] = lambda _: None) -> UnitsFile:
    """Play the units of `settings` (or of one share) not yet in `folder`'s units file, adding
    each to it as it finishes; the file with every unit of the share."""
    all_units = units(settings)
    mine = share_of(all_units, share)
    path = folder / UNITS_FILE
    found = UnitsFile(path, settings, share)
    if path.exists():
        found = UnitsFile.read(path)
        if settings_json(found.settings) != settings_json(settings) or found.share != share:
            raise UsageError(f"--out {folder}: holds units of another experiment or share ({path}); choose "
                             "another --out, or remove the folder")
        found.pieces = {k: v for k, v in found.pieces.items() if k in {u.key for u in mine}}
    else:
        found.start()
    todo = [u for u in mine if u.key not in found.pieces]
    if found.pieces:
        report(f"{settings.name}: {len(found.pieces)} of {len(mine)} units were done by an earlier run; "
               f"playing the {len(todo)} left")
    jobs = min(jobs, max(1, len(todo)))
    report(f"{settings.name}: {len(todo)} units on {jobs} process{'es' if jobs > 1 else ''}"
           + (f" (share {share} of the experiment's {len(all_units)})" if share else ""))
    tally = Tally(settings.name, todo, len(mine) - len(todo), report)
    index = {u.key: i for i, u in enumerate(all_units)}
    with _interruptible():
        for unit, piece, seconds in play_units(settings, todo, index, where, jobs):
            found.add(unit.key, piece, seconds)
            tally.finished(unit)
    return found


def merged(folders: list[Path], into: Path) -> UnitsFile:
    """The units of the folders of one experiment's shares (or of any runs of the same
    settings), written into the folder `into`; refused unless they hold every unit."""
    if not folders:
        raise UsageError("merge: name the folders of the shares to join")
    files = [UnitsFile.read(Path(f) / UNITS_FILE) for f in folders]
    joined = UnitsFile(into / UNITS_FILE, files[0].settings, None)
    for f in files:
        if settings_json(f.settings) != settings_json(joined.settings):
            raise UsageError(f"merge: {f.path} holds another experiment or other settings than {files[0].path}")
        for key, piece in f.pieces.items():
            if key in joined.pieces and joined.pieces[key] != piece:
                raise UsageError(f"merge: unit {list(key)} differs between the folders (other code or backend?)")
            joined.pieces[key], joined.seconds[key] = piece, f.seconds[key]
    missing = [u for u in units(joined.settings) if u.key not in joined.pieces]
    if missing:
        raise UsageError(f"merge: {len(missing)} units are in none of the folders, the first {missing[0].label}: "
                         "is a share missing, or still running?")
    joined.write()
    return joined
