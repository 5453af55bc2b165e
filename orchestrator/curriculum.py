"""Curricula as data: a TOML file of experiments, each `tries` tries of `ticks` ticks.

    version = 1

    [[experiment]]
    name = "one push each"        # optional
    ticks = 6                     # n: ticks per try
    tries = 750                   # N: tries in the experiment
    map = \"\"\"
    ......
    .YybB.
    ......
    \"\"\"

    [[experiment]]
    ticks = 100
    tries = 75
    random = { width = 8, height = 8 }   # random placement instead of a map

    [[experiment]]                       # the group grows: 8 agents, 4 cubes on 10x10
    ticks = 100
    tries = 100
    random = { width = 10, height = 10 }
    agents = 8                           # half of each colour (yellow, blue, yellow, ...)
    cubes = 4

    [[experiment]]                       # an automatic experiment (orchestrator.auto_curriculum):
    ticks = 20                           # ticks per try
    tries = 1000                         # tries in all, over the starts it chooses
    auto = { width = 8, height = 8 }     # and optionally tries_per_start, new_starts, old_starts,
                                         # walk, low, high; `agents` and `cubes` as with random

A curriculum may continue another: `continues = "paper"` (a shipped name, or a file path
relative to this one) plays that curriculum's experiments first, then this file's.

Each experiment has a roster: a map's agents and cubes, or `agents` and `cubes` (random
placement only), or else the roster of the experiment before it.  The group of agents only
grows: an experiment with more agents of a colour than the one before it adds agents of
that colour whose tables are copies of the learned ones, round robin (the j-th agent of
colour c copies the (j mod n_c)-th agent of colour c present before the growth, n_c of
them).  Cubes may change freely.  The k-th agent of a colour in a map's reading order is
the group's k-th agent of that colour by id.  Errors name the file, the line of the
experiment and the field.
"""

from __future__ import annotations

import json
import tomllib
from collections import Counter
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from world_service.maps import MapError, WorldMap, parse_map, render_map
from world_service.rules import COLOUR_NAMES, alternating_colours, fits

from .auto_curriculum import AutoSettings
from .checks import read_text

FORMAT_VERSION = 1
_EXPERIMENT_KEYS = {"name", "ticks", "tries", "map", "random", "auto", "agents", "cubes"}


class CurriculumError(ValueError):
    """A malformed curriculum; the message names where."""


@dataclass(frozen=True)
class Experiment:
    """`tries` tries of `ticks` ticks from `start` (a map), from random placement, or from the
    starts an automatic curriculum chooses (`auto`), with this roster of agent and cube colours."""

    ticks: int
    tries: int
    width: int
    height: int
    start: WorldMap | None = None
    name: str = ""
    agent_colours: tuple[int, ...] = ()
    cube_colours: tuple[int, ...] = ()
    auto: AutoSettings | None = None

    @property
    def total_ticks(self) -> int:
        return self.ticks * self.tries

    def as_dict(self) -> dict:
        """The experiment as plain data (for the metadata of a run)."""
        auto = {} if self.auto is None else {"auto": self.auto.as_dict()}
        return {**auto, "name": self.name, "ticks": self.total_ticks, "ticks_per_try": self.ticks, "tries": self.tries,
                "width": self.width,
                "height": self.height, "map": self.start is not None,
                "agents": len(self.agent_colours), "cubes": len(self.cube_colours)}


@dataclass(frozen=True)
class Curriculum:
    experiments: tuple[Experiment, ...]
    source: str = ""

    @property
    def total_ticks(self) -> int:
        return sum(e.total_ticks for e in self.experiments)

    @property
    def agent_colours(self) -> tuple[int, ...]:
        """The roster the curriculum starts with."""
        return self.experiments[0].agent_colours

    @property
    def cube_colours(self) -> tuple[int, ...]:
        return self.experiments[0].cube_colours

    def then(self, ticks_per_try: int, tries: int) -> Curriculum:
        """This curriculum followed by `tries` tries of random placement on its last grid."""
        last = self.experiments[-1]
        more = Experiment(ticks_per_try, tries, last.width, last.height, None,
                          f"{last.width}x{last.height} random placement, learning goes on",
                          last.agent_colours, last.cube_colours)
        return Curriculum(self.experiments + (more,), self.source)


def random_placement(width: int, height: int, agents: int, cubes: int, ticks: int, tries: int) -> Curriculum:
    """One experiment from random placement; agents and cubes alternate yellow, blue."""
    experiment = Experiment(ticks, tries, width, height, None, f"{width}x{height} random placement",
                            alternating_colours(agents), alternating_colours(cubes))
    return Curriculum((experiment,), f"random placement {width}x{height}")


def builtin(name: str) -> Path:
    """Path of a curriculum shipped with igrl (`paper` is the reconstructed Table 1)."""
    return Path(str(resources.files("orchestrator") / "curricula" / f"{name}.toml"))


def load_curriculum(path: str | Path, agents: int | None = None, cubes: int | None = None) -> Curriculum:
    """Read a curriculum file, or a builtin by name; a first experiment of random placement
    without a roster takes it from `agents` and `cubes` (alternating colours)."""
    path = Path(path)
    if not path.exists() and not path.suffix and builtin(str(path)).exists():
        path = builtin(str(path))
    text = read_text(path, "curriculum file", CurriculumError, " (TOML)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CurriculumError(f"{path}: not valid TOML: {error}") from None
    base = None
    if "continues" in data:
        name = data.pop("continues")
        if not isinstance(name, str):
            raise CurriculumError(f"{path}: 'continues' must name a curriculum, got {name!r}")
        nearby = path.parent / name
        base = load_curriculum(nearby if nearby.suffix and nearby.exists() else name, agents, cubes)
    return parse_curriculum(data, str(path), agents, cubes, _experiment_lines(text), base)


def _experiment_lines(text: str) -> list[int]:
    """The line number of each [[experiment]] header, in order."""
    return [n for n, line in enumerate(text.splitlines(), start=1) if line.strip().startswith("[[experiment]]")]


def parse_curriculum(data: dict, source: str, agents: int | None = None, cubes: int | None = None,
                     lines: list[int] | None = None, base: Curriculum | None = None) -> Curriculum:
    if data.get("version", FORMAT_VERSION) != FORMAT_VERSION:
        raise CurriculumError(f"{source}: version {data.get('version')!r}; this igrl reads version {FORMAT_VERSION}")
    unknown = set(data) - {"version", "experiment"}
    if unknown:
        raise CurriculumError(f"{source}: unknown top-level key(s) {', '.join(sorted(unknown))}")
    raw = data.get("experiment")
    if not isinstance(raw, list) or not raw:
        raise CurriculumError(f"{source}: no [[experiment]] tables")
    lines = lines if lines is not None and len(lines) == len(raw) else None
    roster: tuple[tuple[int, ...], tuple[int, ...]] | None = None
    if agents is not None and cubes is not None:
        roster = alternating_colours(agents), alternating_colours(cubes)
    experiments = list(base.experiments) if base is not None else []
    for i, entry in enumerate(raw):
        where = f"{source}:{lines[i]}: experiment {i + 1}" if lines else f"{source}: experiment {i + 1}"
        experiment = _experiment(entry, where, _roster_of(experiments[-1]) if experiments else roster)
        if experiments:
            _check_growth(experiments[-1], experiment, where)
        experiments.append(experiment)
    return Curriculum(tuple(experiments), source)


def _roster_of(e: Experiment) -> tuple[tuple[int, ...], tuple[int, ...]]:
    return e.agent_colours, e.cube_colours


def _check_growth(before: Experiment, after: Experiment, where: str) -> None:
    had, has = Counter(before.agent_colours), Counter(after.agent_colours)
    for colour in sorted(set(had) | set(has)):
        if has[colour] < had[colour]:
            what = "its map's agents differ by colour from" if after.start is not None else "it has fewer agents than"
            raise CurriculumError(
                f"{where}: {what} the experiment before it: {has[colour]} {COLOUR_NAMES[colour]} where there "
                f"were {had[colour]}; a curriculum's group of agents only grows")
        if has[colour] > had[colour] and had[colour] == 0:
            raise CurriculumError(
                f"{where}: {has[colour]} {COLOUR_NAMES[colour]} agents where the experiment before it has none "
                "to copy them from")


def _positive_int(entry: dict, field: str, where: str) -> int:
    value = entry.get(field)
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise CurriculumError(f"{where}: '{field}' must be a positive integer, got {value!r}")
    return value


def _count(entry: dict, field: str, where: str, least: int) -> int:
    value = entry[field]
    if not isinstance(value, int) or isinstance(value, bool) or value < least:
        raise CurriculumError(f"{where}: '{field}' must be an integer >= {least}, got {value!r}")
    return value


def _experiment(entry, where: str, roster) -> Experiment:
    if not isinstance(entry, dict):
        raise CurriculumError(f"{where}: not a table")
    unknown = set(entry) - _EXPERIMENT_KEYS
    if unknown:
        raise CurriculumError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}; "
                              f"known: {', '.join(sorted(_EXPERIMENT_KEYS))}")
    ticks, tries = _positive_int(entry, "ticks", where), _positive_int(entry, "tries", where)
    name = entry.get("name", "")
    if not isinstance(name, str):
        raise CurriculumError(f"{where}: 'name' must be a string, got {name!r}")
    if sum(kind in entry for kind in ("map", "random", "auto")) != 1:
        raise CurriculumError(f"{where}: give exactly one of 'map', 'random' and 'auto'")
    if "map" in entry:
        if "agents" in entry or "cubes" in entry:
            raise CurriculumError(f"{where}: 'agents' and 'cubes' go with 'random'; a map brings its own")
        if not isinstance(entry["map"], str):
            raise CurriculumError(f"{where}: 'map' must be a string of map lines")
        try:
            start = parse_map(entry["map"], f"{where} map")
        except MapError as error:
            raise CurriculumError(str(error)) from None
        if not start.agents:
            raise CurriculumError(f"{where}: its map has no agent; a curriculum needs agents to train")
        return Experiment(ticks, tries, start.width, start.height, start, name,
                          tuple(p.colour for p in start.agents), tuple(p.colour for p in start.cubes))
    auto = None
    if "auto" in entry:
        try:
            auto = AutoSettings.parse(entry["auto"], where)
        except ValueError as error:
            raise CurriculumError(str(error)) from None
        width, height = auto.width, auto.height
    else:
        size = entry["random"]
        if not isinstance(size, dict) or set(size) != {"width", "height"}:
            raise CurriculumError(f"{where}: 'random' must be {{ width = W, height = H }}")
        width, height = _positive_int(size, "width", where), _positive_int(size, "height", where)
    if width < 3 or height < 3:
        raise CurriculumError(f"{where}: random placement on {width}x{height}; the grid must be at least 3x3")
    agent_colours, cube_colours = roster if roster is not None else (None, None)
    if "agents" in entry:
        agent_colours = alternating_colours(_count(entry, "agents", where, 1))
    if "cubes" in entry:
        cube_colours = alternating_colours(_count(entry, "cubes", where, 0))
    if agent_colours is None or cube_colours is None:
        raise CurriculumError(f"{where}: random placement with no map before it, so the number of agents and "
                              "cubes must be given ('agents' and 'cubes', or --agents and --cubes)")
    if not fits(width, height, len(agent_colours), len(cube_colours)):
        raise CurriculumError(
            f"{where}: {len(agent_colours)} agents and {len(cube_colours)} cubes do not fit {width}x{height}")
    if auto is not None and not (agent_colours.count(0) and agent_colours.count(1) and cube_colours.count(0)
                                 and cube_colours.count(1)):
        raise CurriculumError(f"{where}: an automatic experiment starts next to a fusion, so it needs an agent and "
                              "a cube of each colour")
    return Experiment(ticks, tries, width, height, None, name, agent_colours, cube_colours, auto)


def to_toml(curriculum: Curriculum) -> str:
    """The curriculum as a file `load_curriculum` reads back (every experiment written out)."""
    lines = [f"# {curriculum.source}" if curriculum.source else "# a curriculum", f"version = {FORMAT_VERSION}", ""]
    before = None
    for e in curriculum.experiments:
        lines += ["[[experiment]]"]
        if e.name:
            lines.append(f"name = {json.dumps(e.name)}")
        lines += [f"ticks = {e.ticks}", f"tries = {e.tries}"]
        if e.start is not None:
            lines += ['map = """', render_map(e.start).rstrip("\n"), '"""']
        else:
            if e.auto is not None:
                lines.append("auto = { " + ", ".join(f"{k} = {v}" for k, v in e.auto.as_dict().items()) + " }")
            else:
                lines.append(f"random = {{ width = {e.width}, height = {e.height} }}")
            if before is None or before.agent_colours != e.agent_colours:
                lines.append(f"agents = {len(e.agent_colours)}")
            if before is None or before.cube_colours != e.cube_colours:
                lines.append(f"cubes = {len(e.cube_colours)}")
        lines.append("")
        before = e
    return "\n".join(lines)


def chosen(curriculum: Curriculum, records: dict[int, list[dict]]) -> Curriculum:
    """The curriculum an automatic one played: each automatic experiment (by index in `records`,
    the starts it chose) written out as one map experiment per start, with the tries it played
    there; it trains the same tables as the run that chose them."""
    experiments: list[Experiment] = []
    for index, e in enumerate(curriculum.experiments):
        if e.auto is None:
            experiments.append(e)
            continue
        for entry in records.get(index, []):
            start = parse_map(entry["map"])
            name = f"{e.name or 'auto'}: round {entry['round']}, {entry['origin']}, depth {entry['depth']}"
            experiments.append(Experiment(e.ticks, len(entry["tries"]), e.width, e.height, start, name,
                                          tuple(p.colour for p in start.agents), tuple(p.colour for p in start.cubes)))
    return Curriculum(tuple(experiments), f"the starts chosen by {curriculum.source}")
