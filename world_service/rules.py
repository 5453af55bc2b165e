"""The options of the rules (spec section 2) and the fixed vocabulary of the world."""

from __future__ import annotations

import numbers
from dataclasses import asdict, dataclass, fields

# The colours are the wire's (protocol/messages.py), re-exported as the world's vocabulary.
from protocol.messages import BLUE as BLUE
from protocol.messages import COLOURS as COLOUR_NAMES  # noqa: F401
from protocol.messages import YELLOW as YELLOW

MAX_SIDE = 2048
"""The longest side of a grid igrl takes (world service, command line, control)."""

# Action indices, clockwise from north, and their (dx, dy) offsets (y grows southward).
N, E, S, W = 0, 1, 2, 3
ACTION_NAMES = ("N", "E", "S", "W")
ACTION_OFFSETS = ((0, -1), (1, 0), (0, 1), (-1, 0))
SECTOR_NAMES = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")


@dataclass(frozen=True)
class Rules:
    """The options of spec section 2; defaults are the spec's.  They travel as data (a
    welcome's `rules`, `igrl world --rules JSON`, a params file's metadata): a new option is
    a field here, its flag in `world_service.command` and its effect in the engine's kernel."""

    fusion_needs_both_agent_colours: bool = True
    """A fusion needs one yellow and one blue pushing agent; off, any two agents fuse."""
    fusion_reward: float = 5.0
    """Reward given to each of the two agents of a fusion."""
    respawn_delay: int = 0
    """Cubes that left the grid at tick t come back at the end of tick t + respawn_delay."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value, kind = getattr(self, f.name), {"bool": bool, "float": numbers.Real, "int": numbers.Integral}[f.type]
            if not isinstance(value, kind) or (f.type != "bool" and isinstance(value, bool)):
                raise ValueError(f"rule {f.name} must be a {f.type}, got {value!r}")
        if self.respawn_delay < 0:
            raise ValueError(f"respawn_delay must be >= 0, got {self.respawn_delay}")

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> Rules:
        """The rules of a dict of named options (missing ones at their defaults); unknown names
        and wrong types are refused by name."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown rule {', '.join(unknown)}; the rules are {', '.join(sorted(known))}")
        return cls(**data)


def alternating_colours(n: int) -> tuple[int, ...]:
    """A roster of n with half of each colour: ids 0, 2, 4... yellow, 1, 3, 5... blue."""
    return tuple(i % 2 for i in range(n))


def fits(width: int, height: int, agents: int, cubes: int) -> bool:
    """Whether random placement can put these objects on a width x height grid."""
    return cubes <= (width - 2) * (height - 2) and agents + cubes <= width * height


def parse_action(name: str) -> int:
    """'N', 'e', '2'... -> action index; a clear error on anything else."""
    text = name.strip().upper()
    if text in ACTION_NAMES:
        return ACTION_NAMES.index(text)
    if text in ("0", "1", "2", "3"):
        return int(text)
    raise ValueError(f"unknown action {name!r}: expected one of N, E, S, W")
