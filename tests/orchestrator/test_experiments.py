"""The paper's experiments in their quick settings, as a user runs them: the numbers they
measure (random near zero, learned well above it, incremental above raw), not only that they ran."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.experiment_run import write_scalars
from tests.orchestrator.event_files import scalars

IGRL = Path(sys.executable).with_name("igrl")


def experiment(name, folder, *extra):
    proc = subprocess.run([str(IGRL), "experiment", name, "--quick", "--json", "--quiet", "--out", str(folder),
                           *extra], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    for name_ in ("command.txt", "seeds.json", "curriculum.toml", "results.json", "results.csv", "summary.txt"):
        assert (folder / name_).stat().st_size > 0, name_
    assert [Path(p) for p in result["figures"]] == [folder / f"{name}.png"] and (folder / f"{name}.png").exists()
    return result


def test_table2_quick(tmp_path):
    result = experiment("table2", tmp_path)
    cells = {(c["grid"], c["agents"], c["cubes"]): c for c in result["cells"]}
    for (grid, agents, cubes), cell in cells.items():
        assert set(cell) >= {"grid", "agents", "cubes", "mean", "ci95", "paper", "seeds"}
        assert cell["seeds"] == [1] and cell["mean"] >= 0
        if grid == "random":
            assert cell["mean"] < 3, cell  # random policies are bad, whatever their number
    assert cells["fixed-2a2c", 2, 2]["mean"] > cells["random", 2, 2]["mean"] + 2
    assert cells["learned-in-group", 20, 10]["mean"] > 3 * cells["random", 20, 10]["mean"] + 5
    assert cells["heuristic", 8, 4]["mean"] > 10 * cells["random", 8, 4]["mean"] + 10  # the ceiling plays well
    assert cells["fixed-2a2c", 2, 2]["paper"] == 40.4


def test_table2_quick_with_the_grid_of_the_automatic_curriculum(tmp_path):
    """--with-auto adds a grid of units of its own; the other grids keep their numbers."""
    result = experiment("table2", tmp_path / "auto", "--with-auto")
    without = experiment("table2", tmp_path / "plain")
    cells = {(c["grid"], c["agents"], c["cubes"]): c["mean"] for c in result["cells"]}
    assert {(g, a, c): m for (g, a, c), m in cells.items() if g != "auto"} == \
        {(c["grid"], c["agents"], c["cubes"]): c["mean"] for c in without["cells"]}
    assert [a for g, a, _ in cells if g == "auto"] == [2, 8, 20]
    assert result["budgets"]["auto_2a_ticks"] == 6000  # the shipped 60,000 ticks at a tenth
    for agents, cubes in ((8, 4), (20, 10)):  # 2.3 and 4.1 against random's 0.2 and 1.1
        assert cells["auto", agents, cubes] > 2 * cells["random", agents, cubes] + 1.5


def test_fig2_quick_the_curriculum_beats_raw_learning(tmp_path):
    result = experiment("fig2", tmp_path)
    incremental = [p for p in result["points"] if p["curve"] == "incremental"]
    raw = [p for p in result["points"] if p["curve"] == "raw"]
    assert incremental and raw and incremental[-1]["tick"] == raw[-1]["tick"]
    assert all(p["tick"] > result["curriculum_ticks"] for p in incremental)
    assert incremental[-1]["mean"] > raw[-1]["mean"] + 2


def test_fig2_quick_with_the_automatic_curriculum_beats_raw_learning_too(tmp_path):
    result = experiment("fig2", tmp_path, "--with-auto")
    auto = [p for p in result["points"] if p["curve"] == "auto"]
    raw = [p for p in result["points"] if p["curve"] == "raw"]
    assert auto[0]["tick"] == 6500 and auto[-1]["tick"] == 10_000  # after its 6,000 ticks, 4,000 on 8x8
    assert auto[-1]["mean"] > raw[-1]["mean"] + 2  # 3.2 against 0.0


@pytest.mark.parametrize("name", ["fig3", "fig4"])
def test_group_figures_quick(tmp_path, name):
    result = experiment(name, tmp_path)
    labels = {p["curve"] for p in result["points"]}
    assert {"4a4c scratch", "8a4c scratch"} <= labels
    if name == "fig4":
        for group in ("4a4c", "8a4c"):
            cloned = [p["mean"] for p in result["points"] if p["curve"] == f"{group} cloned"]
            scratch = [p["mean"] for p in result["points"] if p["curve"] == f"{group} scratch"]
            assert sum(cloned) > sum(scratch)  # copies of 2a2c policies start far ahead


def test_tune_quick(tmp_path):
    result = experiment("tune", tmp_path, "--alphas", "0.3,3", "--betas", "0.8")
    rows = {(r["alpha"], r["beta"]): r["mean"] for r in result["rows"]}
    assert set(rows) == {(0.3, 0.8), (3.0, 0.8)} and rows[0.3, 0.8] > 0


def test_without_matplotlib_the_numbers_are_written_and_the_way_to_figures_is_said(tmp_path):
    code = ("import sys; sys.modules['matplotlib'] = None; from orchestrator.cli import main; "
            f"sys.exit(main(['experiment', 'tune', '--quick', '--quiet', '--alphas', '0.3', '--betas', '0.8', "
            f"'--out', {str(tmp_path)!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "matplotlib is not installed" in proc.stdout and "igrl experiment replot" in proc.stdout
    assert (tmp_path / "results.json").exists() and not list(tmp_path.glob("*.png"))
    replot = subprocess.run([str(IGRL), "experiment", "replot", "--out", str(tmp_path)], capture_output=True,
                            text=True)
    assert replot.returncode == 0 and (tmp_path / "tune.png").exists()


def curve_result(n_points: int, quick: bool) -> dict:
    points = [{"curve": "raw", "tick": 1000 * (i + 1), "mean": float(i), "ci95": None} for i in range(n_points)]
    return {"experiment": "fig2", "seeds": [1], "seconds": 1.0, "quick": quick, "points": points}


@pytest.mark.parametrize("n_points", [1, 2, 9, 16, 17])
def test_a_curve_summary_shows_its_last_point_once(n_points):
    from orchestrator.commands.experiment import summary

    (line,) = [x for x in summary(curve_result(n_points, False)).splitlines() if x.startswith("raw: ")]
    ticks = [part.split(":")[0] for part in line[len("raw: "):].split(", ")]
    assert len(ticks) == len(set(ticks)) and ticks[-1] == str(1000 * n_points)


def test_quick_results_say_they_are_not_comparable_with_the_papers():
    from orchestrator.commands.experiment import summary

    assert "not comparable with the paper's" in summary(curve_result(3, True))
    assert "not comparable" not in summary(curve_result(3, False))


def test_tune_scalars_are_one_run_per_beta_stepped_by_1000_alpha(tmp_path):
    """docs/cli.md, --tensorboard: for tune, a TensorBoard run per beta, the step 1000 x alpha."""
    rows = [{"alpha": a, "beta": b, "mean": m} for a, b, m in ((0.3, 0.8, 50.0), (1.0, 0.8, 40.0), (0.05, 0.9, 30.0))]
    write_scalars({"experiment": "tune", "rows": rows}, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["beta 0.8", "beta 0.9"]
    assert scalars(tmp_path / "beta 0.8") == {"efficiency": [(300, 50.0), (1000, 40.0)]}
    assert scalars(tmp_path / "beta 0.9") == {"efficiency": [(50, 30.0)]}


def test_the_table2_figure_draws_every_grid_the_results_hold_with_the_automatic_one(tmp_path):
    plt = pytest.importorskip("matplotlib.pyplot")
    from orchestrator import figures

    grids = ("auto", "learned-in-group", "fixed-2a2c", "heuristic", "random")
    cells = [{"grid": g, "agents": a, "cubes": 2, "mean": 10.0 + i, "ci95": [9.0 + i, 11.0 + i], "paper": 40.4}
             for i, g in enumerate(grids) for a in (2, 4)]
    path = figures._table2(plt, {"experiment": "table2", "cells": cells}, tmp_path)
    _, labels = plt.gcf().axes[0].get_legend_handles_labels()
    plt.close("all")
    assert path == tmp_path / "table2.png" and path.stat().st_size > 0
    assert sorted(labels) == sorted([*grids, "paper (2a2c fixed)"])
