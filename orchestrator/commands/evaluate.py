"""`igrl evaluate`: fixed policies measured by the Table 2 protocol (spec section 6): the options
parsed once into an EvaluateConfig, measured by `api.evaluate`, the measure shown."""

from __future__ import annotations

import argparse
import sys

from protocol.arguments import int_in
from protocol.provenance import provenance

from .. import api
from ..checks import UsageError
from ..configs import DEFAULT_EVALUATION_SEED, EvaluateConfig
from ..progress import Progress
from .common import add_memory_limit, add_population, add_rules_arguments, add_seed, emit, grid_of, rules_from


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("evaluate", formatter_class=formatter, help="measure fixed policies")
    p.add_argument("--params", help="learned tables (copied to agents by colour, replica r to series r mod R)")
    p.add_argument("--random", action="store_true", help="uniform random policies instead")
    p.add_argument("--heuristic", action="store_true",
                   help="the hand-written policy of agent_worker/heuristic.py instead")
    add_population(p, 10, 10)
    p.add_argument("--series", type=int_in(1), default=100, help="series, each from a new random placement")
    p.add_argument("--ticks", type=int_in(1), default=1000, help="ticks per series")
    p.add_argument("--json", action="store_true", help="machine-readable output (docs/cli.md)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_seed(p, "seed of the series' worlds (train's and run's is 0: with neither given, the measure plays other "
                "worlds than the run learned in)", DEFAULT_EVALUATION_SEED)
    add_memory_limit(p)
    add_rules_arguments(p)
    p.set_defaults(handler=evaluate_command)


def evaluate_command(args: argparse.Namespace) -> int:
    if (args.params is not None) + args.random + args.heuristic != 1:
        raise UsageError("give exactly one of --params FILE, --random and --heuristic")
    width, height = grid_of(args)
    baseline = "random" if args.random else "heuristic" if args.heuristic else None
    config = EvaluateConfig(args.params, baseline, width, height, args.agents, args.cubes, args.series, args.ticks,
                            args.seed, rules_from(args), args.max_memory)
    meter = Progress("evaluate", args.ticks, not args.quiet)
    evaluation = api.evaluate(config, on_progress=meter.update)
    meter.close()
    if evaluation.learned_in:
        print(f"igrl evaluate: warning: {evaluation.learned_in} of the {args.series} series play worlds "
              f"{args.params} learned in (--seed {args.seed}); give another --seed to measure on new worlds",
              file=sys.stderr)
    measure = evaluation.measure
    data = {
        "policy": evaluation.policy, "world": f"{width}x{height}", "width": width, "height": height,
        "agents": args.agents, "cubes": args.cubes, "series": args.series, "ticks": args.ticks, "seed": args.seed,
        "replicas": measure.replicas, "efficiency": measure.efficiency.as_dict(), "provenance": provenance(),
    }
    if args.random:
        grouped = "series independent"
    elif args.heuristic:
        grouped = "one fixed policy, interval over the series"
    else:
        grouped = ("one learned replica, interval over the series" if measure.replicas == 1 else
                   f"interval over the {measure.replicas} learned replicas (series r plays replica r mod "
                   f"{measure.replicas})" if measure.replicas < args.series else "one learned replica per series")
    text = (f"{evaluation.policy}: {args.agents} agents, {args.cubes} cubes, {width}x{height}, {args.series} series "
            f"of {args.ticks} ticks, {grouped}: {measure.efficiency} fusions per 1000 ticks (mean [95% CI])")
    emit(args, data, text)
    return 0
