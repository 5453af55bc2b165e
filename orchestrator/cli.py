"""The `igrl` command line: parsing and dispatch only; each family of subcommands lives
in `orchestrator.commands`.  A user's mistake ends in one line on standard error and exit
status 2, before any work; an interrupted run in a checkpoint and status 130."""

from __future__ import annotations

import argparse
import sys

from agent_worker.params import OutputPathError, ParamsFileError
from agent_worker.worker import WorkerError
from world_service.maps import MapError

from .checks import UsageError
from .commands import evaluate, experiment, inspect, services, train
from .curriculum import CurriculumError

EXIT_USAGE = 2
EXIT_RUNTIME = 1


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help with every default shown (none for flags and options without one)."""

    def _get_help_string(self, action):
        if action.default in (None, False, argparse.SUPPRESS) or "%(default)" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="igrl", formatter_class=_Formatter,
                                     description="Multi-agent systems by incremental gradient RL (docs/cli.md).")
    sub = parser.add_subparsers(dest="command", required=True)
    for family in (inspect, train, evaluate, experiment, services):
        family.add_parsers(sub, _Formatter)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status = args.run(args)
    except (UsageError, MapError, CurriculumError, ParamsFileError, OutputPathError, ValueError) as error:
        print(f"igrl {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except WorkerError as error:
        print(f"igrl {args.command}: error: {error}", file=sys.stderr)
        return EXIT_RUNTIME
    except KeyboardInterrupt:
        print(f"igrl {args.command}: interrupted", file=sys.stderr)
        return 130
    return status or 0


if __name__ == "__main__":
    sys.exit(main())
