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

Every experiment has the same agents and cubes of each colour: the roster is fixed by
the first experiment, and the k-th agent of a colour in a map's reading order is the
roster's k-th agent of that colour.  Errors name the file, the experiment and the field.
"""

from __future__ import annotations

import tomllib
from collections import Counter
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from world_service.maps import MapError, WorldMap, parse_map
from world_service.rules import alternating_colours, fits

FORMAT_VERSION = 1


class CurriculumError(ValueError):
    """A malformed curriculum; the message names where."""


@dataclass(frozen=True)
class Experiment:
    """`tries` tries of `ticks` ticks from `start` (a map) or from random placement."""

    ticks: int
    tries: int
    width: int
    height: int
    start: WorldMap | None = None
    name: str = ""

    @property
    def total_ticks(self) -> int:
        return self.ticks * self.tries


@dataclass(frozen=True)
class Curriculum:
    experiments: tuple[Experiment, ...]
    agent_colours: tuple[int, ...]
    cube_colours: tuple[int, ...]

    @property
    def total_ticks(self) -> int:
        return sum(e.total_ticks for e in self.experiments)


def random_placement(width: int, height: int, agents: int, cubes: int, ticks: int, tries: int) -> Curriculum:
    """One experiment from random placement; agents and cubes alternate yellow, blue."""
    experiment = Experiment(ticks, tries, width, height, None, f"{width}x{height} random placement")
    return Curriculum((experiment,), alternating_colours(agents), alternating_colours(cubes))


def builtin(name: str) -> Path:
    """Path of a curriculum shipped with igrl (`paper` is the reconstructed Table 1)."""
    return Path(str(resources.files("orchestrator") / "curricula" / f"{name}.toml"))


def load_curriculum(path: str | Path, agents: int | None = None, cubes: int | None = None) -> Curriculum:
    """Read a curriculum file, or a builtin by name; random-only curricula take their
    roster from `agents` and `cubes` (alternating colours)."""
    path = Path(path)
    if not path.exists() and not path.suffix and builtin(str(path)).exists():
        path = builtin(str(path))
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CurriculumError(f"{path}: no such curriculum file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise CurriculumError(f"{path}: not valid TOML: {error}") from None
    return parse_curriculum(data, str(path), agents, cubes)


def parse_curriculum(data: dict, source: str, agents: int | None = None, cubes: int | None = None) -> Curriculum:
    if data.get("version", FORMAT_VERSION) != FORMAT_VERSION:
        raise CurriculumError(f"{source}: version {data.get('version')!r}; this igrl reads version {FORMAT_VERSION}")
    unknown = set(data) - {"version", "experiment"}
    if unknown:
        raise CurriculumError(f"{source}: unknown top-level key(s) {', '.join(sorted(unknown))}")
    raw = data.get("experiment")
    if not isinstance(raw, list) or not raw:
        raise CurriculumError(f"{source}: no [[experiment]] tables")
    experiments = [_experiment(entry, f"{source}: experiment {i + 1}") for i, entry in enumerate(raw)]
    first_map = next((e.start for e in experiments if e.start is not None), None)
    if first_map is not None:
        agent_colours = tuple(p.colour for p in first_map.agents)
        cube_colours = tuple(p.colour for p in first_map.cubes)
    elif agents is not None and cubes is not None:
        agent_colours, cube_colours = alternating_colours(agents), alternating_colours(cubes)
    else:
        raise CurriculumError(f"{source}: no experiment has a map, so the number of agents and cubes must be given")
    for i, e in enumerate(experiments):
        where = f"{source}: experiment {i + 1}"
        if e.start is not None:
            if Counter(p.colour for p in e.start.agents) != Counter(agent_colours):
                raise CurriculumError(f"{where}: its map's agents differ by colour from the first map's")
            if Counter(p.colour for p in e.start.cubes) != Counter(cube_colours):
                raise CurriculumError(f"{where}: its map's cubes differ by colour from the first map's")
        elif not fits(e.width, e.height, len(agent_colours), len(cube_colours)):
            raise CurriculumError(
                f"{where}: {len(agent_colours)} agents and {len(cube_colours)} cubes do not fit {e.width}x{e.height}"
            )
    return Curriculum(tuple(experiments), agent_colours, cube_colours)


def _positive_int(entry: dict, field: str, where: str) -> int:
    value = entry.get(field)
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise CurriculumError(f"{where}: '{field}' must be a positive integer, got {value!r}")
    return value


def _experiment(entry, where: str) -> Experiment:
    if not isinstance(entry, dict):
        raise CurriculumError(f"{where}: not a table")
    unknown = set(entry) - {"name", "ticks", "tries", "map", "random"}
    if unknown:
        raise CurriculumError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    ticks, tries = _positive_int(entry, "ticks", where), _positive_int(entry, "tries", where)
    name = str(entry.get("name", ""))
    if ("map" in entry) == ("random" in entry):
        raise CurriculumError(f"{where}: give exactly one of 'map' and 'random'")
    if "map" in entry:
        if not isinstance(entry["map"], str):
            raise CurriculumError(f"{where}: 'map' must be a string of map lines")
        try:
            start = parse_map(entry["map"], f"{where} map")
        except MapError as error:
            raise CurriculumError(str(error)) from None
        return Experiment(ticks, tries, start.width, start.height, start, name)
    size = entry["random"]
    if not isinstance(size, dict) or set(size) != {"width", "height"}:
        raise CurriculumError(f"{where}: 'random' must be {{ width = W, height = H }}")
    width, height = _positive_int(size, "width", where), _positive_int(size, "height", where)
    if width < 3 or height < 3:
        raise CurriculumError(f"{where}: random placement on {width}x{height}; the grid must be at least 3x3")
    return Experiment(ticks, tries, width, height, None, name)
