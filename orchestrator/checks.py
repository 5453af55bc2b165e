"""Checks made before any work starts: option ranges, sizes, memory, output paths.

Every refusal names the option or file and says what would be accepted; the command line
turns it into one line on standard error and exit status 2.
"""

from __future__ import annotations

import math
from pathlib import Path

from agent_worker.params import check_output  # noqa: F401  (one home for the check of output paths)
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS
from world_service.rules import MAX_SIDE

MAX_GRID_SIDE = MAX_SIDE
"""Largest grid side accepted (perception and the engine are vectorised; a grid this size
costs seconds per tick at B = 1)."""
MAX_GRID_CELLS = 1 << 22
DEFAULT_MEMORY_LIMIT_GB = 8.0


class UsageError(ValueError):
    """Arguments that do not fit together, or a place that cannot be written."""


def check_grid(width: int, height: int, where: str) -> None:
    if width < 3 or height < 3:
        raise UsageError(f"{where}: the grid is {width}x{height}; it must be at least 3x3")
    if width > MAX_GRID_SIDE or height > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:
        raise UsageError(f"{where}: the grid is {width}x{height}; igrl takes grids of at most {MAX_GRID_SIDE} "
                         f"cells a side and {MAX_GRID_CELLS:,} cells in all")


LEARNING_TABLES = 6
"""Copies of a (256, 4) table an OLPOMDP agent costs while training: theta, A and B of its
lazy trace, the copy it starts from, and the copies read and stacked to save it."""
FIXED_TABLES = 2
"""Copies a fixed (frozen) agent costs in evaluate: its replica's table and its learner's."""


def memory_needed(worlds: int, agents: int, width: int, height: int, tables: int, ticks_held: int = 0) -> int:
    """Bytes a batch needs, about: `tables` copies of each agent's table (LEARNING_TABLES,
    FIXED_TABLES, or 0 for uniform random agents), 3 KB per world and 400 bytes per agent and
    world of the engine's and perception's arrays, the grids, perception's pairwise offsets
    (agents x agents per world), its offset tables (shared by the worlds) and `ticks_held`
    ticks of fusion counts per world (a try's).  Measured peaks (10x10 or 8x8, 2 agents):
    evaluate --random 3.5 KB per world, evaluate --params 35 KB, train 83 KB; this gives
    4.6, 37 and 104 KB."""
    entries = N_REDUCED_OBSERVATIONS * N_ACTIONS * 8 * tables
    grid = (width + 2) * (height + 2) * 5  # the grid (int32) and the cube-blocked mask (bool)
    pairs = agents * max(agents, 1) * 8 * 3
    offsets = (2 * width + 3) * (2 * height + 3) * 25
    return worlds * (3072 + agents * (entries + 400) + pairs + grid + 8 * ticks_held) + offsets


def check_memory(worlds: int, agents: int, width: int, height: int, tables: int, limit_gb: float,
                 lower: str, ticks_held: int = 0) -> None:
    """Refuse a run whose estimate passes the limit, saying which options lower it."""
    need = memory_needed(worlds, agents, width, height, tables, ticks_held)
    if need > limit_gb * 2**30:
        raise UsageError(f"this needs about {need / 2**30:.1f} GB ({worlds:,} worlds x {agents} agents, "
                         f"{width}x{height}), more than the limit of {limit_gb:g} GB; lower {lower}, "
                         "or raise --max-memory")


def finite_json(value):
    """Replace NaN and infinities by None anywhere in a JSON-able value (parsers reject them)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def read_text(path, what: str, error: type[ValueError], hint: str = "") -> str:
    """A UTF-8 text file; every failure an `error` naming the file, the place and what is wanted
    (`what`: 'map file', 'curriculum file'; `hint`: what such a file holds)."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not a {what}") from None
    except PermissionError:
        raise error(f"{path}: not readable (permission denied)") from None
    except OSError as failure:
        raise error(f"{path}: cannot be read: {failure.strerror or failure}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as failure:
        line = data[:failure.start].count(b"\n") + 1
        column = failure.start - (data.rfind(b"\n", 0, failure.start) + 1) + 1
        raise error(f"{path}:{line}:{column}: not UTF-8 text (byte 0x{data[failure.start]:02x}); a {what} is "
                    f"UTF-8 text{hint}") from None
    if "\x00" in text:
        line = text[:text.index("\x00")].count("\n") + 1
        raise error(f"{path}:{line}: a NUL character: a binary file, not a {what}")
    return text
