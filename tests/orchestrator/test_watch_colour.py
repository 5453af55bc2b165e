"""igrl watch --grid: ANSI colours on a terminal, plain letters otherwise, NO_COLOR and --color."""

import io
import re

import pytest

from orchestrator.cli import build_parser
from orchestrator.commands.services import coloured, wants_colour


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(("choice", "stream", "environ", "expected"), [
    ("auto", Terminal(), {}, True),
    ("auto", io.StringIO(), {}, False),  # a pipe or a file
    ("auto", Terminal(), {"NO_COLOR": "1"}, False),
    ("auto", Terminal(), {"NO_COLOR": ""}, True),  # no-color.org: set and not empty
    ("always", io.StringIO(), {"NO_COLOR": "1"}, True),  # the command line beats the environment
    ("never", Terminal(), {}, False),
])
def test_when_the_grid_is_coloured(choice, stream, environ, expected):
    assert wants_colour(choice, stream, environ) is expected


def test_the_options():
    watch = ["watch", "main", "--grid"]
    assert build_parser().parse_args(watch).color == "auto"
    assert build_parser().parse_args([*watch, "--no-color"]).color == "never"
    assert build_parser().parse_args([*watch, "--color", "always"]).color == "always"


def test_colours_go_around_the_letters():
    grid = ".Yy..\n.bB..\n"
    painted = coloured(grid)
    assert "\033[1;30;43mY\033[0m" in painted and "\033[1;33my\033[0m" in painted  # yellow agent, yellow cube
    assert "\033[1;97;44mB\033[0m" in painted and "\033[1;94mb\033[0m" in painted  # blue agent, blue cube
    assert re.sub(r"\033\[[0-9;]*m", "", painted) == grid  # the letters are all still there
