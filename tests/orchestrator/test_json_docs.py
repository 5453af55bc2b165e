"""Every command's --json output, and the files train writes, against docs/cli.md: every
documented field present with its documented type, no field left undocumented, and the
output a strict JSON parser accepts (no NaN, no Infinity)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from agent_worker.params import load
from protocol.seeds import world_seed
from protocol.session import free_loopback_endpoint
from tests.orchestrator.igrl_process import igrl

DOC = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
ROW = re.compile(r"^\| `([^`]+)` \| ([^|]+) \|")


def documented() -> dict[str, dict[str, str]]:
    """{section title: {path: type}} from the tables of docs/cli.md's JSON sections; a
    section that says it has "Every field of `igrl train --json`" has those too."""
    sections: dict[str, dict[str, str]] = {}
    for chunk in DOC.read_text().split("\n### ")[1:]:
        title, _, body = chunk.partition("\n")
        fields = dict(sections["igrl train --json"]) if "Every field of `igrl train --json`" in body else {}
        for line in body.splitlines():
            if (match := ROW.match(line)):
                fields[match.group(1)] = match.group(2).strip()
        sections[title.strip().strip("`")] = fields
    return sections


def strict_loads(text: str):
    def refuse(constant):
        raise AssertionError(f"{constant} in JSON output")
    return json.loads(text, parse_constant=refuse)


_SCALARS = {
    "integer": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "number": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool),
    "string": lambda v: isinstance(v, str),
    "boolean": lambda v: isinstance(v, bool),
    "null": lambda v: v is None,
    "object": lambda v: isinstance(v, dict),
    "absent": lambda v: False,  # the field may be left out
}
_ARRAYS = {"integers": "integer", "numbers": "number", "objects": "object", "strings": "string"}


def has_type(value, spec: str) -> bool:
    for alternative in spec.split(" or "):
        alternative = alternative.strip()
        if alternative in _SCALARS:
            ok = _SCALARS[alternative](value)
        elif (m := re.fullmatch(r"array of (\d+ )?(integers|numbers|objects|strings)", alternative)):
            size, kind = m.group(1), _ARRAYS[m.group(2)]
            ok = (isinstance(value, list) and all(_SCALARS[kind](v) for v in value)
                  and (size is None or len(value) == int(size)))
        else:
            raise AssertionError(f"docs/cli.md: unknown type {alternative!r}")
        if ok:
            return True
    return False


def tokens(path: str) -> list[str]:
    return [t for t in re.split(r"\.|(\[\])", path) if t]


def places(value, toks: list[str], where: str = ""):
    """(where, value) of every place a documented path names; MISSING where it is absent.
    Nothing under a null, nor under an empty array."""
    if not toks:
        yield where, value
        return
    head, rest = toks[0], toks[1:]
    if value is None:
        return
    if head == "[]":
        assert isinstance(value, list), f"{where or 'the output'} is not an array"
        for i, element in enumerate(value):
            yield from places(element, rest, f"{where}[{i}]")
        return
    assert isinstance(value, dict), f"{where or 'the output'} is not an object"
    if head not in value:
        yield f"{where}.{head}".lstrip("."), MISSING
        return
    yield from places(value[head], rest, f"{where}.{head}".lstrip("."))


MISSING = object()


def actual_paths(value, prefix: str, fields: dict[str, str]):
    """Every field path in the output, not descending into objects documented as free-form."""
    def free_form(path):
        return not any(p.startswith(path + ".") or p.startswith(path + "[]") for p in fields)

    if isinstance(value, dict):
        for key, v in value.items():
            path = f"{prefix}.{key}" if prefix else key
            yield path
            if not (isinstance(v, dict) and free_form(path)):
                yield from actual_paths(v, path, fields)
    elif isinstance(value, list):
        for element in value:
            if isinstance(element, (dict, list)):
                yield from actual_paths(element, f"{prefix}[]", fields)


def check_against_docs(output, section: str) -> None:
    fields = documented()[section]
    assert fields, f"docs/cli.md has no table for {section}"
    problems = []
    for path, spec in fields.items():
        for where, value in places(output, tokens(path)):
            if value is MISSING:  # the field, or an object it lies in: may that one be absent?
                missing = fields.get(re.sub(r"\[\d+\]", "[]", where), spec)
                if "absent" not in missing.split(" or "):
                    problems.append(f"{where}: documented, absent")
            elif not has_type(value, spec):
                problems.append(f"{where}: {value!r} is not {spec}")
    for path in set(actual_paths(output, "", fields)):
        if path not in fields:
            problems.append(f"{path}: in the output, not in docs/cli.md ({section})")
    assert not problems, "\n".join(problems)
    if "provenance" in fields and isinstance(output.get("provenance"), dict):  # one table for every document's
        check_against_docs(output["provenance"], "Provenance")


def run_json(*args) -> object:
    return strict_loads(igrl(*args, "--json").stdout)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("json")
    one_push = tmp / "one_push.map"
    one_push.write_text("......\n.YybB.\n......\n")
    curriculum = tmp / "c.toml"
    curriculum.write_text("[[experiment]]\nticks = 6\ntries = 10\nmap = '''\n......\n.YybB.\n......\n'''\n"
                          "[[experiment]]\nticks = 20\ntries = 3\nrandom = { width = 6, height = 6 }\n"
                          "agents = 4\n")
    return tmp, one_push, curriculum


def test_step_and_perceive(files):
    tmp, one_push, _ = files
    check_against_docs(run_json("step", one_push, "--actions", "E,W", "--seed", 3), "igrl step --json")
    check_against_docs(run_json("perceive", one_push), "igrl perceive --json")
    empty = tmp / "empty.map"
    empty.write_text("...\n...\n...\n")
    assert run_json("perceive", empty) == []
    check_against_docs(run_json("step", empty, "--actions", ""), "igrl step --json")


@pytest.mark.parametrize("batch", [1, 3])  # one world: the intervals are null
def test_train_its_curve_file_and_its_params(files, batch):
    tmp, _, curriculum = files
    out, curve = tmp / f"p{batch}.npz", tmp / f"curve{batch}.json"
    summary = run_json("train", "--curriculum", curriculum, "--batch", batch, "--window", 30, "--out", out,
                       "--curve-out", curve, "--quiet")
    check_against_docs(summary, "igrl train --json")
    assert strict_loads(curve.read_text()) == summary
    assert (summary["final_efficiency"]["ci95"] is None) == (batch == 1)
    check_against_docs(load(out).meta, "The parameter file's metadata")
    evaluated = run_json("evaluate", "--params", out, "--size", 6, "--series", 4, "--ticks", 20)
    check_against_docs(evaluated, "igrl evaluate --json")
    # The interval is over the replicas; with one replica, over the series that measure it.
    assert evaluated["replicas"] == min(batch, 4) and evaluated["efficiency"]["n"] == (4 if batch == 1 else batch)


def test_evaluate_random_and_one_series(files):
    for series in (1, 3):
        check_against_docs(run_json("evaluate", "--random", "--size", 5, "--series", series, "--ticks", 10),
                           "igrl evaluate --json")


def test_run_over_zenoh(files):
    tmp, _, _ = files
    summary = run_json("run", "--ticks", 100, "--try-ticks", 50, "--size", 5, "--out", tmp / "r.npz",
                       "--listen", free_loopback_endpoint(), "--run-id", "jsondocs", "--quiet", "--seed", 5,
                       "--world", 2, "--batch", 3)
    check_against_docs(summary, "igrl run --json")
    assert summary["runtime"] == "zenoh" and summary["ticks"] == 100 and summary["batch"] == 3
    # The multi-process mode derives world seeds as the batch does.
    assert summary["world_seeds"] == [world_seed(5, b) for b in (2, 3, 4)] and summary["first_world"] == 2


def test_the_checker_finds_what_it_is_for(files):
    """The checker itself: an undocumented field, a missing one, a wrong type, NaN."""
    _, one_push, _ = files
    good = run_json("step", one_push, "--actions", "E,W")
    for broken, complaint in (({**good, "extra": 1}, "extra: in the output"),
                              ({k: v for k, v in good.items() if k != "fusions"}, "fusions: documented, absent"),
                              ({**good, "fusions": 1.5}, "is not integer")):
        with pytest.raises(AssertionError, match=complaint):
            check_against_docs(broken, "igrl step --json")
    with pytest.raises(AssertionError, match="NaN"):
        strict_loads('{"mean": NaN}')
    with pytest.raises(AssertionError, match=r"agents\[0\]\.lineage: documented, absent"):
        check_against_docs({"agents": [{"id": 0, "colour": 0}]}, "The parameter file's metadata")


@pytest.mark.parametrize("name, extra", [("table2", ()), ("fig2", ()), ("fig4", ()),
                                         ("tune", ("--alphas", "0.3", "--betas", "0.8"))])
def test_experiments(tmp_path, name, extra):
    result = run_json("experiment", name, "--quick", "--quiet", "--out", tmp_path, *extra)
    check_against_docs(result, "igrl experiment NAME --json")
    assert strict_loads((tmp_path / "results.json").read_text()) == result


def test_an_experiments_shares_and_their_merge(tmp_path):
    shares = [tmp_path / "1", tmp_path / "2"]
    for k, folder in enumerate(shares, 1):
        check_against_docs(run_json("experiment", "fig2", "--quick", "--quiet", "--shard", f"{k}/2", "--out", folder),
                           "igrl experiment NAME --shard K/N --json")
    merged = run_json("experiment", "merge", *shares, "--quiet", "--out", tmp_path / "merged")
    check_against_docs(merged, "igrl experiment NAME --json")
