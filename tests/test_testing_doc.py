"""docs/testing.md names real tests: each `FILE::test_name` it gives is a test of that file; those
it names as slow (in "(slow: ...)" or in the first column of its table of slow tests) are marked
slow, as a whole or in a parametrization, and every other is not marked slow as a whole, so that
`pytest -m "not slow"` holds every rule the doc lists."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

TESTS = Path(__file__).parent
DOC = TESTS.parent / "docs" / "testing.md"
NAMED = re.compile(r"`((?:[\w]+/)*test_\w+\.py)::(test_\w+)`")
SLOW_TABLE = "| slow test | held fast by |"


def marks_of(thing) -> list:
    marks = getattr(thing, "pytestmark", [])
    return marks if isinstance(marks, list) else [marks]


def slowness(path: str, name: str) -> tuple[bool, bool]:
    """(marked slow as a whole, some parametrization marked slow)."""
    module = importlib.import_module("tests." + path.removesuffix(".py").replace("/", "."))
    marks = marks_of(module) + marks_of(getattr(module, name))
    whole = any(mark.name == "slow" for mark in marks)
    params = [p for mark in marks if mark.name == "parametrize" for p in mark.args[1]]
    return whole, any(m.name == "slow" for p in params for m in getattr(p, "marks", ()))


def split(text: str) -> tuple[set, set]:
    """The tests the doc names as slow (in "(slow: ...)" or in the first column of its table of
    slow tests), and those it names anywhere else."""
    slow = {m for part in re.findall(r"\(slow: ([^)]*)\)", text) for m in NAMED.findall(part)}
    rest = re.sub(r"\(slow: [^)]*\)", "", text)
    head, table = rest.split(SLOW_TABLE, 1)
    rows, tail = table.split("\n\n", 1)
    kept = []
    for row in rows.splitlines()[2:]:
        first, _, others = row.partition(" | ")
        slow |= set(NAMED.findall(first))
        kept.append(others)
    return slow, set(NAMED.findall("\n".join([head, *kept, tail])))


def test_every_test_the_doc_names_exists_and_is_as_slow_as_it_says():
    text = DOC.read_text()
    slow, held = split(text)
    assert len(held) > 40 and slow
    for path, name in slow | held:
        assert f"def {name}(" in (TESTS / path).read_text(), f"docs/testing.md names {path}::{name}: not there"
    for path, name in slow:
        assert any(slowness(path, name)), f"docs/testing.md says {path}::{name} is slow; it is not marked so"
    for path, name in held:
        assert not slowness(path, name)[0], f"docs/testing.md holds a rule by {path}::{name}, marked slow"
