"""An experiment from a typed config into its folder: what `igrl experiment` does, for scripts
too.  The folder holds the exact command, the seeds, the curriculum used, every measured
point as JSON and CSV, a summary, PNG figures with intervals, and `units.jsonl`, the finished
units that a stopped run continues from and that `merge_experiments` joins across shares."""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from protocol.provenance import provenance

from . import experiments as ex
from . import tracking
from .checks import UsageError, check_output, finite_json
from .curriculum import to_toml
from .figures import draw
from .sweep import Share, Where, default_jobs, merged, run_units

Report = Callable[[str], None]


@dataclass(frozen=True)
class ExperimentConfig:
    """One of the paper's experiments (`ex.NAMES`) and how to run it."""

    name: str
    seeds: tuple[int, ...] = (1,)
    quick: bool = False
    """Small budgets: a smoke test whose numbers are not comparable with the paper's."""
    out: Path | None = None
    """The folder (default runs/experiments/NAME, -quick, -share-K-of-N)."""
    alphas: tuple[float, ...] = (0.05, 0.1, 0.15, 0.2, 0.3)
    betas: tuple[float, ...] = (0.8, 0.85, 0.9)
    """tune's grid."""
    try_ticks: int | None = None
    """Ticks per try of random placement (default: the setting's)."""
    runtime: str = "in-process"
    """Or "zenoh": a world service and one worker process per agent for every learning and measure."""
    jobs: int | None = None
    """Processes playing units side by side (default: the cores of this machine); the same numbers."""
    share: Share | None = None
    """Play one share of the units only (merge the shares' folders with merge_experiments)."""
    tensorboard: Path | None = None
    """Also write the results as TensorBoard scalars into this folder (the `tracking` extra)."""
    command: str = ""
    """What to record as the command that ran it."""
    with_auto: bool = False
    """Also the automatic curriculum: table2's grid `experiments.AUTO_GRID`, fig2's curve."""

    def folder(self) -> Path:
        if self.out is not None:
            return Path(self.out)
        suffix = ("-quick" if self.quick else "") + (f"-share-{self.share.index}-of-{self.share.count}"
                                                     if self.share else "")
        return Path(f"runs/experiments/{self.name}{suffix}")

    def settings(self) -> ex.Settings:
        if self.name not in ex.NAMES:
            raise UsageError(f"no experiment {self.name!r}: one of {', '.join(ex.NAMES)}")
        scale = ex.QUICK if self.quick else ex.FULL
        if self.try_ticks is not None:
            scale = replace(scale, try_ticks=self.try_ticks)
            if scale.then_ticks % scale.try_ticks or scale.curve_ticks % scale.try_ticks:
                raise UsageError(f"--try-ticks {scale.try_ticks} must divide {scale.then_ticks} and "
                                 f"{scale.curve_ticks}")
        tune = self.name == "tune"
        if self.with_auto and self.name not in ("table2", "fig2"):
            raise UsageError(f"--with-auto adds a grid to table2 and a curve to fig2, not to {self.name}")
        return ex.Settings(self.name, tuple(self.seeds), scale, self.alphas if tune else (), self.betas if tune else (),
                           self.quick, self.with_auto)


def run_experiment(config: ExperimentConfig, report: Report = lambda _: None) -> tuple[dict, str | None]:
    """Run an experiment (or one share of it) into its folder; its result (for a share: what it
    played) and, when no figure could be drawn, why and how to get them.  A folder with the
    units of an earlier, stopped run of the same config goes on from them; one that holds
    finished results is refused."""
    settings, folder = config.settings(), config.folder()
    if (folder / "results.json").exists():
        raise UsageError(f"--out {folder}: holds the results of an earlier run; choose another --out, or remove "
                         "the folder to run it again")
    check_output(str(folder / "results.json"), "--out")
    if config.runtime not in ("in-process", "zenoh"):
        raise UsageError(f"runtime {config.runtime!r}: in-process or zenoh")
    if config.tensorboard is not None:
        if config.share is not None:
            raise UsageError("--tensorboard with --shard: a share has no results yet; give --tensorboard to "
                             "igrl experiment merge")
        tracking.check_folder(config.tensorboard)
    began = time.perf_counter()
    where = Where(config.runtime, folder / "processes" if config.runtime == "zenoh" else None)
    done = run_units(settings, folder, where, config.jobs or default_jobs(), config.share, report)
    seconds = round(time.perf_counter() - began, 1)
    if config.share is not None:
        return {"experiment": config.name, "share": [config.share.index, config.share.count],
                "units": len(done.pieces), "seconds": seconds, "folder": str(folder), "command": config.command,
                "provenance": provenance()}, None
    result = ex.assemble(settings, done.pieces)
    result.update({"seeds": list(settings.seeds), "quick": config.quick, "try_ticks": settings.scale.try_ticks,
                   "runtime": config.runtime, "seconds": seconds, "command": config.command,
                   "provenance": provenance()})
    if config.tensorboard is not None:
        write_scalars(result, config.tensorboard)
    return write_results(folder, result, settings.scale)


def merge_experiments(folders: list[Path], out: Path, command: str = "",
                      tensorboard: Path | None = None) -> tuple[dict, str | None]:
    """The result of one run, from the folders of its shares, written into `out`."""
    if (Path(out) / "results.json").exists():
        raise UsageError(f"--out {out}: holds the results of an earlier run; choose another --out")
    check_output(str(Path(out) / "results.json"), "--out")
    if tensorboard is not None:
        tracking.check_folder(tensorboard)
    joined = merged(folders, Path(out))
    settings = joined.settings
    result = ex.assemble(settings, joined.pieces)
    result.update({"seeds": list(settings.seeds), "quick": settings.quick, "try_ticks": settings.scale.try_ticks,
                   "runtime": "merged", "seconds": round(sum(joined.seconds.values()), 1), "command": command,
                   "merged_from": [str(f) for f in folders], "provenance": provenance()})
    if tensorboard is not None:
        write_scalars(result, tensorboard)
    return write_results(Path(out), result, settings.scale)


def write_results(folder: Path, result: dict, scale: ex.Scale) -> tuple[dict, str | None]:
    """The folder's files and figures; the result with the figures' paths, and why there are
    none when matplotlib is missing."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "command.txt").write_text(result["command"] + "\n")
    (folder / "seeds.json").write_text(json.dumps(result["seeds"]) + "\n")
    (folder / "curriculum.toml").write_text(to_toml(ex.paper_curriculum(scale)))
    rows = result.get("cells") or result.get("points") or result.get("rows") or []
    with open(folder / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["empty"])
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ";".join(map(str, v)) if isinstance(v, list) else v for k, v in row.items()})
    (folder / "summary.txt").write_text(summary(result) + "\n")
    paths, missing = draw(result, folder)
    result = {**result, "figures": [str(p) for p in paths]}
    (folder / "results.json").write_text(json.dumps(finite_json(result), indent=2, allow_nan=False))
    return result, missing


def write_scalars(result: dict, folder: Path) -> None:
    """The results as TensorBoard scalars (tag `efficiency`, the mean over the seeds), one
    TensorBoard run per line of a figure, so that TensorBoard draws them together: a curve per
    run (fig2, fig3, fig4: the step is the tick); for table2, a run per grid and number of
    cubes, the step the number of agents; for tune, a run per beta, the step 1000 x alpha."""
    kind, lines = result["experiment"], {}
    if kind == "table2":
        for c in result["cells"]:
            lines.setdefault(f"{c['grid']}/{c['cubes']} cubes", []).append((c["agents"], c["mean"]))
    elif kind == "tune":
        for r in result["rows"]:
            lines.setdefault(f"beta {r['beta']:g}", []).append((round(1000 * r["alpha"]), r["mean"]))
    else:
        for p in result["points"]:
            lines.setdefault(p["curve"], []).append((p["tick"], p["mean"]))
    for name, points in lines.items():
        tracking.write_points([tracking.Point(step, mean) for step, mean in sorted(points)], Path(folder) / name)


def _interval(row: dict) -> str:
    return f"{row['mean']:.1f}" + (f" [{row['ci95'][0]:.1f}, {row['ci95'][1]:.1f}]" if row["ci95"] else "")


def summary(result: dict) -> str:
    """The results as text tables beside the paper's numbers."""
    kind = result["experiment"]
    lines = [f"{kind}, seeds {result['seeds']}, {result['seconds']} s", ""]
    if result.get("quick"):
        lines[1:1] = ["--quick: small budgets, a smoke test; these numbers are not comparable with the paper's", ""]
    if kind == "table2":
        for grid in dict.fromkeys(c["grid"] for c in result["cells"]):
            cells = {(c["agents"], c["cubes"]): c for c in result["cells"] if c["grid"] == grid}
            agents = sorted({a for a, _ in cells})
            lines.append(f"{grid}: fusions per 1000 ticks, mean [95% CI] (paper's Table 2 in parentheses)")
            lines.append("cubes \\ agents  " + "".join(f"{a:>26}" for a in agents))
            for cubes in sorted({c for _, c in cells}):
                row = "".join(f"{_interval(cells[a, cubes]) + ' (' + str(cells[a, cubes]['paper']) + ')':>26}"
                              if (a, cubes) in cells else f"{'-':>26}" for a in agents)
                lines.append(f"{cubes:>14}  {row}")
            lines.append("")
    elif kind == "tune":
        lines.append("alpha  beta   2a2c fusions per 1000 ticks, 10x10, fixed")
        lines += [f"{r['alpha']:>5g} {r['beta']:>5g}   {_interval(r)}" for r in result["rows"]]
    else:
        for label in dict.fromkeys(p["curve"] for p in result["points"]):
            points = [p for p in result["points"] if p["curve"] == label]
            shown = points[:: max(1, len(points) // 8)]
            shown += [points[-1]] if shown[-1] is not points[-1] else []  # the last point, once
            lines.append(f"{label}: " + ", ".join(f"{p['tick']}: {_interval(p)}" for p in shown))
    return "\n".join(lines).rstrip()
