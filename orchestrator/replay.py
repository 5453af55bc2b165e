"""`igrl replay RUN_DIR`: a run over processes played again in-process, bit for bit, from its
folder: the run's configuration (`run.json`, written by `igrl run`) and the roster changes of
its journal that the orchestrator did not make itself: agents attached by hand, each with the
learner and the tables it joined with (asked of its worker when it attached, saved under
`attached/`), their leaving, and agent ids given up by workers that never got ready.

An orchestrated world attaches such agents only where a replay can place them (docs/runtime.md):
at the start of a try, or when they are ahead of a worker the orchestrator is starting.  So the
replay runtime puts each in at the same point: before the try that starts at its tick, or
before the orchestrator's agent that took the next id.  An agent that leaves is out from the
tick boundary the world freed its cell at (the journal's tick), and, from the tick after the
last one whose action the world took (the journal's `acted`), it stands without acting, as
the world left it while it went.  Everything else is the curriculum loop of
`orchestrator.training`, the same for the run and its replay.
"""

from __future__ import annotations

import json
import tomllib
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from agent_worker import params as params_file
from agent_worker.registry import LearnerSpec
from world_service.maps import WorldMap
from world_service.rules import Rules

from .curriculum import parse_curriculum, to_toml
from .inprocess import InProcessRuntime
from .journal import Journal
from .training import RunConfig

RUN_FILE = "run.json"


class ReplayError(ValueError):
    """A run folder that cannot be replayed; the message says what is missing and where."""


def write_run_file(run_dir: Path, config: RunConfig, start: str | None, out: Path) -> None:
    """What `igrl replay` needs to play the run again (its start tables by path)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    data = {"curriculum": to_toml(config.curriculum), "seed": config.seed, "batch": config.batch,
            "first_world": config.first_world, "learner": config.learner.as_dict(), "rules": config.rules.as_dict(),
            "window": config.window, "start": None if start is None else str(Path(start).resolve()),
            "out": str(out.resolve())}
    (run_dir / RUN_FILE).write_text(json.dumps(data, indent=2) + "\n")


def read_run_file(run_dir: Path) -> tuple[RunConfig, Path]:
    """The run's configuration (no checkpoints) and where it wrote its parameters."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        raise ReplayError(f"{run_dir}: no {RUN_FILE}; only a folder that `igrl run` wrote can be replayed")
    try:
        data = json.loads(path.read_text())
        curriculum = parse_curriculum(tomllib.loads(data["curriculum"]), f"{path}: curriculum")
        start = None if data["start"] is None else params_file.load(data["start"])
        config = RunConfig(curriculum, int(data["seed"]), int(data["batch"]), int(data["first_world"]),
                           LearnerSpec.from_dict(data["learner"]), Rules.from_dict(data["rules"]),
                           int(data["window"]), start)
    except (KeyError, TypeError, json.JSONDecodeError, tomllib.TOMLDecodeError) as error:
        raise ReplayError(f"{path}: not a run file igrl wrote ({type(error).__name__}: {error})") from None
    return config, Path(data["out"])


@dataclass(frozen=True)
class Change:
    """An agent the world took in by itself: attached by hand (with what it joined with, and,
    if it went, when), or an id given up (`tables` None)."""

    agent: int
    colour: int
    tick: int
    learner: LearnerSpec | None = None
    tables: np.ndarray | None = None
    left_at: int | None = None
    """The tick boundary at which its cell was freed (it left or was detached); None: it stayed."""
    acted: int | None = None
    """Then, the last tick whose action the world took from it (None: none)."""

    def silent_at(self, tick: int) -> bool:
        """Whether at `tick` it is in the world without acting (it is going)."""
        return self.left_at is not None and (self.acted is None or self.acted < tick) and tick < self.left_at


def hand_changes(run_dir: Path) -> list[Change]:
    """The changes of the final trajectory, in the order the world made them: those lost to a
    process's death left out, made at or after the tick the run rewound to (its checkpoint is
    taken at a try's end, before the next try's start takes anyone in), and so the leaving of
    an agent the checkpoint still held (a leave as that try ended, from a tick the agent did
    not act in, came before it)."""
    changes: list[Change] = []
    for entry in Journal(run_dir / "journal.jsonl").read():
        kind = entry["event"]
        if kind == "died":
            rewound = entry["rewound_to"]
            changes = [_before(c, rewound) for c in changes if c.tick < rewound]
        elif kind == "expired":
            changes.append(Change(entry["agent"], entry["colour"], entry["tick"]))
        elif kind == "attached" and entry.get("by") == "hand" and not any(c.agent == entry["agent"] for c in changes):
            if entry.get("tables") is None:
                raise ReplayError(f"{run_dir}: agent {entry['agent']}, attached by hand at tick {entry['tick']}, left "
                                  "before the orchestrator could ask for its tables: this run cannot be replayed")
            tables = params_file.load(run_dir / entry["tables"]).theta[:, 0]
            changes.append(Change(entry["agent"], entry["colour"], entry["tick"],
                                  LearnerSpec.from_dict(entry["learner"]), tables))
        elif kind in ("left", "detached") and entry.get("by") == "hand":
            changes = [_gone(c, entry, run_dir) if c.agent == entry["agent"] else c for c in changes]
    return changes


def _gone(change: Change, entry: dict, run_dir: Path) -> Change:
    if "acted" not in entry:
        raise ReplayError(f"{run_dir}: agent {change.agent}, attached by hand, {entry['event']} at tick "
                          f"{entry['tick']}, and the journal does not say its last tick acted (a journal of an "
                          "older igrl): this run cannot be replayed")
    return replace(change, left_at=entry["tick"], acted=entry["acted"])


def _before(change: Change, rewound: int) -> Change:
    """The change as the run rewound to tick `rewound` has it: a leave the checkpoint did not see is lost."""
    if change.left_at is None or change.left_at < rewound:
        return change
    if change.left_at == rewound and (change.acted is None or change.acted < rewound - 1):
        return change  # out at the end of the try, before its checkpoint
    return replace(change, left_at=None, acted=None)


class ReplayRuntime(InProcessRuntime):
    """The in-process runtime, taking in the journal's changes where the orchestrated world did."""

    def __init__(self, seeds, rules: Rules, changes: list[Change]) -> None:
        super().__init__(seeds, rules)
        self._changes = deque(changes)
        self._going: list[Change] = []  # agents taken in that will leave

    def _let_go(self) -> None:
        """Agents taken in whose cells the world freed at this tick boundary go."""
        if not self._going:
            return
        tick = self._core().tick
        for change in [c for c in self._going if c.left_at <= tick]:
            self._going.remove(change)
            super().remove_agent(change.agent)

    def _take_in(self) -> None:
        """The changes due now: agents out at this tick boundary, then those made at this tick
        whose ids come next (ahead of an agent the orchestrator adds, or at the start of a try)."""
        self._let_go()
        core = self._core()
        while self._changes and self._changes[0].agent == core.world.n_agents and self._changes[0].tick == core.tick:
            change = self._changes.popleft()
            if change.tables is None:  # an id given up
                self.skip_agent(change.colour)
            else:
                super().add_agent(change.colour, change.learner, change.tables, {"attached_by": "hand"})
                if change.left_at is not None:
                    self._going.append(change)

    @property
    def agents(self) -> dict[int, int]:
        self._let_go()  # out as the try ended, before anything else was asked
        return super().agents

    def add_agent(self, colour: int, learner: LearnerSpec, params: np.ndarray | None = None,
                  lineage: dict | None = None) -> int:
        self._take_in()
        return super().add_agent(colour, learner, params, lineage)

    def run_try(self, ticks: int, start: WorldMap | None, place: bool = True) -> np.ndarray:
        self._take_in()
        return super().run_try(ticks, start, place)

    def tick_once(self, timings: dict[str, float] | None = None) -> np.ndarray:
        if not self._going:
            return super().tick_once(timings)
        self._let_go()
        tick = self._core().tick
        everyone = self.steps
        self.steps = {a: step for a, step in everyone.items()
                      if not any(c.agent == a and c.silent_at(tick) for c in self._going)}
        try:
            return super().tick_once(timings)
        finally:
            self.steps = everyone

    def begin_try(self, start: WorldMap | None) -> None:
        """As the world service places a try: a map places the agents it has, the others go to
        random cells (an agent attached by hand is one more than the map's)."""
        self._core().begin_try(start, agents_may_differ=True)

    def left_over(self) -> list[Change]:
        """Changes the replay never reached (a journal that does not fit its run)."""
        return list(self._changes)
