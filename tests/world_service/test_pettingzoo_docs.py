"""The examples of docs/pettingzoo.md run as written, and the README shows the first one."""

import re
from pathlib import Path

import pytest

pytest.importorskip("pettingzoo")

ROOT = Path(__file__).resolve().parents[2]


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_the_random_agents_example_runs(capsys):
    exec(python_blocks(ROOT / "docs" / "pettingzoo.md")[0], {})
    assert re.search(r"\d+ fusions in 1000 ticks", capsys.readouterr().out)


def test_the_trainer_example_runs():
    pytest.importorskip("supersuit")
    namespace = {}
    first, second = python_blocks(ROOT / "docs" / "pettingzoo.md")[:2]
    exec(first, namespace)
    exec(second, namespace)
    assert namespace["observations"].shape == (32, 5)


def test_the_readme_shows_the_example():
    assert python_blocks(ROOT / "docs" / "pettingzoo.md")[0] in python_blocks(ROOT / "README.md")
