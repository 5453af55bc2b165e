"""Checks made before any work starts: option ranges, sizes, memory, output paths.

Every refusal names the option or file and says what would be accepted; the command line
turns it into one line on standard error and exit status 2.
"""

from __future__ import annotations

import math

from agent_worker.params import check_output  # noqa: F401  (one home for the check of output paths)
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

MAX_GRID_SIDE = 2048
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


def memory_needed(worlds: int, agents: int, width: int, height: int, learning: bool, ticks_held: int = 0) -> int:
    """Bytes a batch needs, about: the agents' tables (OLPOMDP keeps three numbers per
    entry), the grids and per-agent arrays of the engine, perception's pairwise offsets
    (agents x agents per world), its offset tables (four entries per pair of cells'
    offset, shared by the worlds) and `ticks_held` ticks of fusion counts per world (a try's)."""
    entries = N_REDUCED_OBSERVATIONS * N_ACTIONS * 8 * (3 if learning else 1)
    grid = (width + 2) * (height + 2) * 5  # the grid (int32) and the cube-blocked mask (bool)
    pairs = agents * max(agents, 1) * 8 * 3
    offsets = (2 * width + 3) * (2 * height + 3) * 25
    return worlds * (agents * (entries + 400) + pairs + grid + 8 * ticks_held) + offsets


def check_memory(worlds: int, agents: int, width: int, height: int, learning: bool, limit_gb: float,
                 lower: str, ticks_held: int = 0) -> None:
    """Refuse a run whose estimate passes the limit, saying which options lower it."""
    need = memory_needed(worlds, agents, width, height, learning, ticks_held)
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
