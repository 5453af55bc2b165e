"""`igrl experiment NAME`: the paper's experiments (table2, fig2, fig3, fig4, tune), each
writing a folder: the exact command, the seeds, the curriculum used, every measured point as
JSON and CSV, a summary, and PNG figures with intervals."""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path

from protocol.arguments import int_in
from protocol.provenance import provenance

from .. import experiments as ex
from ..checks import UsageError, check_output, finite_json
from ..curriculum import to_toml
from ..figures import draw
from ..runtime import in_process
from .common import emit

NAMES = ("table2", "fig2", "fig3", "fig4", "tune", "replot")
ABOUT = """experiments (budgets per seed; times measured on a 2-core machine, one core, docs/results.md):
  table2  Table 2: the 25 cells of 2-20 agents and 2-10 cubes on 10x10, each measured fixed over 100
          series of 1000 ticks, four ways: the 2a2c pairs of the curriculum (32 per seed), random
          agents, a hand-written policy, and policies learned further in each group (1,600,000
          agent-ticks per world, 8 worlds).  1 seed 243 s, 10 seeds 2,421 s.
  fig2    Figure 2: 2 agents, 2 cubes: the paper curriculum then 140,000 ticks on 8x8, against
          learning on 8x8 from scratch for as many ticks; curves of efficiency.  10 seeds 112 s.
  fig3    Figure 3: groups (2a2c, 4a4c, 8a4c, 8a8c, 16a8c, 20a10c) learning from scratch on 10x10,
          100,000 ticks each, 16 worlds.  10 seeds 421 s.
  fig4    Figure 4: the same groups from scratch and from copies of learned 2a2c policies.
          10 seeds 1,016 s.
  tune    OLPOMDP's alpha x beta grid (--alphas, --betas): 2a2c through the curriculum, measured
          fixed in the Table 2 setting.  15 points, 3 seeds 241 s.
  replot  draw the figures of an existing --out folder again.
--quick runs each in seconds with small budgets: a smoke test, its numbers not comparable with the
paper's."""


def add_parsers(sub, formatter) -> None:
    keeps_epilog = type("Formatter", (argparse.RawDescriptionHelpFormatter, formatter), {})  # ABOUT as written
    p = sub.add_parser("experiment", formatter_class=keeps_epilog, epilog=ABOUT,
                       help="the paper's experiments, with figures")
    p.add_argument("name", choices=NAMES, help="which experiment (replot: draw the figures of --out again)")
    p.add_argument("--seeds", default="1", help="seeds: a list (1,2,3) or a range (1-10); one replication each")
    p.add_argument("--quick", action="store_true", help="small budgets: runs in under a minute (a smoke test)")
    p.add_argument("--out", help="folder to write (default runs/experiments/NAME, or NAME-quick)")
    p.add_argument("--alphas", default="0.05,0.1,0.15,0.2,0.3", help="tune: OLPOMDP step sizes")
    p.add_argument("--betas", default="0.8,0.85,0.9", help="tune: OLPOMDP trace decays")
    p.add_argument("--try-ticks", type=int_in(1), help="ticks per try of random placement (default: the setting's, "
                   "1000)")
    p.add_argument("--runtime", choices=("in-process", "zenoh"), default="in-process",
                   help="where the worlds and learners run: in this process, or as a world service and one "
                        "worker process per agent over zenoh on loopback (the same numbers; logs in OUT/processes/)")
    p.add_argument("--json", action="store_true", help="print the results as JSON (docs/cli.md)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(handler=experiment)


def seeds_of(text: str) -> list[int]:
    seeds: list[int] = []
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            seeds += list(range(int(low), int(high) + 1)) if high else [int(low)]
    except ValueError:
        raise UsageError(f"--seeds {text!r}: expected a list like 1,2,3 or a range like 1-10") from None
    if not seeds or any(s < 0 or s >= 2**64 for s in seeds) or len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds {text!r}: expected distinct seeds in 0..2**64-1")
    return seeds


def numbers_of(text: str, option: str, low: float, high: float) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise UsageError(f"{option} {text!r}: expected numbers separated by commas") from None
    if not all(low <= v < high for v in values):
        raise UsageError(f"{option} {text!r}: every value must lie in [{low:g}, {high:g})")
    return values


def experiment(args: argparse.Namespace) -> int:
    folder = Path(args.out or f"runs/experiments/{args.name}{'-quick' if args.quick else ''}")
    alphas = numbers_of(args.alphas, "--alphas", 0.0, 1e6)  # checked for every experiment, used by tune
    betas = numbers_of(args.betas, "--betas", 0.0, 1.0)
    if args.name != "replot" and (folder / "results.json").exists():
        raise UsageError(f"--out {folder}: holds the results of an earlier run; choose another --out, or remove "
                         "the folder to run it again")
    check_output(str(folder / "results.json"), "--out")
    if args.name == "replot":
        result = json.loads((folder / "results.json").read_text())
        paths, missing = draw(result, folder)
        print(missing or "\n".join(str(p) for p in paths))
        return 0 if not missing else 1
    seeds = seeds_of(args.seeds)
    scale = ex.QUICK if args.quick else ex.FULL
    if args.try_ticks is not None:
        scale = replace(scale, try_ticks=args.try_ticks)
        if scale.then_ticks % scale.try_ticks or scale.curve_ticks % scale.try_ticks:
            raise UsageError(f"--try-ticks {scale.try_ticks} must divide {scale.then_ticks} and {scale.curve_ticks}")
    progress = (lambda text: None) if args.quiet else (lambda text: print(f"{args.name}: {text}", file=sys.stderr,
                                                                          flush=True))
    runtimes = in_process
    if args.runtime == "zenoh":
        from ..zenoh_runtime import OverZenoh

        runtimes = OverZenoh(folder / "processes")
    began = time.perf_counter()
    if args.name == "table2":
        result = ex.table2(seeds, scale, progress, runtimes)
    elif args.name == "fig2":
        result = ex.fig2(seeds, scale, progress, runtimes)
    elif args.name in ("fig3", "fig4"):
        result = ex.groups(seeds, scale, cloned=args.name == "fig4", scratch=True, progress=progress,
                           runtimes=runtimes)
        result["experiment"] = args.name
    else:
        result = ex.tune(seeds, scale, alphas, betas, progress, runtimes)
    result.update({"seeds": seeds, "quick": args.quick, "try_ticks": scale.try_ticks, "runtime": args.runtime,
                   "seconds": round(time.perf_counter() - began, 1),
                   "command": shlex.join(["igrl", *sys.argv[1:]]), "provenance": provenance()})
    write_folder(folder, result, scale)
    paths, missing = draw(result, folder)
    result["figures"] = [str(p) for p in paths]
    (folder / "results.json").write_text(json.dumps(finite_json(result), indent=2, allow_nan=False))
    text = summary(result) + f"\n\nwritten to {folder}/" + (f"\n{missing}" if missing else "")
    emit(args, result, text)
    return 0


def write_folder(folder: Path, result: dict, scale: ex.Scale) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "command.txt").write_text(result["command"] + "\n")
    (folder / "seeds.json").write_text(json.dumps(result["seeds"]) + "\n")
    (folder / "curriculum.toml").write_text(to_toml(ex.paper_curriculum(scale)))
    (folder / "results.json").write_text(json.dumps(finite_json(result), indent=2, allow_nan=False))
    rows = result.get("cells") or result.get("points") or result.get("rows") or []
    with open(folder / "results.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["empty"])
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ";".join(map(str, v)) if isinstance(v, list) else v for k, v in row.items()})
    (folder / "summary.txt").write_text(summary(result) + "\n")


def _interval(row: dict) -> str:
    return f"{row['mean']:.1f}" + (f" [{row['ci95'][0]:.1f}, {row['ci95'][1]:.1f}]" if row["ci95"] else "")


def summary(result: dict) -> str:
    """The results as text tables beside the paper's numbers."""
    kind = result["experiment"]
    lines = [f"{kind}, seeds {result['seeds']}, {result['seconds']} s", ""]
    if result.get("quick"):
        lines[1:1] = ["--quick: small budgets, a smoke test; these numbers are not comparable with the paper's", ""]
    if kind == "table2":
        for grid in ("fixed-2a2c", "random", "heuristic", "learned-in-group"):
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
