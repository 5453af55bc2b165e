"""What several subcommands share: reading maps, writing output, the shared options."""

from __future__ import annotations

import argparse
import json
import sys

from protocol.arguments import float_in, int_in
from world_service.command import add_rules_arguments, rules_from
from world_service.maps import MapError, WorldMap, parse_map

from ..checks import DEFAULT_MEMORY_LIMIT_GB, MAX_GRID_CELLS, MAX_GRID_SIDE, check_grid, finite_json, read_text

__all__ = ["add_rules_arguments", "rules_from", "read_map", "emit", "add_seed", "plural", "add_population",
           "add_memory_limit", "grid_of", "EXIT_RUNTIME", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_RUNTIME = 1  # the exit statuses of docs/cli.md
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


def read_map(source: str) -> WorldMap:
    """A map file ('-': standard input); every failure names the file and the place."""
    if source == "-":
        return parse_map(sys.stdin.read(), "<stdin>")
    text = read_text(source, "map file", MapError, ": lines of . Y B y b")
    rows = [line.rstrip(" \t\r") for line in text.splitlines()]
    rows = [line for line in rows if line]
    width, height = max((len(line) for line in rows), default=0), len(rows)
    if width > MAX_GRID_SIDE or height > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:
        check_grid(width, height, source)  # refused before parsing, which would take long
    return parse_map(text, source)


def emit(args: argparse.Namespace, data, text: str) -> None:
    """JSON (never NaN or Infinity) with --json, else the text."""
    print(json.dumps(finite_json(data), indent=2, allow_nan=False) if args.json else text)


def add_seed(parser: argparse.ArgumentParser, what: str = "run seed", default: int = 0) -> None:
    parser.add_argument("--seed", type=int_in(0, 2**64 - 1), default=default,
                        help=f"{what}; world b of a batch plays the world seed key(seed, WORLD, b) "
                             "(protocol/seeds.py)")


def plural(n: int, word: str) -> str:
    """'1 world', '32 worlds'."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def add_population(parser: argparse.ArgumentParser, width: int, height: int) -> None:
    group = parser.add_argument_group("grid and group")
    group.add_argument("--size", type=int_in(3), help="a square grid of this side (sets --width and --height)")
    group.add_argument("--width", type=int_in(3), default=width, help="grid width")
    group.add_argument("--height", type=int_in(3), default=height, help="grid height")
    group.add_argument("--agents", type=int_in(1), default=2,
                       help="agents, alternating yellow, blue, yellow...: half of each colour, one more yellow when "
                            "odd (a curriculum with maps brings its own)")
    group.add_argument("--cubes", type=int_in(0), default=2,
                       help="cubes, alternating yellow, blue like the agents (a curriculum with maps brings its own)")


def add_memory_limit(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--max-memory", type=float_in(0.01, 1e6), default=DEFAULT_MEMORY_LIMIT_GB, metavar="GB",
                        help="refuse runs estimated to need more memory than this")


def grid_of(args: argparse.Namespace) -> tuple[int, int]:
    if getattr(args, "size", None) is not None:
        args.width = args.height = args.size
        check_grid(args.width, args.height, f"--size {args.size}")
    check_grid(args.width, args.height, f"--width {args.width} --height {args.height}")
    return args.width, args.height
