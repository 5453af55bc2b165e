"""Experiments over several processes, in shares and after a stop (issue 15, point 1), as a user
runs them: `igrl experiment ... --jobs 2`, `--shard K/N` then `igrl experiment merge`, and a
run interrupted or with a process of its pool killed, then the same command again.  Each ends
with exactly the numbers of the same experiment played in one process, one unit after another."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator import experiments as ex
from orchestrator.checks import UsageError
from orchestrator.experiment_run import ExperimentConfig
from orchestrator.sweep import Share, settings_json, settings_of, share_of

IGRL = Path(sys.executable).with_name("igrl")
SEEDS = "1-3"
NUMBERS = ("cells", "points", "rows")


def igrl(*args, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(IGRL), *map(str, args)], capture_output=True, text=True, timeout=600)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def numbers(folder: Path) -> dict:
    result = json.loads((folder / "results.json").read_text())
    return {k: result[k] for k in NUMBERS if k in result}


@pytest.fixture(scope="module")
def one_process(tmp_path_factory) -> dict:
    """table2 --quick over three seeds, one unit after another in one process."""
    folder = tmp_path_factory.mktemp("one") / "table2"
    igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", "1", "--quiet", "--out", folder)
    return numbers(folder)


def test_two_jobs_give_the_numbers_of_one_and_say_how_far_they_are(one_process, tmp_path):
    proc = igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", "2", "--out", tmp_path / "t")
    assert numbers(tmp_path / "t") == one_process
    assert "9 units on 2 processes" in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "% of the work" in line]
    assert len(lines) == 9 and lines[-1].startswith("table2: 9/9 units, 100% of the work, 0 s left")


@pytest.mark.slow  # held fast by test_two_jobs_give_the_numbers_of_one_and_say_how_far_they_are (every unit is
# played by the same function of its key, tests/orchestrator/test_experiment_values.py)
@pytest.mark.parametrize("name", ["fig4", "tune"])
def test_curves_and_the_grid_over_two_jobs_equal_one(name, tmp_path):
    tune = ("--alphas", "0.3,1", "--betas", "0.8") if name == "tune" else ()
    for jobs in ("1", "2"):
        igrl("experiment", name, "--quick", "--seeds", "1,2", "--jobs", jobs, "--quiet", *tune, "--out",
             tmp_path / jobs)
    assert numbers(tmp_path / "1") == numbers(tmp_path / "2")


def test_shares_merged_equal_one_run(one_process, tmp_path):
    shares = [tmp_path / f"share{k}" for k in (1, 2, 3)]
    for k, folder in enumerate(shares, 1):
        proc = igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--shard", f"{k}/3", "--jobs", "1",
                    "--out", folder)
        assert f"share {k}/3 done" in proc.stdout and not (folder / "results.json").exists()
    igrl("experiment", "merge", *shares, "--out", tmp_path / "merged", "--quiet")
    assert numbers(tmp_path / "merged") == one_process
    merged = json.loads((tmp_path / "merged" / "results.json").read_text())
    assert merged["merged_from"] == [str(s) for s in shares] and merged["figures"]
    for name in ("summary.txt", "results.csv", "command.txt", "seeds.json", "curriculum.toml", "table2.png"):
        assert (tmp_path / "merged" / name).stat().st_size > 0, name
    joined = (tmp_path / "merged" / "units.jsonl").read_text().splitlines()  # a units file of its own: the
    shared = [(s / "units.jsonl").read_text().splitlines() for s in shares]  # header, then every unit
    assert json.loads(joined[0])["experiment"] == "table2" and len(joined) == 1 + sum(len(u) - 1 for u in shared)
    written = (tmp_path / "merged" / "results.json").read_bytes()
    over = igrl("experiment", "merge", *shares, "--out", tmp_path / "merged", check=False)  # finished results there
    assert over.returncode == 2 and "holds the results of an earlier run" in over.stderr
    assert (tmp_path / "merged" / "results.json").read_bytes() == written

    missing = igrl("experiment", "merge", *shares[:2], "--out", tmp_path / "partial", check=False)
    assert missing.returncode == 2 and "is a share missing" in missing.stderr
    (tmp_path / "short").mkdir()  # the last share without its last unit: one unit in none of the folders
    lines = (shares[2] / "units.jsonl").read_text().splitlines()
    (tmp_path / "short" / "units.jsonl").write_text("\n".join(lines[:-1]) + "\n")
    one_short = igrl("experiment", "merge", *shares[:2], tmp_path / "short", "--out", tmp_path / "one", check=False)
    assert one_short.returncode == 2 and "merge: 1 units are in none of the folders" in one_short.stderr
    other = tmp_path / "other"
    igrl("experiment", "table2", "--quick", "--seeds", "1", "--shard", "1/3", "--out", other)
    mixed = igrl("experiment", "merge", *shares, other, "--out", tmp_path / "mixed", check=False)
    assert mixed.returncode == 2 and "other settings" in mixed.stderr

    # A unit held by two folders with other numbers (other code, another backend) is refused.
    lines = (shares[0] / "units.jsonl").read_text().splitlines()
    entry = json.loads(lines[1])
    entry["piece"] = {**entry["piece"], "tampered": True}
    (tmp_path / "again").mkdir()
    (tmp_path / "again" / "units.jsonl").write_text("\n".join([lines[0], json.dumps(entry)]) + "\n")
    differing = igrl("experiment", "merge", *shares, tmp_path / "again", "--out", tmp_path / "differing", check=False)
    assert differing.returncode == 2 and f"unit {entry['key']} differs between the folders" in differing.stderr


def test_a_shares_default_folder_names_its_share_and_the_count():
    share = ExperimentConfig("table2", (1,), quick=True, share=Share(2, 5))
    assert share.folder() == Path("runs/experiments/table2-quick-share-2-of-5")
    assert ExperimentConfig("fig2", (1,)).folder() == Path("runs/experiments/fig2")


def test_every_unit_falls_in_exactly_one_share_and_shares_weigh_alike():
    settings = ExperimentConfig("table2", (1, 2, 3, 4)).settings()
    units = ex.units(settings)
    for count in (1, 2, 3, 7, len(units), len(units) + 2):
        shares = [share_of(units, Share(k, count)) for k in range(1, count + 1)]
        keys = [u.key for share in shares for u in share]
        assert sorted(keys) == sorted(u.key for u in units)
        loads = [sum(u.cost for u in share) for share in shares]
        biggest = max(u.cost for u in units)
        assert max(loads) - min(loads) <= biggest  # greedy, costliest first: within one unit of each other
        assert shares == [share_of(units, Share(k, count)) for k in range(1, count + 1)]  # the same on every host



def test_shares_are_dealt_costliest_first_each_to_the_least_loaded():
    """The documented split: costliest first, each unit to the share with the least work so far
    (ties to the lowest share), every share listing its units in the experiment's order."""
    units = [ex.Unit((i,), cost, f"u{i}") for i, cost in enumerate([3, 5, 3, 4, 3])]
    # 5 to share 1; 4 to 2; the three 3s, in order, to 2 (4 < 5), 1 (5 < 7) and 2 (7 < 8)
    assert [[u.key for u in share_of(units, Share(k, 2))] for k in (1, 2)] == [[(1,), (2,)], [(0,), (3,), (4,)]]

def stopped(folder: Path, jobs: str, units: int, stop) -> tuple[int, str, list[int]]:
    """table2 --quick over SEEDS with `jobs`, and `stop(process, its children)` once `units`
    units are done: its status, its standard error and the children it had."""
    proc = subprocess.Popen([str(IGRL), "experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", jobs,
                             "--out", str(folder)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_units(folder, proc, units)
        pool = children(proc.pid)
        stop(proc, pool)
        _, err = proc.communicate(timeout=60)
        return proc.returncode, err, pool
    finally:
        proc.kill()
        proc.wait()


def wait_for_units(folder: Path, proc: subprocess.Popen, n: int) -> None:
    """Until `n` units are in the folder's units file."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        path = folder / "units.jsonl"
        if path.exists() and len(path.read_text().splitlines()) > n:
            return
        time.sleep(0.02)
    raise AssertionError(f"no {n} units: {proc.poll()} {proc.stderr.read() if proc.poll() is not None else ''}")


def children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()
    return [int(p) for p in found]


def gone(pids: list[int]) -> bool:
    """Whether the processes have exited, given a few seconds (the pool's resource tracker
    exits once it sees its parent gone)."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        if not any(Path(f"/proc/{p}").exists() for p in pids):
            return True
        time.sleep(0.05)
    return False


def test_an_interrupted_experiment_goes_on_from_its_finished_units(one_process, tmp_path):
    folder = tmp_path / "t"
    status, err, pool = stopped(folder, "2", 1, lambda proc, _: proc.send_signal(signal.SIGINT))
    assert status == 130 and "Traceback" not in err, err
    assert "the same command goes on from them" in err
    assert pool and gone(pool)  # the pool went with it
    done = len((folder / "units.jsonl").read_text().splitlines()) - 1
    assert 1 <= done < 9 and not (folder / "results.json").exists()
    again = igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", "2", "--out", folder)
    assert f"{done} of 9 units were done by an earlier run; playing the {9 - done} left" in again.stderr
    assert len((folder / "units.jsonl").read_text().splitlines()) == 1 + 9  # its header, each unit once
    assert numbers(folder) == one_process


def test_a_killed_process_of_the_pool_stops_the_run_in_one_line_and_loses_nothing(one_process, tmp_path):
    folder = tmp_path / "t"
    # a process of the pool, not the resource tracker, which starts first
    status, err, pool = stopped(folder, "2", 1, lambda _, pool: os.kill(max(pool), signal.SIGKILL))
    assert status == 1 and "Traceback" not in err, err
    assert gone(pool)
    (line,) = [x for x in err.splitlines() if "error" in x]
    assert "a process of the experiment's pool died" in line and "run the same command again" in line
    igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", "2", "--quiet", "--out", folder)
    assert numbers(folder) == one_process


def test_a_unit_cut_short_by_a_kill_is_played_again(one_process, tmp_path):
    folder = tmp_path / "t"
    status, _, _ = stopped(folder, "1", 2, lambda proc, _: proc.kill())
    assert status == -signal.SIGKILL
    units = folder / "units.jsonl"
    text = units.read_text()
    units.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 1] + text.splitlines()[-1][:40])  # half a line
    igrl("experiment", "table2", "--quick", "--seeds", SEEDS, "--jobs", "1", "--quiet", "--out", folder)
    assert numbers(folder) == one_process


def test_a_folder_of_another_experiment_is_refused(tmp_path):
    igrl("experiment", "table2", "--quick", "--seeds", "1", "--shard", "1/2", "--out", tmp_path / "t")
    proc = igrl("experiment", "table2", "--quick", "--seeds", "2", "--shard", "1/2", "--out", tmp_path / "t",
                check=False)
    assert proc.returncode == 2 and "holds units of another experiment or share" in proc.stderr
    proc = igrl("experiment", "table2", "--quick", "--seeds", "1", "--shard", "2/2", "--out", tmp_path / "t",
                check=False)  # the same experiment, another share
    assert proc.returncode == 2 and "holds units of another experiment or share" in proc.stderr


def test_tensorboard_scalars_of_an_experiment_are_its_results(tmp_path):
    """--tensorboard DIR: a TensorBoard run per line of the figure, its `efficiency` the result's
    means, read back from the event files (fig3: step = tick; table2: step = agents); with
    --shard, refused (a share has no results): merge writes them."""
    from tests.orchestrator.event_files import scalars

    igrl("experiment", "fig3", "--quick", "--quiet", "--out", tmp_path / "fig3", "--tensorboard", tmp_path / "tb3")
    result = json.loads((tmp_path / "fig3" / "results.json").read_text())
    for label in {p["curve"] for p in result["points"]}:
        expected = [(p["tick"], p["mean"]) for p in result["points"] if p["curve"] == label]
        got = scalars(tmp_path / "tb3" / label)["efficiency"]
        assert [s for s, _ in got] == [s for s, _ in expected]
        assert [v for _, v in got] == pytest.approx([v for _, v in expected], rel=1e-6)  # float32 in the file

    shares = [tmp_path / "s1", tmp_path / "s2"]
    refused = igrl("experiment", "table2", "--quick", "--shard", "1/2", "--out", shares[0], "--tensorboard",
                   tmp_path / "tb", check=False)
    assert refused.returncode == 2 and "give --tensorboard to igrl experiment merge" in refused.stderr
    for k, folder in enumerate(shares, 1):
        igrl("experiment", "table2", "--quick", "--quiet", "--shard", f"{k}/2", "--out", folder)
    igrl("experiment", "merge", *shares, "--quiet", "--out", tmp_path / "merged", "--tensorboard", tmp_path / "tb")
    cells = json.loads((tmp_path / "merged" / "results.json").read_text())["cells"]
    for cell in cells:
        got = dict(scalars(tmp_path / "tb" / cell["grid"] / f"{cell['cubes']} cubes")["efficiency"])
        assert got[cell["agents"]] == pytest.approx(cell["mean"], rel=1e-6)


def test_an_experiments_settings_read_back_from_its_units_file_are_its_own():
    """What a units file holds is what `--out` goes on from and `merge` joins: tune's grid of
    alphas and betas included, each where it was."""
    settings = ex.Settings("tune", (1, 2), ex.QUICK, (0.1, 0.3), (0.5, 0.8, 0.9), True, False)
    assert settings_of(settings_json(settings), "units.jsonl") == settings
    with pytest.raises(UsageError, match="units.jsonl: not an experiment's settings"):
        settings_of({**settings_json(settings), "scale": {}}, "units.jsonl")
