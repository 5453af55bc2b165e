"""The `igrl` command line: argument parsing only; the work is in the modules below it."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from agent_worker import params
from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA
from agent_worker.params import ParamsFileError
from agent_worker.registry import LearnerSpec
from agent_worker.symmetry import reduce
from world_service.engine import CubeWorld
from world_service.maps import MapError, WorldMap, parse_map, render_map
from world_service.perception import perceive
from world_service.rules import ACTION_NAMES, COLOUR_NAMES, SECTOR_NAMES, Rules, parse_action

from .curriculum import Curriculum, CurriculumError, load_curriculum, random_placement
from .evaluation import Population, evaluate
from .progress import Progress
from .training import RunConfig, train_in_process


class UsageError(ValueError):
    """Arguments that do not fit together."""


def read_map(source: str) -> WorldMap:
    if source == "-":
        return parse_map(sys.stdin.read(), "<stdin>")
    try:
        return parse_map(Path(source).read_text(), source)
    except FileNotFoundError:
        raise MapError(f"{source}: no such map file") from None


def rules_from(args: argparse.Namespace) -> Rules:
    return Rules(
        fusion_needs_both_agent_colours=not args.any_colour_fusion,
        fusion_reward=args.fusion_reward,
        respawn_delay=args.respawn_delay,
    )


def emit(args: argparse.Namespace, data: dict, text: str) -> None:
    print(json.dumps(data, indent=2) if args.json else text)


# ---------------------------------------------------------------- commands


def cmd_step(args: argparse.Namespace) -> None:
    world_map = read_map(args.map)
    world = CubeWorld.from_map(world_map, [args.seed], rules_from(args))
    actions = [parse_action(a) for a in args.actions.split(",")] if args.actions else []
    if len(actions) != world.n_agents:
        raise UsageError(f"the map has {world.n_agents} agents but {len(actions)} actions were given")
    result = world.step(np.array([actions]))
    rewards = result.rewards[0].tolist()
    if args.json:
        emit(args, {"map": render_map(world.snapshot()), "rewards": rewards}, "")
    else:
        sys.stdout.write(render_map(world.snapshot()))
        print("rewards: " + " ".join(f"{r:g}" for r in rewards))


def cmd_perceive(args: argparse.Namespace) -> None:
    world = CubeWorld.from_map(read_map(args.map), [0])
    p = perceive(world)
    reduced, turns = reduce(p.raw[0])
    rows = []
    for i in range(world.n_agents):
        rows.append({
            "agent": i,
            "colour": COLOUR_NAMES[world.agent_colour[i]],
            "oa": int(p.oa[0, i]),
            "cy": int(p.cy[0, i]),
            "cb": int(p.cb[0, i]),
            "ny": int(p.ny[0, i]),
            "nb": int(p.nb[0, i]),
            "raw": int(p.raw[0, i]),
            "reduced": int(reduced[i]),
            "turns": int(turns[i]),
        })
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    for r in rows:
        print(
            f"agent {r['agent']} ({r['colour']}): oa={ACTION_NAMES[r['oa']]} cy={SECTOR_NAMES[r['cy']]} "
            f"cb={SECTOR_NAMES[r['cb']]} ny={r['ny']} nb={r['nb']} raw={r['raw']} reduced={r['reduced']}"
        )


def curriculum_from(args: argparse.Namespace) -> Curriculum:
    if args.curriculum is None:
        if args.ticks % args.try_ticks:
            raise UsageError(f"--ticks {args.ticks} is not a whole number of tries of {args.try_ticks}")
        return random_placement(args.width, args.height, args.agents, args.cubes, args.try_ticks,
                                args.ticks // args.try_ticks)
    curriculum = load_curriculum(args.curriculum, args.agents, args.cubes)
    if args.then_ticks:
        tries, rest = divmod(args.then_ticks, args.try_ticks)
        if rest:
            raise UsageError(f"--then-ticks {args.then_ticks} is not a whole number of tries of {args.try_ticks}")
        curriculum = curriculum.then(args.try_ticks, tries)
    return curriculum


def cmd_train(args: argparse.Namespace) -> None:
    curriculum = curriculum_from(args)
    start_tables = params.load(args.start) if args.start else None
    config = RunConfig(curriculum, args.seed, args.batch, learner=LearnerSpec("olpomdp", {"alpha": args.alpha,
                       "beta": args.beta}), rules=rules_from(args), window=args.window, start=start_tables)
    began = time.perf_counter()
    meter = Progress("train", curriculum.total_ticks, not args.quiet)
    result = train_in_process(config, on_progress=lambda tick, curve: meter.update(tick))
    meter.close()
    seconds = time.perf_counter() - began
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    params.save(out, result.tables)
    final = result.curve.efficiency[-1] if result.curve.efficiency else None
    data = {
        "params": str(out),
        "ticks": curriculum.total_ticks,
        "batch": args.batch,
        "seconds": round(seconds, 2),
        "experiments": result.experiments,
        "final_efficiency": final.as_dict() if final else None,
        "curve": result.curve.as_dict(),
    }
    if args.curve_out:
        Path(args.curve_out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.curve_out).write_text(json.dumps(data, indent=2))
    text = (
        f"trained {args.batch} worlds x {len(curriculum.agent_colours)} agents for {curriculum.total_ticks} ticks "
        f"({len(curriculum.experiments)} experiments) in {seconds:.1f} s\n"
        f"efficiency over the last {args.window} ticks (fusions per 1000 ticks, mean [95% CI] over worlds): "
        f"{final}\nsaved {out}"
    )
    emit(args, data, text)


def cmd_evaluate(args: argparse.Namespace) -> None:
    if (args.params is None) == (not args.random):
        raise UsageError("give exactly one of --params FILE and --random")
    tables = None if args.random else params.load(args.params)
    population = Population(args.width, args.height, args.agents, args.cubes, args.series, args.seed, rules_from(args))
    result = evaluate(population, tables, args.ticks).efficiency
    policy = "random" if args.random else args.params
    data = {
        "policy": policy, "world": f"{args.width}x{args.height}", "agents": args.agents, "cubes": args.cubes,
        "series": args.series, "ticks": args.ticks, "efficiency": result.as_dict(),
    }
    text = (f"{policy}: {args.agents} agents, {args.cubes} cubes, {args.width}x{args.height}, "
            f"{args.series} series of {args.ticks} ticks: {result} fusions per 1000 ticks (mean [95% CI])")
    emit(args, data, text)


# ----------------------------------------------------------------- parsing


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="igrl", description="Multi-agent systems by incremental gradient RL.")
    sub = parser.add_subparsers(dest="command", required=True)

    rules = argparse.ArgumentParser(add_help=False)
    group = rules.add_argument_group("rules")
    group.add_argument("--fusion-reward", type=float, default=Rules.fusion_reward, help="reward of each fusing agent")
    group.add_argument("--respawn-delay", type=int, default=Rules.respawn_delay, help="ticks before cubes come back")
    group.add_argument("--any-colour-fusion", action="store_true",
                       help="two agents of one colour may fuse cubes too")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true", help="machine-readable output")
    common.add_argument("--seed", type=int, default=0,
                        help="run seed; world b of a batch runs with the world seed key(seed, WORLD, b) (protocol/seeds.py)")

    p = sub.add_parser("step", parents=[rules, common], help="one tick of a map, printed as a map")
    p.add_argument("map", help="map file, or - for standard input")
    p.add_argument("--actions", required=True, help="actions in agent-id order, e.g. E,W")
    p.set_defaults(run=cmd_step)

    p = sub.add_parser("perceive", parents=[common], help="each agent's perception of a map")
    p.add_argument("map", help="map file, or - for standard input")
    p.set_defaults(run=cmd_perceive)

    population = argparse.ArgumentParser(add_help=False)
    population.add_argument("--size", type=int, help="a square grid of this side (sets --width and --height)")
    population.add_argument("--agents", type=int, default=2,
                            help="agents, half of each colour (a curriculum with maps brings its own)")
    population.add_argument("--cubes", type=int, default=2,
                            help="cubes, half of each colour (a curriculum with maps brings its own)")
    population.add_argument("--quiet", action="store_true", help="no progress line")

    p = sub.add_parser("train", parents=[rules, common, population], help="learn policies in-process")
    p.add_argument("--curriculum", help="curriculum file, or the name of a shipped one ('paper')")
    p.add_argument("--then-ticks", type=int, default=0,
                   help="with --curriculum: ticks of random placement on its last grid afterwards")
    p.add_argument("--width", type=int, default=8, help="grid width, without --curriculum")
    p.add_argument("--height", type=int, default=8, help="grid height, without --curriculum")
    p.add_argument("--ticks", type=int, default=100_000, help="without --curriculum: ticks of learning")
    p.add_argument("--try-ticks", type=int, default=100, help="ticks per try of random placement")
    p.add_argument("--batch", type=int, default=32, help="independent worlds learning side by side")
    p.add_argument("--alpha", type=float, default=DEFAULT_ALPHA, help="OLPOMDP step size")
    p.add_argument("--beta", type=float, default=DEFAULT_BETA, help="OLPOMDP trace decay in [0, 1)")
    p.add_argument("--window", type=int, default=1000, help="ticks per point of the learning curve")
    p.add_argument("--start", metavar="PARAMS", help="start from copies of these learned tables (by colour)")
    p.add_argument("--out", required=True, help="parameter file to write")
    p.add_argument("--curve-out", help="also write the learning curve and summary as JSON here")
    p.set_defaults(run=cmd_train)

    p = sub.add_parser("evaluate", parents=[rules, common, population], help="measure fixed policies")
    p.add_argument("--params", help="learned tables (copied to agents by colour)")
    p.add_argument("--random", action="store_true", help="uniform random policies instead")
    p.add_argument("--width", type=int, default=10, help="grid width")
    p.add_argument("--height", type=int, default=10, help="grid height")
    p.add_argument("--series", type=int, default=100, help="series, each from a new random placement")
    p.add_argument("--ticks", type=int, default=1000, help="ticks per series")
    p.set_defaults(run=cmd_evaluate)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "size", None) is not None:
        args.width = args.height = args.size
    try:
        args.run(args)
    except (MapError, CurriculumError, ParamsFileError, UsageError, ValueError) as error:
        print(f"igrl {args.command}: error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
