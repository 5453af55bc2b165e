"""`igrl train` (in-process, batched) and `igrl run` (multi-process over zenoh): the options of
one job, parsed once into the typed configs of `orchestrator.api` (a TrainConfig, and run's
ZenohConfig), the job run by `api.train` or `api.run`, and what it does shown: a progress line
and the warnings on standard error as it goes, the summary at the end (docs/cli.md).  The
first SIGINT or SIGTERM asks the job to stop at the end of the try (status 130, a checkpoint
to --resume); a second stops at once.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA
from agent_worker.params import PolicyTables
from agent_worker.registry import available
from protocol.arguments import endpoint, float_in, int_in, run_id
from protocol.messages import MAX_BATCH
from protocol.session import DEFAULT_ENDPOINT

from .. import api
from ..checks import UsageError
from ..configs import DEFAULT_BATCH, DEFAULT_WINDOW, TrainConfig, ZenohConfig
from ..jobs import ParamsNotSaved, Reporter, Training, run_dir_of
from ..progress import Progress
from ..supervision import DEFAULT_MAX_RESTARTS, Unrecoverable
from ..training import DEFAULT_TRY_TICKS, Curve
from .common import (
    EXIT_INTERRUPTED,
    EXIT_RUNTIME,
    add_memory_limit,
    add_population,
    add_rules_arguments,
    add_seed,
    emit,
    grid_of,
    plural,
    rules_from,
)

NEAR_ZERO = 1.0
"""Fusions per 1000 ticks under which a run without curriculum ends with a hint (docs/cli.md, "Curves")."""


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("train", formatter_class=formatter,
                       help="learn policies in-process, batched over independent worlds")
    add_job_options(p)
    p.add_argument("--batch", type=int_in(1),
                   help=f"independent worlds learning side by side (default {DEFAULT_BATCH})")
    p.add_argument("--replica", type=int_in(0), metavar="B", help=argparse.SUPPRESS)  # --world B --batch 1, as was
    p.set_defaults(handler=train)

    p = sub.add_parser("run", formatter_class=formatter,
                       help="learn with a world service and one worker process per agent, over zenoh")
    add_job_options(p)
    group = p.add_argument_group("runtime")
    group.add_argument("--batch", type=int_in(1, MAX_BATCH),
                       help=f"independent worlds learning side by side, every worker playing its agent in all of "
                            f"them (default {DEFAULT_BATCH})")
    group.add_argument("--run-id", "--run", dest="run_id", type=run_id, default="main",
                       help="the run's id: every zenoh key is under igrl/ID")
    group.add_argument("--listen", type=endpoint, metavar="ENDPOINT",
                       help=f"where the world service listens (default {DEFAULT_ENDPOINT}, or a free loopback "
                            "port when that one is taken)")
    group.add_argument("--deadline", type=float_in(0.001, 3600), default=2.0,
                       help="seconds an agent has to answer a tick")
    group.add_argument("--max-misses", type=int_in(1), default=3,
                       help="deadlines missed in a row before an agent is detached")
    group.add_argument("--run-dir", help="logs and the workers' checkpoints (default: beside --out, OUT.run/)")
    group.add_argument("--view", action="store_true", help="the world publishes the whole grid (igrl watch)")
    group.add_argument("--max-restarts", type=int_in(0), default=DEFAULT_MAX_RESTARTS,
                       help="deaths of the world or a worker survived: each stops every process, starts them "
                            "anew and rewinds the run to its last checkpoint (default %(default)s)")
    group.add_argument("--no-local-link", action="store_true",
                       help="carry the workers' ticks and actions over zenoh too (default: over a local link, "
                            "a Unix socket to the world, which is faster)")
    p.set_defaults(handler=run)


def add_job_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--curriculum", help="curriculum file, or the name of a shipped one (paper, paper-grow, "
                   "auto: the automatic curriculum)")
    p.add_argument("--then-ticks", type=int_in(0), default=0,
                   help="with --curriculum: ticks of random placement on its last grid afterwards")
    p.add_argument("--ticks", type=int_in(1), default=100_000, help="without --curriculum: ticks of learning")
    p.add_argument("--try-ticks", type=int_in(1),
                   help=f"ticks per try of random placement (default {DEFAULT_TRY_TICKS}, or the whole run when it "
                        "is shorter)")
    add_population(p, 8, 8)
    group = p.add_argument_group("learner")
    group.add_argument("--learner", default="olpomdp", help=f"learner name ({', '.join(available())})")
    group.add_argument("--alpha", type=float_in(0, 1e6), default=DEFAULT_ALPHA, help="OLPOMDP step size")
    group.add_argument("--beta", type=float_in(0, 1, high_open=True), default=DEFAULT_BETA,
                       help="OLPOMDP trace decay in [0, 1)")
    group.add_argument("--learner-config", metavar="JSON",
                       help="options of another learner as a JSON object (instead of --alpha/--beta)")
    group.add_argument("--start", metavar="PARAMS", help="start from copies of these learned tables (by colour)")
    p.add_argument("--window", type=int_in(1),
                   help=f"ticks per point of the learning curve (default {DEFAULT_WINDOW}, or the whole run "
                        "if shorter)")
    p.add_argument("--out", required=True, help="parameter file to write (also the checkpoint while running)")
    p.add_argument("--curve-out", help="also write the learning curve and summary as JSON here, and the curve as a "
                   "PNG beside it (the same name with .png) when matplotlib is installed")
    p.add_argument("--tensorboard", metavar="DIR", help="write TensorBoard scalars here, one point per curve window: "
                   "efficiency, fusions, agents, ticks_per_second (needs pip install 'igrl[tracking]')")
    p.add_argument("--checkpoint-every", type=int_in(1), default=10_000,
                   help="ticks between checkpoints written to --out (at the end of a try)")
    p.add_argument("--resume", metavar="CHECKPOINT", help="continue the interrupted run that wrote this checkpoint")
    p.add_argument("--json", action="store_true", help="machine-readable summary (docs/cli.md)")
    p.add_argument("--quiet", action="store_true", help="no progress line, no hint")
    add_seed(p)
    p.add_argument("--world", type=int_in(0), metavar="W",
                   help="the first world of the run seed to play: the batch plays worlds W .. W+B-1 (--world W "
                        "--batch 1 plays world W alone, as world W of any batch; default 0)")
    add_memory_limit(p)
    add_rules_arguments(p)


# ---------------------------------------------------------------- the options, once, into configs


def job_from(args: argparse.Namespace, batch: int, world: int) -> TrainConfig:
    width, height = grid_of(args)
    return TrainConfig(
        curriculum=args.curriculum, ticks=args.ticks, then_ticks=args.then_ticks, try_ticks=args.try_ticks,
        width=width, height=height, agents=args.agents, cubes=args.cubes, learner=args.learner, alpha=args.alpha,
        beta=args.beta, learner_config=learner_config_of(args.learner_config), start=args.start, window=args.window,
        seed=args.seed, batch=batch, world=world, rules=rules_from(args), max_memory=args.max_memory, out=args.out,
        curve_out=args.curve_out, checkpoint_every=args.checkpoint_every, resume=args.resume,
        tensorboard=args.tensorboard)


def learner_config_of(text: str | None) -> dict | None:
    if text is None:
        return None
    try:
        config = json.loads(text)
    except json.JSONDecodeError as error:
        raise UsageError(f"--learner-config: not JSON: {error}") from None
    if not isinstance(config, dict):
        raise UsageError(f"--learner-config: expected a JSON object, got {text!r}")
    return config


def train(args: argparse.Namespace) -> int:
    batch, world = args.batch, args.world
    if args.replica is not None:  # the old spelling of --world B --batch 1
        if batch is not None or world is not None:
            raise UsageError("give at most one of --batch and --replica, and not --world with it (--replica B plays "
                             "world B of the run alone, as --world B --batch 1)")
        batch, world = 1, args.replica
    job = job_from(args, batch or DEFAULT_BATCH, world or 0)
    return shown_job(args, job, "train", lambda stop, shown: api.train(job, stop=stop, reporter=shown))


def run(args: argparse.Namespace) -> int:
    job = job_from(args, args.batch or DEFAULT_BATCH, args.world or 0)
    zenoh = ZenohConfig(args.run_id, args.listen, args.deadline, args.max_misses, args.run_dir, args.view,
                        args.max_restarts, not args.no_local_link)
    return shown_job(args, job, f"run {args.run_id}",
                     lambda stop, shown: api.run(job, zenoh, stop=stop, reporter=shown), run_dir_of(job, zenoh),
                     args.max_restarts)


# ---------------------------------------------------------------- showing it


class Shown(Reporter):
    """What `igrl train` and `igrl run` tell on standard error while the job runs."""

    def __init__(self, command: str, label: str, quiet: bool) -> None:
        self.command, self.label, self.quiet = command, label, quiet
        self.meter: Progress | None = None
        self.checkpoint_failed_once = False

    def close(self) -> None:
        if self.meter is not None:
            self.meter.close()

    def say(self, text: str) -> None:
        self.close()
        print(f"igrl {self.command}: {text}", file=sys.stderr, flush=True)

    def begin(self, total: int, done_before: int) -> None:
        self.meter = Progress(self.label, total, not self.quiet, done_before=done_before)

    def progress(self, tick: int, curve: Curve, agents: int) -> None:
        last = f"{curve.efficiency[-1].mean:.1f} fusions/1000 ticks" if curve.efficiency else "no window yet"
        self.meter.update(tick, f"{last}, {agents} agents")

    def world_up(self, run_id: str, endpoint: str, secret_file: Path, run_dir: Path) -> None:
        if not self.quiet:
            print(f"igrl run {run_id}: world service at {endpoint}; attach more agents with:\n"
                  f"  igrl attach {run_id} --connect {endpoint} --secret-file {secret_file} --colour yellow "
                  "--copy-from 0\n"
                  f"logs and worker checkpoints in {run_dir}/", file=sys.stderr, flush=True)

    def restarting(self, process: str, how: str, checkpoint: PolicyTables | None) -> None:
        since = f"its last checkpoint (tick {checkpoint.meta['ticks']})" if checkpoint else "the start"
        self.say(f"{process} {how}; the world and what died start anew, the other workers rejoin, and the run "
                 f"rewinds to {since}")

    def checkpoint_failed(self, out: Path, error: OSError) -> None:
        self.checkpoint_failed_once = True
        self.say(f"warning: cannot write the checkpoint {out}: {error.strerror or error}; going on (an older "
                 "checkpoint, if any, stays in place)")

    def params_not_written(self, out: Path, error: OSError) -> None:
        self.say(f"error: --out {out}: cannot write the parameters: {error.strerror or error}")

    def saved_elsewhere(self, fallback: Path, out: Path) -> None:
        self.say(f"the parameters were saved to {fallback} instead of {out}")

    def output_not_written(self, what: str, error: OSError, params: Path | None) -> None:
        self.say(f"error: {what}: cannot be written: {error.strerror or error}; the parameters are in {params}")


@contextmanager
def stop_on_signals():
    """The first SIGINT/SIGTERM sets the event (the run stops at the end of the try); the
    second raises KeyboardInterrupt at once."""
    stop = threading.Event()

    def handler(signum, frame):
        if stop.is_set():
            raise KeyboardInterrupt
        stop.set()
        print(f"{chr(10) if sys.stderr.isatty() else ''}{signal.Signals(signum).name}: finishing the current try, "
              "then writing a checkpoint (send it again to stop at once)", file=sys.stderr, flush=True)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def shown_job(args: argparse.Namespace, job: TrainConfig, label: str, go, run_dir: Path | None = None,
              max_restarts: int = 0) -> int:
    """Run the job (`go(stop, reporter)`), telling how it goes; the summary, and the exit status."""
    shown = Shown(args.command, label, args.quiet)
    out = Path(job.out)
    began = time.perf_counter()
    with stop_on_signals() as stop:
        try:
            training = go(stop, shown)
        except Unrecoverable as failure:
            shown.close()
            kept = (f"the last checkpoint (tick {failure.last.meta['ticks']}) is in {out}; continue with the same "
                    f"command and --resume {out}" if failure.last is not None and not failure.last.meta["complete"]
                    and out.is_file() else "no checkpoint was written")
            shown.say(f"error: {failure}, more than --max-restarts {max_restarts}; {kept} (logs in {run_dir}/logs/)")
            return EXIT_RUNTIME
        except ParamsNotSaved as failure:
            shown.say(f"error: {failure}")
            return EXIT_RUNTIME
        except KeyboardInterrupt:
            written = out.is_file() and out.stat().st_mtime >= time.time() - (time.perf_counter() - began)
            kept = (f"the last checkpoint is in {out} (continue with --resume {out})" if written and
                    not shown.checkpoint_failed_once else "no checkpoint was written")
            shown.say(f"stopped at once; {kept}")
            return EXIT_INTERRUPTED
    shown.close()
    total = training.config.curriculum.total_ticks
    if training.interrupted_at is not None:
        shown.say(f"interrupted at tick {training.interrupted_at} of {total}; the checkpoint is in {training.params}; "
                  f"continue with the same command and --resume {training.params}")
        return EXIT_INTERRUPTED
    emit(args, training.summary, text_of(label, training))
    final = training.final_efficiency
    if job.curriculum is None and final is not None and final.mean < NEAR_ZERO and not args.quiet:
        print(f"igrl {args.command}: hint: learning from random placement alone rarely finds a first fusion; the "
              "curriculum is what learns (--curriculum paper --then-ticks 20000 ends near 50 fusions per 1000 ticks, "
              "docs/curriculum.md)", file=sys.stderr)
    return EXIT_RUNTIME if training.outputs_failed or training.params != out else 0


def text_of(label: str, training: Training) -> str:
    config, final = training.config, training.final_efficiency
    return (f"{label}: {plural(config.batch, 'world')} x {plural(len(training.tables.colours), 'agent')}, "
            f"{config.curriculum.total_ticks} ticks ({plural(len(config.curriculum.experiments), 'experiment')}) in "
            f"{training.summary['seconds']:.1f} s\n"
            f"efficiency over the last {config.window} ticks (fusions per 1000 ticks, mean [95% CI] over worlds): "
            f"{final if final else 'no full window'}\nsaved {training.params}")
