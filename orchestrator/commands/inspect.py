"""`igrl step` and `igrl perceive`: one tick of a map, and what each agent perceives."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from agent_worker.symmetry import reduce
from protocol.arguments import int_in
from protocol.provenance import provenance
from protocol.seeds import world_seed
from world_service.engine import CubeWorld
from world_service.maps import render_map
from world_service.perception import perceive
from world_service.rules import ACTION_NAMES, COLOUR_NAMES, SECTOR_NAMES, parse_action

from ..checks import UsageError
from .common import add_rules_arguments, emit, read_map, rules_from


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("step", formatter_class=formatter, help="one tick of a map, printed as a map")
    p.add_argument("map", help="map file, or - for standard input")
    p.add_argument("--actions", required=True, help="actions in agent-id order, e.g. E,W")
    p.add_argument("--seed", type=int_in(0, 2**64 - 1), default=0,
                   help="run seed: the tick plays world 0 of it (the seed decides move and fusion orders)")
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/cli.md)")
    add_rules_arguments(p)
    p.set_defaults(handler=step)

    p = sub.add_parser("perceive", formatter_class=formatter, help="each agent's perception of a map")
    p.add_argument("map", help="map file, or - for standard input")
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/cli.md)")
    p.set_defaults(handler=perceive_map)


def step(args: argparse.Namespace) -> None:
    seed = world_seed(args.seed)
    world = CubeWorld.from_map(read_map(args.map), [seed], rules_from(args))
    try:
        actions = [parse_action(a) for a in args.actions.split(",")] if args.actions else []
    except ValueError as error:
        raise UsageError(f"--actions {args.actions!r}: {error}") from None
    if len(actions) != world.n_agents:
        raise UsageError(f"the map has {world.n_agents} agents but {len(actions)} actions were given")
    result = world.step(np.array([actions]))
    rewards = result.rewards[0].tolist()
    text = render_map(world.snapshot()) + "rewards: " + " ".join(f"{r:g}" for r in rewards)
    emit(args, {"map": render_map(world.snapshot()), "rewards": rewards, "fusions": int(result.fusions[0]),
                "seed": args.seed, "world_seed": seed, "provenance": provenance()}, text)


def perceive_map(args: argparse.Namespace) -> None:
    world = CubeWorld.from_map(read_map(args.map), [0])
    p = perceive(world)
    reduced, turns = reduce(p.raw[0])
    rows = [{
        "agent": i,
        "colour": COLOUR_NAMES[world.agent_colour[i]],
        **{name: int(getattr(p, name)[0, i]) for name in ("oa", "cy", "cb", "ny", "nb", "raw")},
        "reduced": int(reduced[i]),
        "turns": int(turns[i]),
    } for i in range(world.n_agents)]
    lines = [f"agent {r['agent']} ({r['colour']}): oa={ACTION_NAMES[r['oa']]} cy={SECTOR_NAMES[r['cy']]} "
             f"cb={SECTOR_NAMES[r['cb']]} ny={r['ny']} nb={r['nb']} raw={r['raw']} reduced={r['reduced']}"
             for r in rows]
    emit(args, rows, "\n".join(lines) if lines else "the map has no agent")
    sys.stdout.flush()
