"""Child processes of a run: a world service and agent workers, started with subprocess
(never fork: the orchestrator holds an open zenoh session), each in its own session so that
a Ctrl-C at the terminal reaches only the orchestrator, which then stops them in order.
Every child is reaped on close; one that lingers is killed.  A `Placement` starts the children
of one module elsewhere (in a network namespace: `ip netns exec NS`), with the options they
need there (their TLS identity, an address to listen on)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from protocol.session import tune_environment


@dataclass
class Child:
    name: str
    process: subprocess.Popen
    log: Path

    def tail(self, lines: int = 12) -> str:
        """The end of the child's log, to show when it failed."""
        try:
            text = self.log.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


@dataclass(frozen=True)
class Placement:
    """Where the children of one module start: `prefix` runs before the interpreter (a
    command that execs it, keeping its process id: `ip netns exec NS`), and `args` go after
    the child's own."""

    prefix: tuple[str, ...] = ()
    args: tuple[str, ...] = ()


class Processes:
    """The children of one run; `close` stops every one of them."""

    def __init__(self, log_dir: Path, env: dict | None = None,
                 placements: Mapping[str, Placement] | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: list[Child] = []
        self.env = dict(env or {})  # added to every child's environment (the run's secret)
        self.placements = dict(placements or {})  # module -> where its children start

    def start(self, name: str, module: str, args: list[str], env: dict | None = None) -> Child:
        """`python -m module args...` (with `env` added to this process's environment, and
        the module's placement), its output to log_dir/name.log."""
        log = self.log_dir / f"{name}.log"
        env = tune_environment({**os.environ, **self.env, **(env or {})})
        env.setdefault("OMP_NUM_THREADS", "1")
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        place = self.placements.get(module, Placement())
        command = [*place.prefix, sys.executable, "-m", module, *args, *place.args]
        with open(log, "ab") as out:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                       env=env, start_new_session=True)
        child = Child(name, process, log)
        self.children.append(child)
        return child

    def alive(self) -> list[Child]:
        return [c for c in self.children if c.process.poll() is None]

    def wait(self, children: list[Child], timeout: float) -> list[Child]:
        """Wait for these children to exit; returns those still running after `timeout`."""
        due = time.monotonic() + timeout
        for child in children:
            try:
                child.process.wait(max(0.0, due - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
        return [c for c in children if c.process.poll() is None]

    def close(self, grace: float = 5.0) -> None:
        """Terminate what still runs, wait `grace` seconds, then kill the rest."""
        running = self.alive()
        for child in running:
            _signal(child, signal.SIGTERM)
        for child in self.wait(running, grace):
            kill(child)


def kill(child: Child) -> None:
    """SIGKILL the child (its whole session) and reap it."""
    _signal(child, signal.SIGKILL)
    child.process.wait()


def _signal(child: Child, sig: int) -> None:
    try:
        os.killpg(child.process.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass
