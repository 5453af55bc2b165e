"""`igrl experiment NAME`: the paper's experiments (table2, fig2, fig3, fig4, tune), a shell
over `orchestrator.experiment_run`: the arguments into an ExperimentConfig, the run, the
summary or JSON; `merge` joins the folders of an experiment's shares, `replot` draws a
folder's figures again."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from protocol.arguments import int_in

from .. import experiments as ex
from ..checks import UsageError
from ..experiment_run import ExperimentConfig, merge_experiments, run_experiment, summary
from ..figures import draw
from ..sweep import Share
from .common import EXIT_INTERRUPTED, emit

NAMES = (*ex.NAMES, "merge", "replot")
ABOUT = """experiments (budgets per seed; times of one process on a 2-core machine, docs/results.md; --jobs
plays seeds and cells side by side: table2 over 10 seeds took 2,293 s over 2 busy cores):
  table2  Table 2: the 25 cells of 2-20 agents and 2-10 cubes on 10x10, each measured fixed over 100
          series of 1000 ticks, four ways: the 2a2c pairs of the curriculum (32 per seed), random
          agents, a hand-written policy, and policies learned further in each group (1,600,000
          agent-ticks per world, 8 worlds).  1 seed 243 s, 10 seeds 2,421 s.
          --with-auto: a fifth grid, the automatic curriculum's pairs grown and learning in each
          group with the same budget.  1 seed 611 s over 2 processes.
  fig2    Figure 2: 2 agents, 2 cubes: the paper curriculum then 140,000 ticks on 8x8, against
          learning on 8x8 from scratch for as many ticks; curves of efficiency.  10 seeds 112 s.
  fig3    Figure 3: groups (2a2c, 4a4c, 8a4c, 8a8c, 16a8c, 20a10c) learning from scratch on 10x10,
          100,000 ticks each, 16 worlds.  10 seeds 421 s.
  fig4    Figure 4: the same groups from scratch and from copies of learned 2a2c policies.
          10 seeds 1,016 s.
  tune    OLPOMDP's alpha x beta grid (--alphas, --betas): 2a2c through the curriculum, measured
          fixed in the Table 2 setting.  15 points, 3 seeds 241 s.
  merge   join the folders of an experiment's shares (--shard K/N) into one: igrl experiment merge
          DIR... --out OUT writes what one run would have.
  replot  draw the figures of an existing --out folder again.
Seeds and cells run side by side over --jobs processes (default: every core), with the numbers of
--jobs 1; a stopped run goes on from its finished units when run again with the same --out.
--quick runs each in seconds with small budgets: a smoke test, its numbers not comparable with the
paper's."""


def add_parsers(sub, formatter) -> None:
    keeps_epilog = type("Formatter", (argparse.RawDescriptionHelpFormatter, formatter), {})  # ABOUT as written
    p = sub.add_parser("experiment", formatter_class=keeps_epilog, epilog=ABOUT,
                       help="the paper's experiments, with figures")
    p.add_argument("name", choices=NAMES, help="which experiment (merge: join shares; replot: draw the figures of "
                   "--out again)")
    p.add_argument("folders", nargs="*", metavar="DIR", help="merge: the folders of the shares")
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
    p.add_argument("--jobs", type=int_in(1), help="processes playing seeds and cells side by side (default: the "
                   "machine's cores); the same numbers")
    p.add_argument("--shard", type=share_of, metavar="K/N", help="play share K of N of the experiment's units "
                   "(for a job array; join the shares' folders with igrl experiment merge)")
    p.add_argument("--tensorboard", metavar="DIR", help="also write the results as TensorBoard scalars into DIR "
                   "(needs pip install 'igrl[tracking]'; docs/cli.md)")
    p.add_argument("--with-auto", action="store_true", help="also the automatic curriculum: table2, a grid (pairs "
                   "through --curriculum auto with the cell's cubes, grown to the cell's group and learning in it as "
                   "learned-in-group does); fig2, a curve (--curriculum auto then the 8x8 learning); docs/results.md")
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


def share_of(text: str) -> Share:
    index, _, count = text.partition("/")
    try:
        share = Share(int(index), int(count))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected K/N, share K of N, like 2/4") from None
    if not 1 <= share.index <= share.count:
        raise argparse.ArgumentTypeError(f"{text!r}: K/N with 1 <= K <= N")
    return share


def experiment(args: argparse.Namespace) -> int:
    command = shlex.join(["igrl", *sys.argv[1:]])
    if args.folders and args.name != "merge":
        raise UsageError(f"{' '.join(args.folders)}: only igrl experiment merge takes folders")
    if args.name == "replot":
        folder = Path(args.out or "runs/experiments/replot")
        if not (folder / "results.json").is_file():
            raise UsageError(f"--out {folder}: holds no results.json to draw (the folder of a finished experiment)")
        result = json.loads((folder / "results.json").read_text())
        paths, missing = draw(result, folder)
        print(missing or "\n".join(str(p) for p in paths))
        return 0 if not missing else 1
    if args.name == "merge":
        if not args.out:
            raise UsageError("merge: --out names the folder to write")
        result, missing = merge_experiments([Path(f) for f in args.folders], Path(args.out), command,
                                            args.tensorboard and Path(args.tensorboard))
        emit(args, result, summary(result) + f"\n\nwritten to {args.out}/" + (f"\n{missing}" if missing else ""))
        return 0
    config = ExperimentConfig(args.name, tuple(seeds_of(args.seeds)), args.quick, args.out and Path(args.out),
                              tuple(numbers_of(args.alphas, "--alphas", 0.0, 1e6)),
                              tuple(numbers_of(args.betas, "--betas", 0.0, 1.0)), args.try_ticks, args.runtime,
                              args.jobs, args.shard, args.tensorboard and Path(args.tensorboard), command,
                              args.with_auto)
    report = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    try:
        result, missing = run_experiment(config, report)
    except KeyboardInterrupt:
        print(f"igrl experiment: interrupted; the units it finished are kept in {config.folder()}/units.jsonl: "
              "the same command goes on from them", file=sys.stderr)
        return EXIT_INTERRUPTED
    if config.share is not None:
        units = f"{result['units']} unit{'s' if result['units'] != 1 else ''}"
        text = (f"{args.name}: share {config.share} done, {units} in {result['folder']}/; join the shares' folders "
                "with: igrl experiment merge DIR... --out OUT")
    else:
        text = summary(result) + f"\n\nwritten to {config.folder()}/" + (f"\n{missing}" if missing else "")
    emit(args, result, text)
    return 0


