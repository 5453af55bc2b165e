"""Watching a runtime while the curriculum loop grows the group: every table a new agent
starts from, and every present agent's table at that moment, read from the runtime itself
(in-process or over zenoh).  The expected tables are computed here from the documented rules
(docs/curriculum.md "Growing the group"; `--start`, docs/cli.md and docs/results.md: copies by
colour, the j-th agent of colour c taking the (j mod n_c)-th learned agent of colour c), never
from the lineage the run writes, so a clone of the wrong agent, or a zero table under a
`cloned_from` lineage, shows."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agent_worker.params import PolicyTables
from orchestrator.curriculum import Curriculum, Experiment
from orchestrator.training import TrainResult
from world_service.maps import parse_map
from world_service.rules import alternating_colours

TWO_PAIRS = "......\n.YybB.\n......\n.YybB.\n......\n"
"""Two pairs one push each from a fusion: every agent learns fast, so tables differ by agent."""
THREE_PAIRS_AND_ONE = "........\n.YybB...\n........\n.YybB...\n........\n.YybB.Y.\n........\n"
"""Seven agents (yellow, blue, ... in reading order), again learning fast."""
GROWING_TOML = ("[[experiment]]\nticks=10\ntries=2\nrandom={width=6,height=6}\nagents=4\ncubes=2\n"
                "[[experiment]]\nname='seven'\nticks=10\ntries=1\nrandom={width=7,height=7}\nagents=7\ncubes=2\n")
"""A curriculum file that grows 4 -> 7 at tick 20."""


def growing(tenth: bool = True) -> Curriculum:
    """4 agents learn on a map, the group grows to 7 (another map, more learning), then to 10
    (random placement, a few ticks).  Each growth copies learned agents of both colours."""
    experiments = [
        Experiment(6, 60, 6, 5, parse_map(TWO_PAIRS), "two pairs", alternating_colours(4), alternating_colours(4)),
        Experiment(6, 60, 8, 7, parse_map(THREE_PAIRS_AND_ONE), "seven", alternating_colours(7),
                   alternating_colours(6)),
    ]
    if tenth:
        experiments.append(Experiment(10, 1, 7, 7, None, "ten", alternating_colours(10), alternating_colours(4)))
    return Curriculum(tuple(experiments))


def distinct_start(colours, replicas: int, seed: int = 5, source: str = "distinct.npz") -> PolicyTables:
    """A params file's tables: a different random table for every agent and replica."""
    rng = np.random.default_rng(seed)
    return PolicyTables(rng.normal(size=(replicas, len(colours), 256, 4)), list(colours), {}, source)


@dataclass
class Added:
    agent: int
    colour: int
    lineage: dict
    tick: int
    before: dict[int, tuple[int, np.ndarray]]
    """Every agent present just before, id -> (colour, tables (batch, 256, 4))."""
    table: np.ndarray
    """The new agent's tables just after it joined, read back from the runtime."""


@dataclass
class Watched:
    """A runtime that records, at every `add_agent`, what `Added` holds; otherwise the runtime.
    Reading tables between tries changes nothing (`orchestrator.runtime`: `params` only lets
    an agent observe its last reward, once)."""

    inner: object
    added: list[Added] = field(default_factory=list)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)

    def add_agent(self, colour: int, learner, params: np.ndarray | None = None, lineage: dict | None = None) -> int:
        present = self.inner.agents
        before = {a: (c, self.inner.params(a)) for a, c in sorted(present.items())}
        agent = self.inner.add_agent(colour, learner, params, lineage)
        self.added.append(Added(agent, colour, dict(lineage or {}), self.inner.tick, before, self.inner.params(agent)))
        return agent


def assert_grown_by_the_rule(watched: Watched, result: TrainResult, growths: int) -> None:
    """docs/curriculum.md, "Growing the group": at a growth, the j-th agent of colour c copies
    the (j mod n_c)-th agent of colour c present before it (n_c of them), at that tick, in
    every world; the lineage says so."""
    clones = watched.added[result.experiments[0]["agents"]:]
    ticks = sorted({a.tick for a in clones})
    assert len(ticks) == growths, ticks
    starts = {e["first_tick"] for e in result.experiments}
    for tick in ticks:
        assert tick in starts, (tick, starts)  # a growth happens where an experiment begins
        batch = [a for a in clones if a.tick == tick]
        first = batch[0].before  # the group before this growth
        for new in batch:
            sources = [a for a, (c, _) in first.items() if c == new.colour]
            j = sum(1 for c, _ in new.before.values() if c == new.colour)
            expected = sources[j % len(sources)]
            at_cloning = new.before[expected][1]
            # the check can tell: the other candidates of that colour hold other tables, in every world
            for other in sources:
                if other != expected:
                    assert all(not np.array_equal(at_cloning[b], first[other][1][b]) for b in range(len(at_cloning)))
            assert np.abs(at_cloning).sum() > 0
            assert np.array_equal(new.table, at_cloning), f"agent {new.agent} is not a copy of agent {expected}"
            assert new.lineage == {"cloned_from": expected, "at_tick": tick,
                                   "experiment": next(e["name"] for e in result.experiments
                                                      if e["first_tick"] == tick)}
    final = {a["id"]: a["lineage"] for a in result.tables.meta["agents"]}
    assert all(final[a.agent] == a.lineage for a in watched.added)


def assert_started_from(watched: Watched, result: TrainResult, start: PolicyTables) -> None:
    """`--start PARAMS` (RunConfig.start): the first agents' tables are copies by colour of
    the file's, at the first tick, and their lineage names the file."""
    first = watched.added[:result.experiments[0]["agents"]]
    colours = [a.colour for a in first]
    expected = expected_from_start(start, colours, len(first[0].table))
    for i, added in enumerate(first):
        assert added.tick == 0 and added.lineage == {"started_from": start.source}
        assert np.array_equal(added.table, expected[:, i]), f"agent {added.agent} did not start from its colour's"


def learned_since_start(watched: Watched, agent: int) -> bool:
    """Whether `agent`'s table at the last growth differs, in every world, from the table it
    started with: the copy is taken at that tick, not from a file or the start."""
    started = next(a.table for a in watched.added if a.agent == agent)
    last = [a for a in watched.added if agent in a.before][-1].before[agent][1]
    return all(not np.array_equal(started[b], last[b]) for b in range(len(started)))


def expected_from_start(start: PolicyTables, colours, batch: int) -> np.ndarray:
    """(batch, agents, 256, 4): agent i of colour c takes the (j mod n_c)-th agent of colour c
    of the file, j its rank among the roster's agents of colour c; world b takes replica
    b mod R (docs/cli.md, `evaluate`; PolicyTables.for_roster)."""
    out = np.empty((batch, len(colours), *start.theta.shape[2:]))
    file_colours = [int(c) for c in start.colours]
    for i, colour in enumerate(colours):
        j = list(colours[:i]).count(colour)
        same = [k for k, c in enumerate(file_colours) if c == colour]
        for b in range(batch):
            out[b, i] = start.theta[b % start.theta.shape[0], same[j % len(same)]]
    return out


def expected_grown(initial: np.ndarray, colours: list[int], grown: list[int]) -> np.ndarray:
    """(batch, len(grown), 256, 4): the tables `initial` (batch, len(colours), ...) of the roster
    `colours`, and after one growth to `grown` (which begins with `colours`) each new agent a
    copy of its source by the rule of docs/curriculum.md (for learners that do not learn)."""
    assert list(grown[:len(colours)]) == list(colours)
    out = np.empty((initial.shape[0], len(grown), *initial.shape[2:]))
    out[:, :len(colours)] = initial
    for i in range(len(colours), len(grown)):
        sources = [k for k, c in enumerate(colours) if c == grown[i]]
        j = list(grown[:i]).count(grown[i])
        out[:, i] = initial[:, sources[j % len(sources)]]
    return out
