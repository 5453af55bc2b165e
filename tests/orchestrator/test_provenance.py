"""Which igrl made a result (protocol/provenance.py): `igrl --version`, and the `provenance`
of parameter files, of an experiment's results.json and of the CLI's JSON."""

from __future__ import annotations

import json
import os
import re
import subprocess
from importlib import metadata
from pathlib import Path

from agent_worker.params import load
from protocol import provenance
from tests.orchestrator.igrl_process import IGRL, igrl, igrl_json, towards_partner_tables

CHECKOUT = Path(__file__).resolve().parents[2]


def head() -> str:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=CHECKOUT, capture_output=True, text=True,
                          check=True).stdout.strip()


def test_version_names_igrl_its_commit_and_its_kernels():
    before = head()
    line = igrl("--version").stdout.strip()
    after = head()  # a commit landing meanwhile in this shared checkout: either is right
    match = re.fullmatch(r"igrl (\S+) \(commit ([0-9a-f]{7,})(-dirty)?, kernels: (compiled|pure-python)\)", line)
    assert match, line
    assert match.group(1) == metadata.version("igrl") and match.group(2) in (before, after)
    pure = subprocess.run([IGRL, "--version"], capture_output=True, text=True, check=True,
                          env={**os.environ, "IGRL_PURE_PYTHON": "1"}).stdout
    assert pure.strip().endswith("kernels: pure-python)")


def test_no_commit_outside_a_checkout(tmp_path, monkeypatch):
    monkeypatch.setattr(provenance, "SOURCE", tmp_path)
    provenance.commit.cache_clear()
    try:
        assert provenance.commit() is None
        assert provenance.describe() == f"igrl {provenance.version()} (kernels: {provenance.backend.active()})"
    finally:
        provenance.commit.cache_clear()


def test_a_params_file_and_the_train_json_say_which_igrl_wrote_them(tmp_path):
    out = tmp_path / "p.npz"
    summary = igrl_json("train", "--ticks", 40, "--try-ticks", 20, "--size", 5, "--out", out, "--quiet")
    written = load(out).meta["provenance"]
    assert written == summary["provenance"]
    assert set(written) == {"igrl", "commit", "backend"} and written["igrl"] == metadata.version("igrl")
    assert written["backend"] == provenance.backend.active()


def test_a_params_file_without_provenance_still_loads_and_plays(tmp_path):
    older = towards_partner_tables(tmp_path / "older.npz")  # metadata as igrl wrote it before provenance
    assert "provenance" not in load(older).meta
    measured = igrl_json("evaluate", "--params", older, "--size", 5, "--series", 2, "--ticks", 20, "--quiet")
    assert measured["provenance"]["igrl"] == metadata.version("igrl")


def test_an_experiments_results_say_which_igrl_ran_it(tmp_path):
    igrl("experiment", "tune", "--quick", "--quiet", "--alphas", "0.3", "--betas", "0.8", "--out", tmp_path)
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["provenance"]["igrl"] == metadata.version("igrl")
    assert results["provenance"]["backend"] == provenance.backend.active()
