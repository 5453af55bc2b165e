"""The map text format of spec section 1: parsing with located errors, and rendering."""

from __future__ import annotations

from dataclasses import dataclass, field

from .rules import BLUE, YELLOW

AGENT_CHARS = {"Y": YELLOW, "B": BLUE}
CUBE_CHARS = {"y": YELLOW, "b": BLUE}
EMPTY_CHAR = "."


class MapError(ValueError):
    """A malformed map; the message names the line and column (1-based)."""


@dataclass(frozen=True)
class Placement:
    """One object on a map: its cell and colour."""

    x: int
    y: int
    colour: int


@dataclass(frozen=True)
class WorldMap:
    """A starting situation: grid size, agents and cubes in reading order (their ids)."""

    width: int
    height: int
    agents: tuple[Placement, ...] = field(default=())
    cubes: tuple[Placement, ...] = field(default=())


def parse_map(text: str, source: str = "<map>") -> WorldMap:
    """Parse section 1's format; blank lines and trailing spaces are ignored."""
    rows: list[tuple[int, str]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.rstrip(" \t\r")
        if line:
            rows.append((number, line))
    if not rows:
        raise MapError(f"{source}: the map is empty")
    width = len(rows[0][1])
    for number, line in rows:
        if len(line) != width:
            raise MapError(
                f"{source}:{number}:{min(len(line), width) + 1}: ragged line: "
                f"{len(line)} characters where the first line has {width}"
            )
    height = len(rows)
    if width < 3 or height < 3:
        raise MapError(f"{source}:{rows[0][0]}:1: the map is {width}x{height}; it must be at least 3x3")
    agents, cubes = [], []
    for y, (number, line) in enumerate(rows):
        for x, char in enumerate(line):
            where = f"{source}:{number}:{x + 1}"
            if char in AGENT_CHARS:
                agents.append(Placement(x, y, AGENT_CHARS[char]))
            elif char in CUBE_CHARS:
                if x in (0, width - 1) or y in (0, height - 1):
                    raise MapError(f"{where}: cube {char!r} on a border cell; cubes stand on inner cells only")
                cubes.append(Placement(x, y, CUBE_CHARS[char]))
            elif char != EMPTY_CHAR:
                raise MapError(f"{where}: unknown character {char!r}; expected one of . Y B y b")
    return WorldMap(width, height, tuple(agents), tuple(cubes))


def render_map(world_map: WorldMap) -> str:
    """The text of a map, one line per row, ending in a newline."""
    cells = [[EMPTY_CHAR] * world_map.width for _ in range(world_map.height)]
    for p in world_map.agents:
        cells[p.y][p.x] = "YB"[p.colour]
    for p in world_map.cubes:
        cells[p.y][p.x] = "yb"[p.colour]
    return "".join("".join(row) + "\n" for row in cells)
