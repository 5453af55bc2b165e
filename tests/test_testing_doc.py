"""docs/testing.md names real tests: each `FILE::test_name` it gives is a test of that file, and
each named outside "(slow: ...)" is not marked slow as a whole, so that `pytest -m "not slow"`
holds every rule of its table."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

TESTS = Path(__file__).parent
DOC = TESTS.parent / "docs" / "testing.md"
NAMED = re.compile(r"`((?:[\w]+/)*test_\w+\.py)::(test_\w+)`")


def slow_as_a_whole(path: str, name: str) -> bool:
    module = importlib.import_module("tests." + path.removesuffix(".py").replace("/", "."))
    marks = [*getattr(module, "pytestmark", [])]
    marks = marks if isinstance(marks, list) else [marks]
    marks += getattr(getattr(module, name), "pytestmark", [])
    return any(mark.name == "slow" for mark in marks)


def test_every_test_the_doc_names_exists_and_those_named_fast_are_fast():
    text = DOC.read_text()
    named = NAMED.findall(text)
    assert len(named) > 40
    for path, name in named:
        source = (TESTS / path).read_text()
        assert f"def {name}(" in source, f"docs/testing.md names {path}::{name}, which is not there"
    slow_only = {m for part in re.findall(r"\(slow: ([^)]*)\)", text) for m in NAMED.findall(part)}
    for path, name in set(named) - slow_only:
        assert not slow_as_a_whole(path, name), f"docs/testing.md holds a rule by {path}::{name}, marked slow"
    for path, name in slow_only:
        assert slow_as_a_whole(path, name), f"docs/testing.md says {path}::{name} is slow; it is not marked so"
