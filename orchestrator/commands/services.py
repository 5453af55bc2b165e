"""`igrl world`, `igrl worker` (the two services by hand), `igrl attach` (one more agent
into a run that is going) and `igrl watch` (a run live in the terminal)."""

from __future__ import annotations

import argparse
import os
import queue
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TextIO

import numpy as np

from agent_worker import command as worker_command
from agent_worker.params import PolicyTables, save
from agent_worker.worker import run_worker
from protocol import messages as m
from protocol import secret as run_secret
from protocol import tls
from protocol.arguments import endpoint, float_in, int_in, run_id
from protocol.keys import Keys
from protocol.session import DEFAULT_ENDPOINT, ask, default_listen, open_session, token_present
from world_service import command as world_command

from ..checks import UsageError
from ..zenoh_runtime import RuntimeFailure


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("world", formatter_class=formatter, help="the world service alone (python -m world_service)")
    world_command.add_arguments(p)
    p.set_defaults(handler=world_command.run)

    p = sub.add_parser("worker", formatter_class=formatter, help="one agent worker (python -m agent_worker)")
    worker_command.add_arguments(p)
    p.set_defaults(handler=worker_command.run)

    p = sub.add_parser("attach", formatter_class=formatter,
                       help="one more agent into a run that is going, in this process")
    add_run(p)
    worker_command.add_arguments(p, with_run=False)
    p.add_argument("--copy-from", type=int_in(0), metavar="AGENT",
                   help="start from the current table of this live agent of the run")
    p.set_defaults(handler=attach)

    p = sub.add_parser("watch", formatter_class=formatter, help="a run live: metrics, events and the grid")
    add_run(p)
    p.add_argument("--connect", type=endpoint, action="append", metavar="ENDPOINT",
                   help=f"the world's endpoint (default {DEFAULT_ENDPOINT})")
    p.add_argument("--secret-file", metavar="PATH", help=run_secret.SECRET_FILE_HELP)
    tls.add_arguments(p)
    p.add_argument("--grid", action="store_true", help="also show the grid (switches the world's view stream on)")
    p.add_argument("--color", choices=("auto", "always", "never"), default="auto",
                   help="colour the grid's agents and cubes: auto when standard output is a terminal and NO_COLOR "
                        "is not set")
    p.add_argument("--no-color", dest="color", action="store_const", const="never", help="the same as --color never")
    p.add_argument("--seconds", type=float_in(0.1, 1e7), default=None, help="stop after this long (default: Ctrl-C)")
    p.add_argument("--once", action="store_true", help="print the next metrics and exit")
    p.set_defaults(handler=watch)


def add_run(p: argparse.ArgumentParser) -> None:
    """The run's id, RUN or --run RUN (as igrl world, worker and run take it)."""
    p.add_argument("run_id", metavar="RUN", nargs="?", type=run_id,
                   help="the run's id (igrl run --run-id); --run RUN says the same")
    p.add_argument("--run", dest="run_option", type=run_id, help=argparse.SUPPRESS)


def run_of(args: argparse.Namespace) -> str:
    if args.run_id and args.run_option and args.run_id != args.run_option:
        raise UsageError(f"two run ids, {args.run_id} and --run {args.run_option}: give one")
    if not (args.run_id or args.run_option):
        raise UsageError("the run's id is required: RUN, or --run RUN")
    return args.run_id or args.run_option


def attach(args: argparse.Namespace) -> int:
    args.run = args.run_id = run_of(args)
    run_secret.use_file(args.secret_file)
    tls.use_files(args)
    if args.copy_from is not None:
        if args.params:
            raise UsageError("give at most one of --params and --copy-from")
        theta, source = copied_policy(args)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "start.npz"
            save(path, PolicyTables(theta[:, None], [args.colour], {}))  # replica b: world b's table
            args.params, args.params_agent = str(path), 0
            args.lineage = {**source, **args.lineage}
            config = worker_command.config_from(args)
    else:
        config = worker_command.config_from(args)
    return run_worker(config, "igrl attach")


def copied_policy(args: argparse.Namespace) -> tuple[np.ndarray, dict]:
    """The current tables of a live agent, one per world, asked from its worker's policy queryable."""
    keys = Keys(args.run)
    with open_session(args.listen or default_listen(), args.connect or [DEFAULT_ENDPOINT]) as session:
        answer = ask(session, keys.policy(args.copy_from), m.encode(m.PolicyGet()), 10.0)
        if answer is not None:
            reply = m.decode(answer, m.Policy, m.Failed)
            if isinstance(reply, m.Failed):
                raise UsageError(f"agent {args.copy_from} of run {args.run} refused: {reply.reason}")
            return reply.tables(), {"cloned_from": args.copy_from, "run": args.run, "at_tick": reply.tick,
                           "parent_lineage": reply.lineage}
    raise UsageError(f"no agent {args.copy_from} answered in run {args.run} at "
                     f"{', '.join(args.connect or [DEFAULT_ENDPOINT])}{run_secret.hint()}")


def watch(args: argparse.Namespace) -> int:
    run = run_of(args)
    run_secret.use_file(args.secret_file)
    tls.use_files(args)
    keys = Keys(run)
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    with open_session(default_listen(), args.connect or [DEFAULT_ENDPOINT]) as session:
        _await_world(session, keys, args.connect or [DEFAULT_ENDPOINT])
        subscriptions = [session.declare_subscriber(k, inbox.put) for k in (keys.metrics, keys.events)]
        if args.grid:
            subscriptions.append(session.declare_subscriber(keys.view, inbox.put))
            _control(session, keys, "view", on=True)
        due = None if args.seconds is None else time.monotonic() + args.seconds
        grid, shown = "", 0.0
        paint = wants_colour(args.color, sys.stdout, os.environ)
        try:
            while due is None or time.monotonic() < due:
                try:
                    sample = inbox.get(timeout=0.5)
                except queue.Empty:
                    continue
                message = m.decode(sample.payload.to_bytes(), m.Metrics, m.Event, m.View)
                if isinstance(message, m.View):
                    grid = coloured(message.map) if paint else message.map
                    if time.monotonic() - shown > 0.2:
                        sys.stdout.write("\033[H\033[J" + grid if sys.stdout.isatty() else grid + "\n")
                        shown = time.monotonic()
                elif isinstance(message, m.Event):
                    print(f"tick {message.tick}: agent {message.agent} ({m.COLOURS[message.colour]}) {message.kind}"
                          + (f": {message.reason}" if message.reason else ""))
                else:
                    efficiency = "-" if message.efficiency is None else f"{message.efficiency:.1f}"
                    rejected = sum(message.rejections.values())
                    print(f"tick {message.tick}: {message.ticks_per_second:,.0f} ticks/s, {message.agents} agents, "
                          f"{message.fusions} fusions, {efficiency} fusions/1000 ticks (last 1000), "
                          f"{message.missed} missed deadlines, {rejected} messages rejected", flush=True)
                    if args.once:
                        break
        except KeyboardInterrupt:
            pass
        finally:
            if args.grid:
                _control(session, keys, "view", on=False)
            for s in subscriptions:
                s.undeclare()
    return 0


# The grid's letters on a terminal: agents on a background of their colour, cubes in their colour.
ANSI_CELLS = str.maketrans({"Y": "\033[1;30;43mY\033[0m", "B": "\033[1;97;44mB\033[0m",
                            "y": "\033[1;33my\033[0m", "b": "\033[1;94mb\033[0m"})


def wants_colour(choice: str, stream: TextIO, environ: Mapping[str, str]) -> bool:
    """--color always or never, or auto: colour on a terminal unless NO_COLOR is set (https://no-color.org)."""
    if choice != "auto":
        return choice == "always"
    return stream.isatty() and not environ.get("NO_COLOR")


def coloured(grid: str) -> str:
    """A map text with ANSI colours around its agents and cubes; the letters stay."""
    return grid.translate(ANSI_CELLS)


def _await_world(session, keys: Keys, endpoints: list[str], timeout: float = 5.0) -> None:
    """RuntimeFailure unless the run's world is up (its liveliness token) within `timeout`."""
    if token_present(session, keys.world_alive, timeout):
        return
    raise RuntimeFailure(f"no world of run {keys.run!r} answered at {', '.join(endpoints)} within {timeout:g} s "
                         f"(is the run going, and is that its endpoint?){run_secret.hint()}")


def _control(session, keys: Keys, op: str, **args) -> None:
    ask(session, keys.control, m.encode(m.Control(op, args)), 5.0)
