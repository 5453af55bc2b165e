"""The automatic curriculum: reverse curriculum generation (Florensa et al. 2017) over the cube
world, as a kind of experiment of a curriculum file (`auto = {...}`, docs/curriculum.md).

It starts next to success, a yellow and a blue cube side by side with a yellow and a blue agent
behind them, each one push from a fusion, and moves the starts back by random legal moves: a
start's successors are the situations `walk` ticks of uniformly random actions of the engine
away from it.  Each start is played `tries_per_start` tries; its success is the share of the
batch's worlds that made a fusion in a try, over those tries.  A round plays `new_starts`
successors of the last round's starts of intermediate success (neither below `low` nor above
`high`; failing those, its too easy ones, failing those too, the round's own sources again) and
`old_starts` replays of starts measured at or above `low` before, against forgetting.

Every choice is a counter-based draw of the teacher's seed (derived from the run seed) or a
function of the success measured, so the same run seed and the same fusions give the same
starts in every runtime, and the record of what was played (`Teacher.record`) rebuilds the
teacher (a resume) and, written out as map experiments, replays the run (`chosen`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from protocol.draws import Stream, key, uniform
from world_service.engine import CubeWorld
from world_service.maps import Placement, WorldMap, parse_map, render_map
from world_service.rules import BLUE, YELLOW, Rules


@dataclass(frozen=True)
class AutoSettings:
    """An automatic experiment's settings: its grid and how it moves its starts back."""

    width: int
    height: int
    tries_per_start: int = 4
    new_starts: int = 4
    """Successors played per round."""
    old_starts: int = 2
    """Starts of earlier rounds played again per round."""
    walk: int = 2
    """Ticks of random actions from a start to each of its successors (how far one step back goes)."""
    low: float = 0.1
    high: float = 0.9

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def parse(cls, table: dict, where: str) -> AutoSettings:
        """The `auto = {...}` table of an experiment; errors name `where` and the key."""
        if not isinstance(table, dict):
            raise ValueError(f"{where}: 'auto' must be a table {{ width = W, height = H, ... }}")
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)} in 'auto'; known: {', '.join(known)}")
        for name in ("width", "height"):
            if name not in table:
                raise ValueError(f"{where}: 'auto' needs '{name}'")
        for name, value in table.items():
            if known[name].type == "float":
                if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= 1:
                    raise ValueError(f"{where}: auto '{name}' must be a number in [0, 1], got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, int) or value < (0 if name == "old_starts" else 1):
                raise ValueError(f"{where}: auto '{name}' must be a positive integer, got {value!r}")
        settings = cls(**table)
        if settings.low > settings.high:
            raise ValueError(f"{where}: auto 'low' {settings.low} is above 'high' {settings.high}")
        if settings.width < 4 or settings.height < 3:
            raise ValueError(f"{where}: auto grid {settings.width}x{settings.height}; a start next to a fusion "
                             "needs at least 4x3")
        return settings


@dataclass(frozen=True)
class Start:
    map: WorldMap
    depth: int
    """Ticks of random actions between a fusion's push and this start."""
    origin: str
    """'seed', 'walk' (a successor) or 'replay'."""


class Teacher:
    """The starts of one automatic experiment, chosen as the learners succeed."""

    def __init__(self, settings: AutoSettings, agent_colours, cube_colours, seed: int, rules: Rules = Rules()):
        self.settings, self.rules, self.seed = settings, rules, np.uint64(seed)
        self.agent_colours, self.cube_colours = tuple(agent_colours), tuple(cube_colours)
        self.record: list[dict] = []
        """Per start played: tick, map, depth, origin, round, the success of each try, their mean."""
        self._round = 0
        self._queue: list[Start] = []
        self._played: list[tuple[Start, float]] = []  # this round's
        self._sources: list[Start] = []
        self._kept: list[Start] = []  # measured at or above `low`, for replays
        self._current: Start | None = None

    def start(self, tick: int) -> WorldMap:
        """The start of the next try (played from `tick`)."""
        if self._current is None:
            if not self._queue:
                self._next_round()
            self._current = self._queue.pop(0)
            self.record.append({"tick": tick, "map": render_map(self._current.map), "depth": self._current.depth,
                                "origin": self._current.origin, "round": self._round, "tries": []})
        return self._current.map

    def measured(self, fusions: np.ndarray) -> None:
        """The fusions (worlds, ticks) of the try just played from `start`."""
        self._measured(float(np.mean(fusions.sum(axis=1) > 0)))

    def _measured(self, success: float) -> None:
        entry = self.record[-1]
        entry["tries"].append(success)
        entry["success"] = float(np.mean(entry["tries"]))
        if len(entry["tries"]) == self.settings.tries_per_start:
            self._played.append((self._current, entry["success"]))
            self._current = None

    @classmethod
    def replayed(cls, settings: AutoSettings, agent_colours, cube_colours, seed: int, rules: Rules,
                 record: list[dict]) -> Teacher:
        """The teacher after playing `record` (a checkpoint's), ready for the next try."""
        teacher = cls(settings, agent_colours, cube_colours, seed, rules)
        for entry in record:
            if render_map(teacher.start(entry["tick"])) != entry["map"]:
                raise ValueError("the automatic curriculum's record does not follow from its seed and settings")
            for success in entry["tries"]:
                teacher._measured(success)
        return teacher

    # ------------------------------------------------------------ choosing

    def _next_round(self) -> None:
        s = self.settings
        if self._played:
            self._round += 1
            good = [st for st, v in self._played if s.low <= v <= s.high]
            easy = [st for st, v in self._played if v > s.high]
            self._kept += [st for st, v in self._played if v >= s.low and st.origin != "replay"]
            self._sources = good or easy or self._sources
            self._played = []
        if not self._sources:
            self._sources = [self._seed_start(j) for j in range(s.new_starts)]
            self._queue = list(self._sources)
            return
        picks = self._draw(1, s.new_starts)
        self._queue = [self._walk(self._sources[int(u * len(self._sources))], j) for j, u in enumerate(picks)]
        if self._kept:
            replays = [self._kept[int(u * len(self._kept))] for u in self._draw(2, s.old_starts)]
            self._queue += [Start(st.map, st.depth, "replay") for st in replays]

    def _draw(self, what: int, n: int, *more: int) -> np.ndarray:
        """n uniforms in [0, 1) for this round's purpose `what`."""
        return uniform(key(self.seed, Stream.DERIVED, self._round, what, *more, np.arange(n, dtype=np.uint64)))

    def _seed_start(self, slot: int) -> Start:
        """A yellow and a blue cube side by side, each with its agent behind it (one push each from
        a fusion), along a row or a column at a drawn place; the other objects on drawn free cells."""
        w, h = self.settings.width, self.settings.height
        u = self._draw(3, 8 + len(self.agent_colours) + len(self.cube_colours), slot)  # u[:8] the pair's (4 used)
        across = u[0] < 0.5 or h < 4
        along, side = (w, h) if across else (h, w)
        a = 1 + int(u[1] * (along - 3))  # the first cube, on an inner cell with room behind both
        b = 1 + int(u[2] * (side - 2))
        cells = [(a - 1, b), (a + 2, b), (a, b), (a + 1, b)]  # yellow agent, blue agent, yellow cube, blue cube
        if u[3] < 0.5:  # blue on the low side
            cells = [cells[1], cells[0], cells[3], cells[2]]
        if not across:
            cells = [(y, x) for x, y in cells]
        taken = set(cells)
        agents, cubes = [Placement(*cells[0], YELLOW), Placement(*cells[1], BLUE)], \
            [Placement(*cells[2], YELLOW), Placement(*cells[3], BLUE)]
        draws = iter(u[8:])
        for colours, placed, inner in ((self.agent_colours, agents, False), (self.cube_colours, cubes, True)):
            wanted = list(colours)
            for p in placed:
                wanted.remove(p.colour)
            for colour in wanted:
                free = [(x, y) for y in range(h) for x in range(w) if (x, y) not in taken
                        and (not inner or 0 < x < w - 1 and 0 < y < h - 1)]
                cell = free[int(next(draws) * len(free))]
                taken.add(cell)
                placed.append(Placement(*cell, colour))
        return Start(_in_reading_order(WorldMap(w, h, tuple(agents), tuple(cubes))), 0, "seed")

    def _walk(self, source: Start, slot: int, attempts: int = 8) -> Start:
        """A successor: `walk` ticks of random actions of the engine from `source`; a walk that
        makes a fusion (its cubes would come back anywhere) is drawn again, at most `attempts` times."""
        for attempt in range(attempts):
            walk_seed = key(self.seed, Stream.DERIVED, self._round, 4, slot, attempt)
            world = CubeWorld.from_map(source.map, walk_seed, self.rules)
            fused = False
            for t in range(self.settings.walk):
                actions = (uniform(key(walk_seed[0], Stream.ACTION, np.arange(world.n_agents), t)) * 4).astype(np.int64)
                fused |= bool(world.step(actions[None, :]).fusions[0])
            if not fused:
                return Start(_in_reading_order(world.snapshot(0)), source.depth + self.settings.walk, "walk")
        return Start(source.map, source.depth, "walk")


def _in_reading_order(world_map: WorldMap) -> WorldMap:
    """The map as a curriculum file reads it back (objects in reading order, which is what gives
    them their ids), so a start played here and its text in a file play alike."""
    return parse_map(render_map(world_map))
