"""Zenoh key expressions of a run, all under igrl/<run>/ (docs/protocol.md).

    igrl/<run>/world/alive          liveliness token of the world service
    igrl/<run>/world/join           queryable: join request -> welcome or refused
    igrl/<run>/world/control        queryable: control request -> done or error
    igrl/<run>/world/metrics        the world's metrics, published about once a second
    igrl/<run>/world/events         agents attached, left, detached
    igrl/<run>/world/view           the whole grid, only while the view is switched on
    igrl/<run>/orchestrator/alive   liveliness token of the orchestrator that drives the run
    igrl/<run>/agent/<id>/tick      world -> that agent only: perception, reward, new try, stop
    igrl/<run>/agent/<id>/action    that agent -> world: action or leave
    igrl/<run>/agent/<id>/alive     liveliness token of the agent's worker
    igrl/<run>/agent/<id>/policy    queryable of the worker: policy get / set
    igrl/<run>/worker/<name>/rejoin queryable of a worker of `igrl run` whose world is gone:
                                    rejoin the run's next world as told
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "igrl"
_RUN_ID = re.compile(r"[A-Za-z0-9_-]{1,64}")


def check_run_id(run: str) -> str:
    """A run id: 1 to 64 letters, digits, '_' or '-' (it is one chunk of every key)."""
    if not isinstance(run, str) or not _RUN_ID.fullmatch(run):
        raise ValueError(f"a run id is 1 to 64 letters, digits, '_' or '-', got {run!r}")
    return run


@dataclass(frozen=True)
class Keys:
    """The key expressions of one run."""

    run: str

    def __post_init__(self) -> None:
        check_run_id(self.run)

    @property
    def root(self) -> str:
        return f"{PREFIX}/{self.run}"

    @property
    def world_alive(self) -> str:
        return f"{self.root}/world/alive"

    @property
    def join(self) -> str:
        return f"{self.root}/world/join"

    @property
    def control(self) -> str:
        return f"{self.root}/world/control"

    @property
    def metrics(self) -> str:
        return f"{self.root}/world/metrics"

    @property
    def events(self) -> str:
        return f"{self.root}/world/events"

    @property
    def view(self) -> str:
        return f"{self.root}/world/view"

    @property
    def orchestrator_alive(self) -> str:
        return f"{self.root}/orchestrator/alive"

    def tick(self, agent: int) -> str:
        return f"{self.root}/agent/{agent}/tick"

    def action(self, agent: int) -> str:
        return f"{self.root}/agent/{agent}/action"

    def alive(self, agent: int) -> str:
        return f"{self.root}/agent/{agent}/alive"

    def policy(self, agent: int) -> str:
        return f"{self.root}/agent/{agent}/policy"

    def rejoin(self, name: str) -> str:
        """Where a worker started by `igrl run` as `name` stands by when its world is gone."""
        return f"{self.root}/worker/{check_run_id(name)}/rejoin"

    @property
    def every_action(self) -> str:
        return f"{self.root}/agent/*/action"

    @property
    def every_alive(self) -> str:
        return f"{self.root}/agent/*/alive"

    def agent_of(self, key: str) -> int | None:
        """The agent id in igrl/<run>/agent/<id>/..., or None when the chunk is not an id."""
        parts = str(key).split("/")
        if len(parts) != 5 or parts[:3] != [PREFIX, self.run, "agent"]:
            return None
        chunk = parts[3]
        return int(chunk) if chunk.isdigit() and len(chunk) <= 9 else None
