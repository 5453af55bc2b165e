"""The `igrl` command line: parsing and dispatch only; each family of subcommands lives
in `orchestrator.commands`.  A user's mistake ends in one line on standard error and exit
status 2, before any work; an interrupted run in a checkpoint and status 130; a failure of
the machinery (a process of a run, a disk that fills up) in one line and status 1."""

from __future__ import annotations

import argparse
import os
import sys

from agent_worker.params import OutputPathError, ParamsFileError
from agent_worker.worker import WorkerError
from protocol.provenance import describe
from world_service.maps import MapError

from .checks import UsageError
from .commands import evaluate, experiment, inspect, replay, services, train
from .commands.common import EXIT_INTERRUPTED, EXIT_RUNTIME, EXIT_USAGE
from .curriculum import CurriculumError
from .zenoh_runtime import RuntimeFailure


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help with every default shown (none for flags and options without one)."""

    def _get_help_string(self, action):
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS or "default" in (action.help or ""):
            return action.help  # no default, or one the help states itself
        return super()._get_help_string(action)


class _Version(argparse.Action):
    """--version, worked out only when asked (it runs git and loads the kernels)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(describe())
        parser.exit()


class _Parser(argparse.ArgumentParser):
    """Refusals on one line: `igrl train: error: argument --ticks: ...; see igrl train --help`."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None):
        """Arguments no parser knew are refused by the subcommand's parser, which names itself."""
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:
            command = getattr(namespace, "command", None)
            subparsers = self._subparsers._group_actions[0].choices if self._subparsers else {}
            (subparsers.get(command) or self).error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="igrl", formatter_class=_Formatter,
                     description="Multi-agent systems by incremental gradient RL (docs/cli.md).")
    parser.add_argument("--version", action=_Version,
                        help="print igrl's version, the commit of its checkout and which kernels run, and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for family in (inspect, train, replay, evaluate, experiment, services):
        family.add_parsers(sub, _Formatter)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = args.handler(args)
    except (UsageError, MapError, CurriculumError, ParamsFileError, OutputPathError, ValueError) as error:
        print(f"igrl {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except (WorkerError, RuntimeFailure) as error:  # a process of a run failed, or did not answer
        print(f"igrl {args.command}: error: {error}", file=sys.stderr)
        return EXIT_RUNTIME
    except BrokenPipeError:  # the reader went away (`igrl perceive ... | head`): nothing more to say
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as error:  # the machine refused something checked before (a disk filled up)
        where = f" {error.filename}" if error.filename else ""
        print(f"igrl {args.command}: error:{where} {error.strerror or error}", file=sys.stderr)
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        print(f"igrl {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return status or 0


if __name__ == "__main__":
    sys.exit(main())
