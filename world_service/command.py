"""The world service's command line (`python -m world_service`, `igrl world`)."""

from __future__ import annotations

import argparse
import logging
import sys

from protocol import secret as run_secret
from protocol import tls
from protocol.arguments import endpoint, float_in, int_in, json_object, run_id
from protocol.messages import MAX_BATCH
from protocol.session import DEFAULT_ENDPOINT

from .rules import MAX_SIDE, Rules
from .service import WorldConfig, run_world


def add_rules_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("rules (spec section 2)")
    group.add_argument("--fusion-reward", type=float_in(-1e6, 1e6), default=Rules.fusion_reward,
                       help="reward of each fusing agent (default %(default)s)")
    group.add_argument("--respawn-delay", type=int_in(0, 1_000_000), default=Rules.respawn_delay,
                       help="ticks before fused cubes come back (default %(default)s)")
    group.add_argument("--any-colour-fusion", action="store_true",
                       help="two agents of one colour may fuse cubes too")


def rules_from(args: argparse.Namespace) -> Rules:
    return Rules(not args.any_colour_fusion, args.fusion_reward, args.respawn_delay)


def rules_json(text: str) -> Rules:
    """`--rules '{"fusion_reward": 2.0}'`: the rules as data, as a welcome carries them."""
    try:
        return Rules.from_dict(json_object(text))
    except (TypeError, ValueError) as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_endpoint_arguments(parser: argparse.ArgumentParser, listen_default: list[str], connect_default: list[str]):
    group = parser.add_argument_group("zenoh")
    group.add_argument("--listen", action="append", type=endpoint, metavar="ENDPOINT",
                       help=f"zenoh endpoint to listen on, repeatable (default {' '.join(listen_default) or 'none'})")
    group.add_argument("--connect", action="append", type=endpoint, metavar="ENDPOINT",
                       help=f"zenoh endpoint to connect to, repeatable (default {' '.join(connect_default) or 'none'})")
    group.add_argument("--secret-file", metavar="PATH", help=run_secret.SECRET_FILE_HELP)
    tls.add_arguments(group)
    parser.set_defaults(listen_default=listen_default, connect_default=connect_default)


def endpoints(args: argparse.Namespace) -> tuple[tuple[str, ...], tuple[str, ...]]:
    listen = tuple(args.listen) if args.listen else tuple(args.listen_default)
    connect = tuple(args.connect) if args.connect else tuple(args.connect_default)
    return listen, connect


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run", type=run_id, default="main", help="run id (default %(default)s)")
    parser.add_argument("--seed", type=int_in(0, 2**64 - 1), default=0, help="run seed (default %(default)s)")
    parser.add_argument("--world", type=int_in(0, 2**32), default=0,
                        help="the first world of the run seed this service plays (default %(default)s)")
    parser.add_argument("--batch", type=int_in(1, MAX_BATCH), default=1,
                        help="independent worlds played in lockstep, every agent in all of them (default %(default)s)")
    parser.add_argument("--width", type=int_in(3, MAX_SIDE), default=8, help="grid width (default %(default)s)")
    parser.add_argument("--height", type=int_in(3, MAX_SIDE), default=8, help="grid height (default %(default)s)")
    parser.add_argument("--cubes", type=int_in(0), default=2, help="cubes, half of each colour (default %(default)s)")
    parser.add_argument("--deadline", type=float_in(0.001, 3600), default=2.0,
                        help="seconds an agent has to answer a tick (default %(default)s)")
    parser.add_argument("--max-misses", type=int_in(1), default=3,
                        help="deadlines missed in a row before an agent is detached (default %(default)s)")
    parser.add_argument("--free-run", type=int_in(0), default=0, metavar="TICKS",
                        help="without an orchestrator: tries of TICKS ticks from random placement while agents "
                             "are attached (default: wait for control requests)")
    parser.add_argument("--view", action="store_true", help="publish the whole grid on world/view every tick")
    parser.add_argument("--orchestrated", action="store_true",
                        help="shut down (every agent stopped) when the orchestrator's liveliness token is gone "
                             "(igrl run starts its world so)")
    parser.add_argument("--no-local-link", action="store_true",
                        help="carry every agent's ticks and actions over zenoh, also for workers on this machine "
                             "(default: they get a local link, a Unix socket, which is faster)")
    parser.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))
    add_rules_arguments(parser)
    parser.add_argument("--rules", type=rules_json, metavar="JSON",
                        help="all the rules as a JSON object, e.g. '{\"fusion_reward\": 2.0}' (instead of the flags)")
    add_endpoint_arguments(parser, [DEFAULT_ENDPOINT], [])


def config_from(args: argparse.Namespace) -> WorldConfig:
    listen, connect = endpoints(args)
    if args.cubes > (args.width - 2) * (args.height - 2):
        raise ValueError(f"{args.cubes} cubes do not fit the inner cells of {args.width}x{args.height}")
    return WorldConfig(args.run, args.seed, args.world, args.batch, args.width, args.height, args.cubes,
                       args.rules or rules_from(args), args.deadline, args.max_misses, listen, connect,
                       args.free_run, args.view, orchestrated=args.orchestrated,
                       local_link=not args.no_local_link)


def run(args: argparse.Namespace) -> int:
    run_secret.use_file(args.secret_file)
    tls.use_files(args, world=True)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s: %(message)s")
    return run_world(config_from(args))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m world_service", description="The igrl world service.")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except (ValueError, OSError) as error:
        print(f"world service: error: {error}", file=sys.stderr)
        return 2
