"""The control operations of the world service (docs/protocol.md, section 5), each a function
of the service and the request's `args`, every argument checked strictly: a missing one, one
of the wrong type (a boolean is not an integer) or out of range raises ProtocolError of kind
`field`, which the service rejects and counts like any malformed message.  Arguments a
request does not name are ignored (as extra fields of a message are)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from protocol import messages as m

from .maps import MapError, parse_map
from .rules import MAX_SIDE, fits

if TYPE_CHECKING:
    from .service import WorldService

LONGEST_TRY = 10_000_000


def _refuse(detail: str) -> m.ProtocolError:
    return m.ProtocolError("field", detail)


def configure(world: WorldService, args: dict) -> dict:
    width = m.int_field(args, "width", 3, MAX_SIDE)
    height = m.int_field(args, "height", 3, MAX_SIDE)
    cubes = m.ints_field(args, "cubes", 0, 1, (MAX_SIDE - 2) ** 2)
    tick = m.optional_int_field(args, "tick", 0, m.I63) if "tick" in args else None
    agents = len(world.attached())
    if not fits(width, height, agents, len(cubes)):
        raise _refuse(f"{agents} agents and {len(cubes)} cubes do not fit {width}x{height}")
    world.core.resize(width, height, cubes, tick)
    return {"tick": world.engine.tick}


def try_(world: WorldService, args: dict) -> dict:
    longest = min(LONGEST_TRY, m.MAX_TABLE_BYTES // 4 // world.batch)  # the reply carries B x ticks counts
    ticks = m.int_field(args, "ticks", 1, longest)
    text = args.get("map")
    if text is not None and type(text) is not str:
        raise _refuse(f"'map' is a map in the text format, or nil; got {text!r}")
    place = m.bool_field(args, "place") if "place" in args else True
    try:
        start = None if text is None else parse_map(text, "control try map")
    except MapError as error:
        raise _refuse(str(error)) from None
    if start is not None:
        try:
            world.engine.check_map(start, agents_may_differ=True)  # as play_try will load it
        except ValueError as error:
            raise _refuse(f"control try map: {error}") from None
    missed = world.missed
    fusions = world.play_try(ticks, start, place)
    return {"fusions": fusions.astype("<u4").tobytes(), "ticks": len(fusions), "tick": world.engine.tick,
            "missed": world.missed - missed, "agents": [a.id for a in world.attached()]}


def flush(world: WorldService, args: dict) -> dict:
    return {"acked": world.flush(), "tick": world.engine.tick}


def status(world: WorldService, args: dict) -> dict:
    return {
        "tick": world.engine.tick, "batch": world.batch, "world_seeds": [int(s) for s in world.world_seeds],
        "width": world.engine.width, "height": world.engine.height, "fusions": world.fusions,
        "missed": world.missed, "rejections": dict(world.rejections), "link": world.link_path,
        "agents": [{"agent": a.id, "colour": a.colour, "learner": a.learner, "label": a.label,
                    "attached": a.attached, "linked": a.link is not None}
                   for a in sorted(world.agents.values(), key=lambda a: a.id)],
    }


def remove(world: WorldService, args: dict) -> dict:
    agent = world.agents.get(m.int_field(args, "agent", 0, m.I63))
    reason = m.str_field(args, "reason", 1024) if "reason" in args else "removed by the orchestrator"
    if agent is None:
        raise m.ProtocolError("agent", f"no agent {args['agent']} in the world")
    world.remove(agent, "detached", reason)
    return {}


def expect(world: WorldService, args: dict) -> dict:
    """The orchestrator is starting a worker with this label: attach it as soon as it is ready
    (orchestrated worlds attach others only at a try's start)."""
    label = m.str_field(args, "label", 256)
    try:
        world.admission.expect(label)
    except ValueError as error:
        raise _refuse(str(error)) from None
    world.admit()
    return {}


def view(world: WorldService, args: dict) -> dict:
    world.view = m.bool_field(args, "on") if "on" in args else True
    return {"on": world.view}


def shutdown(world: WorldService, args: dict) -> dict:
    world.stopping.set()
    return {"tick": world.engine.tick}


OPS: dict[str, Callable[[WorldService, dict], dict]] = {
    "configure": configure, "try": try_, "flush": flush, "status": status, "remove": remove, "expect": expect,
    "view": view, "shutdown": shutdown,
}
assert set(OPS) == set(m.CONTROL_OPS)
