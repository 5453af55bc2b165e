"""docs/api.md's examples, run in order in one namespace as a reader would paste them (the
`run` example starts real processes over zenoh on loopback), and its tables of fields held
against the configs' defaults."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from orchestrator import api

DOC = Path(__file__).parents[2] / "docs" / "api.md"


def test_every_example_of_the_api_doc_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) >= 6
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"docs/api.md, example {i + 1}", "exec"), namespace)
    printed = capsys.readouterr().out
    assert "True runs/raw/params.npz" in printed and (tmp_path / "runs" / "copy" / "params.npz").is_file()
    assert "runs/zenoh/params.npz.run" in printed
    assert (tmp_path / "runs" / "api-fig2" / "results.json").is_file() and "[(0.8, " in printed


def documented_defaults(heading: str) -> dict[str, str]:
    section = DOC.read_text().split(f"### `{heading}`", 1)[1].split("\n### ", 1)[0]
    rows = {}
    for names, default in re.findall(r"^\| ((?:`\w+`(?:, )?)+) \| ([^|]*) \|", section, re.M):
        names = re.findall(r"`(\w+)`", names)
        values = [v.strip().strip("`") for v in (default.split(",") if len(names) > 1 else [default])]
        values = values if default.strip() else []
        for j, name in enumerate(names):
            rows[name] = values[j] if j < len(values) else None
    return rows


def test_the_documented_fields_and_defaults_are_the_configs():
    for config in (api.TrainConfig, api.ZenohConfig, api.EvaluateConfig, api.ExperimentConfig):
        documented = documented_defaults(config.__name__)
        fields = {f.name: f for f in dataclasses.fields(config)}
        assert set(documented) == set(fields), config.__name__
        for name, text in documented.items():
            f = fields[name]
            if text is None or f.default is dataclasses.MISSING:
                continue  # "as for TrainConfig", or a default made by a factory (Rules())
            assert eval(text) == f.default, (config.__name__, name, text, f.default)
