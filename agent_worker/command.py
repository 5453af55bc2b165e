"""The agent worker's command line (`python -m agent_worker`, `igrl worker`)."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from protocol import secret as run_secret
from protocol import tls
from protocol.arguments import endpoint, float_in, int_in, json_object, run_id
from protocol.messages import COLOURS
from protocol.session import ANY_LOOPBACK_PORT, DEFAULT_ENDPOINT, default_listen

from .params import OutputPathError, ParamsFileError, check_output
from .registry import LearnerSpec, available, factory
from .worker import WorkerConfig, run_worker, starting_params


def colour(text: str) -> int:
    value = text.strip().lower()
    if value in COLOURS:
        return COLOURS.index(value)
    if value in ("0", "1", "y", "b"):
        return {"0": 0, "1": 1, "y": 0, "b": 1}[value]
    raise argparse.ArgumentTypeError(f"a colour is yellow or blue, got {text!r}")


def add_arguments(parser: argparse.ArgumentParser, with_run: bool = True) -> None:
    if with_run:
        parser.add_argument("--run", type=run_id, default="main", help="run id to join (default %(default)s)")
    parser.add_argument("--colour", type=colour, required=True, help="yellow or blue")
    parser.add_argument("--learner", default="olpomdp",
                        help="learner name: olpomdp, qlearning, frozen, random, or one registered under the "
                             "entry point group igrl.learners (default %(default)s)")
    parser.add_argument("--learner-config", type=json_object, default={}, metavar="JSON",
                        help="the learner's options as a JSON object, e.g. '{\"alpha\": 0.3, \"beta\": 0.8}'")
    parser.add_argument("--params", help="start from a table in this params file")
    parser.add_argument("--params-agent", type=int_in(0),
                        help="which agent of --params (default: its first of the colour)")
    parser.add_argument("--params-replica", type=int_in(0),
                        help="which replica of --params, in every world (default: world b takes replica b mod the "
                             "file's replicas)")
    parser.add_argument("--lineage", type=json_object, default={}, metavar="JSON",
                        help="where the starting table came from, kept in the checkpoint's metadata")
    parser.add_argument("--checkpoint", metavar="PATH",
                        help="params file to save to; {agent} is replaced by the agent id (default: none)")
    parser.add_argument("--checkpoint-every", type=int_in(1), default=10_000,
                        help="ticks between checkpoints (default %(default)s)")
    parser.add_argument("--label", default="", help="a name for this worker, shown by the world")
    parser.add_argument("--join-timeout", type=float_in(0.1, 3600), default=10.0,
                        help="seconds to wait for the world (default 10)")
    parser.add_argument("--log-level", default="warning", choices=("debug", "info", "warning", "error"))
    group = parser.add_argument_group("zenoh")
    group.add_argument("--listen", action="append", type=endpoint, metavar="ENDPOINT",
                       help=f"zenoh endpoint to listen on, repeatable (default {ANY_LOOPBACK_PORT}, a free port; "
                            "with --tls-cert none)")
    group.add_argument("--connect", action="append", type=endpoint, metavar="ENDPOINT",
                       help=f"zenoh endpoint of the world, repeatable (default {DEFAULT_ENDPOINT})")
    group.add_argument("--secret-file", metavar="PATH", help=run_secret.SECRET_FILE_HELP)
    tls.add_arguments(group)


def config_from(args: argparse.Namespace) -> WorkerConfig:
    if args.learner not in available():
        raise ValueError(f"unknown learner {args.learner!r}; known: {', '.join(available())}")
    factory(args.learner)  # a third party's import error shows now, before joining
    params, lineage = None, dict(args.lineage)
    if args.params:
        params, found = starting_params(args.params, args.colour, args.params_agent, args.params_replica)
        lineage = {**found, **lineage}
    checkpoint = None
    if args.checkpoint:
        checkpoint = Path(args.checkpoint)
        check_output(args.checkpoint.replace("{agent}", "0"), "--checkpoint")  # made writable now, not at exit
    return WorkerConfig(args.run, args.colour, LearnerSpec(args.learner, args.learner_config), params, lineage,
                        checkpoint, args.checkpoint_every, args.label, tuple(args.connect or [DEFAULT_ENDPOINT]),
                        tuple(args.listen or default_listen()), args.join_timeout)


class _Refusing(argparse.ArgumentParser):
    """A parser whose errors raise ValueError instead of ending the process."""

    def error(self, message: str):
        raise ValueError(message)


def rejoin_config(argv: list[str]) -> WorkerConfig:
    """The configuration a Rejoin's arguments say (docs/protocol.md, section 6, "Rejoin")."""
    parser = _Refusing(prog="rejoin", add_help=False)
    add_arguments(parser)
    return config_from(parser.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    run_secret.use_file(args.secret_file)
    tls.use_files(args)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s: %(message)s")
    config = config_from(args)
    if getattr(args, "stand_by", None):
        config = dataclasses.replace(config, stand_by=args.stand_by)
    return run_worker(config, parse=rejoin_config)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agent_worker", description="One igrl agent, over zenoh.")
    add_arguments(parser)
    parser.add_argument("--stand-by", type=run_id, metavar="NAME",
                        help="when the world is gone, wait under this name for the order to rejoin the run's next "
                             "one (igrl run's own workers; docs/protocol.md, section 6, \"Rejoin\")")
    args = parser.parse_args(argv)
    try:
        return run(args)
    except (ValueError, ParamsFileError, OutputPathError, OSError) as error:
        print(f"agent worker: error: {error}", file=sys.stderr)
        return 2
