"""A run that survives the death of its processes: when the world or a worker dies, the run
rewinds to its last checkpoint on a new runtime, every agent reloaded (Erlang/OTP's
one-for-all restart, from a known state); `start(previous)` builds it, taking over what of
the previous one still runs (its workers stand by to rejoin: orchestrator.zenoh_runtime).

    result = supervise(config, start_runtime, max_restarts=3, on_restart=tell)

The counter-based draws make the rewind exact: the checkpoint holds every agent's tables and
where the curriculum stands, a resumed run follows exactly the trajectory of the
uninterrupted one (`orchestrator.training`), so a run that lost processes ends with the
parameters it would have had.  Before the first checkpoint the run starts over.  Past
`max_restarts` deaths, `Unrecoverable` says what died, how often, and the last checkpoint.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from agent_worker.params import PolicyTables

from .runtime import Runtime
from .training import RunConfig, TrainResult, run_curriculum
from .zenoh_runtime import ProcessDied

DEFAULT_MAX_RESTARTS = 3


class Unrecoverable(Exception):
    """More deaths than restarts allowed; `last` is the last checkpoint taken (None: none yet)."""

    def __init__(self, death: ProcessDied, deaths: Counter, last: PolicyTables | None) -> None:
        counts = ", ".join(f"{name} {n} time{'s' * (n > 1)}" for name, n in deaths.items())
        super().__init__(f"{death.child.name} {death.how} ({counts} in all)")
        self.death, self.deaths, self.last = death, deaths, last


def supervise(config: RunConfig, start: Callable[[Runtime | None], Runtime], resume: PolicyTables | None = None,
              max_restarts: int = DEFAULT_MAX_RESTARTS,
              on_restart: Callable[[ProcessDied, PolicyTables | None], None] | None = None,
              **options) -> TrainResult:
    """`run_curriculum` on runtimes made by `start` (given the one a process of which died, or
    None), rewinding to the last checkpoint whenever a process of the run dies, at most
    `max_restarts` times."""
    last = [resume]
    deaths: Counter = Counter()
    chained = options.pop("on_checkpoint", None)

    def keep(tables: PolicyTables) -> None:
        last[0] = tables
        if chained is not None:
            chained(tables)

    runtime: Runtime | None = start(None)
    try:
        while True:
            try:
                return run_curriculum(config, runtime, resume=last[0], on_checkpoint=keep, **options)
            except ProcessDied as death:
                deaths[death.child.name] += 1
                if sum(deaths.values()) > max_restarts:
                    raise Unrecoverable(death, deaths, last[0]) from None
                if on_restart is not None:
                    on_restart(death, last[0])
            previous, runtime = runtime, None
            runtime = start(previous)  # it ends `previous`, whatever becomes of the new one
    finally:
        if runtime is not None:
            runtime.close()
