"""`igrl train` (in-process, batched) and `igrl run` (multi-process over zenoh): one job,
the same options, the same curriculum loop, the same output files.

Everything is checked before the first tick: option ranges, the curriculum, the sizes
against the memory limit, the output paths.  During the run the params file (`--out`)
is rewritten atomically every `--checkpoint-every` ticks as a checkpoint; the first
SIGINT or SIGTERM finishes the current try, writes a checkpoint and exits with status 130;
`--resume OUT` continues exactly where it stopped.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from agent_worker import params
from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA
from agent_worker.params import OutputPathError, ParamsFileError, write_atomically
from agent_worker.registry import LearnerSpec, available, factory, make_learner
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS
from protocol import secret as run_secret
from protocol.arguments import endpoint, float_in, int_in, run_id
from protocol.messages import MAX_BATCH
from protocol.provenance import provenance
from protocol.session import DEFAULT_ENDPOINT, free_loopback_endpoint
from world_service.rules import fits

from ..checks import LEARNING_TABLES, UsageError, check_grid, check_memory, check_output, finite_json
from ..curriculum import Curriculum, load_curriculum, random_placement
from ..inprocess import InProcessRuntime
from ..progress import Progress
from ..replay import write_run_file
from ..supervision import DEFAULT_MAX_RESTARTS, Unrecoverable, supervise
from ..training import DEFAULT_TRY_TICKS, Interrupted, RunConfig, TrainResult
from .common import add_memory_limit, add_population, add_rules_arguments, add_seed, emit, grid_of, rules_from

EXIT_INTERRUPTED = 130
EXIT_RUNTIME = 1
DEFAULT_BATCH = 32
DEFAULT_WINDOW = 1000


def add_parsers(sub, formatter) -> None:
    p = sub.add_parser("train", formatter_class=formatter,
                       help="learn policies in-process, batched over independent worlds")
    add_job_options(p)
    p.add_argument("--batch", type=int_in(1),
                   help=f"independent worlds learning side by side (default {DEFAULT_BATCH})")
    p.add_argument("--replica", type=int_in(0), metavar="B",
                   help="play world B of the run seed alone (the same as world B of a batch)")
    p.set_defaults(handler=train)

    p = sub.add_parser("run", formatter_class=formatter,
                       help="learn with a world service and one worker process per agent, over zenoh")
    add_job_options(p)
    group = p.add_argument_group("runtime")
    group.add_argument("--batch", type=int_in(1, MAX_BATCH),
                       help=f"independent worlds learning side by side, every worker playing its agent in all of "
                            f"them (default {DEFAULT_BATCH})")
    group.add_argument("--run-id", type=run_id, default="main", help="the run's id: every zenoh key is under igrl/ID")
    group.add_argument("--listen", type=endpoint, metavar="ENDPOINT",
                       help=f"where the world service listens (default {DEFAULT_ENDPOINT}, or a free loopback "
                            "port when that one is taken)")
    group.add_argument("--deadline", type=float_in(0.001, 3600), default=2.0,
                       help="seconds an agent has to answer a tick")
    group.add_argument("--max-misses", type=int_in(1), default=3,
                       help="deadlines missed in a row before an agent is detached")
    group.add_argument("--run-dir", help="logs and the workers' checkpoints (default: beside --out, OUT.run/)")
    group.add_argument("--world", type=int_in(0), default=0,
                       help="the first world of the run seed to play (the batch plays worlds WORLD.. WORLD+B-1)")
    group.add_argument("--view", action="store_true", help="the world publishes the whole grid (igrl watch)")
    group.add_argument("--max-restarts", type=int_in(0), default=DEFAULT_MAX_RESTARTS,
                       help="deaths of the world or a worker survived: each stops every process, starts them "
                            "anew and rewinds the run to its last checkpoint (default %(default)s)")
    p.set_defaults(handler=run)


def add_job_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--curriculum", help="curriculum file, or the name of a shipped one (paper, paper-grow)")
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
    p.add_argument("--curve-out", help="also write the learning curve and summary as JSON here")
    p.add_argument("--checkpoint-every", type=int_in(1), default=10_000,
                   help="ticks between checkpoints written to --out (at the end of a try)")
    p.add_argument("--resume", metavar="CHECKPOINT", help="continue the interrupted run that wrote this checkpoint")
    p.add_argument("--json", action="store_true", help="machine-readable summary (docs/cli.md)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    add_seed(p)
    add_memory_limit(p)
    add_rules_arguments(p)


# ---------------------------------------------------------------- building the job


def curriculum_from(args: argparse.Namespace) -> Curriculum:
    width, height = grid_of(args)
    if args.try_ticks is None:
        args.try_ticks = min(DEFAULT_TRY_TICKS, args.then_ticks or args.ticks) or DEFAULT_TRY_TICKS
    if args.curriculum is None:
        if args.then_ticks:
            raise UsageError("--then-ticks goes with --curriculum; without one, give --ticks")
        if args.ticks % args.try_ticks:
            raise UsageError(f"--ticks {args.ticks} is not a whole number of tries of {args.try_ticks} "
                             "(--try-ticks)")
        if not fits(width, height, args.agents, args.cubes):
            raise UsageError(f"{args.agents} agents and {args.cubes} cubes do not fit a {width}x{height} grid")
        return random_placement(width, height, args.agents, args.cubes, args.try_ticks, args.ticks // args.try_ticks)
    curriculum = load_curriculum(args.curriculum, args.agents, args.cubes)
    for i, e in enumerate(curriculum.experiments):
        check_grid(e.width, e.height, f"{curriculum.source}: experiment {i + 1}")
    if args.then_ticks:
        tries, rest = divmod(args.then_ticks, args.try_ticks)
        if rest:
            raise UsageError(f"--then-ticks {args.then_ticks} is not a whole number of tries of {args.try_ticks}")
        curriculum = curriculum.then(args.try_ticks, tries)
    return curriculum


def learner_from(args: argparse.Namespace) -> LearnerSpec:
    if args.learner_config is None:
        spec = LearnerSpec(args.learner, {"alpha": args.alpha, "beta": args.beta} if args.learner == "olpomdp" else {})
    else:
        try:
            config = json.loads(args.learner_config)
        except json.JSONDecodeError as error:
            raise UsageError(f"--learner-config: not JSON: {error}") from None
        if not isinstance(config, dict):
            raise UsageError(f"--learner-config: expected a JSON object, got {args.learner_config!r}")
        spec = LearnerSpec(args.learner, config)
    factory(spec.name)  # unknown names and unloadable entry points fail now, and so do bad options:
    try:
        make_learner(spec, 1, 0, 0, np.zeros((1, N_REDUCED_OBSERVATIONS, N_ACTIONS)))
    except ValueError as error:
        raise UsageError(f"--learner {spec.name}: {error}") from None
    if args.start is None:
        try:
            make_learner(spec, 1, 0, 0, None)
        except ValueError as error:
            raise UsageError(f"--learner {spec.name}: {error}; give them with --start PARAMS") from None
    return spec


def config_from(args: argparse.Namespace, batch: int, first_world: int) -> RunConfig:
    curriculum = curriculum_from(args)
    learner = learner_from(args)
    if args.window is None:
        args.window = min(DEFAULT_WINDOW, curriculum.total_ticks)
    elif args.window > curriculum.total_ticks:
        raise UsageError(f"--window {args.window} is longer than the run ({curriculum.total_ticks} ticks): the "
                         "learning curve would have no point; give a --window of at most the run's ticks")
    agents = max(len(e.agent_colours) for e in curriculum.experiments)
    width = max(e.width for e in curriculum.experiments)
    height = max(e.height for e in curriculum.experiments)
    longest_try = max(e.ticks for e in curriculum.experiments)
    check_memory(batch, agents, width, height, LEARNING_TABLES, args.max_memory, "--batch (or the agents, the grid or "
                 "the ticks per try)", longest_try)
    start = params.load(args.start) if args.start else None
    if start is not None:
        start.for_roster(curriculum.agent_colours, 1)  # a file without the colours needed fails now
    return RunConfig(curriculum, args.seed, batch, first_world, learner, rules_from(args), args.window, start,
                     Path(args.out), args.checkpoint_every)


def checked_outputs(args: argparse.Namespace, more: list[tuple[str, str]] = ()) -> tuple[Path, Path | None]:
    """The output files, checked (and their directories made) last, once all else is valid;
    `more` are other (path, option) a runtime will write."""
    try:
        out = check_output(args.out, "--out")
        curve = check_output(args.curve_out, "--curve-out")
        for path, option in more:
            check_output(path, option)
    except OutputPathError as error:
        raise UsageError(str(error)) from None
    if curve is not None and curve.resolve() == out.resolve():
        raise UsageError("--curve-out and --out name the same file")
    if args.resume is None or Path(args.resume).resolve() != out.resolve():
        _refuse_to_overwrite_a_checkpoint(out)
    return out, curve


def _refuse_to_overwrite_a_checkpoint(out: Path) -> None:
    """An unfinished run's checkpoint is work: it is replaced only by continuing that run."""
    if not out.is_file():
        return
    try:
        meta = params.load(out).meta
    except ParamsFileError:
        return  # not a parameter file: an ordinary output to replace
    if meta.get("complete", True) is False:
        raise UsageError(f"--out {out}: holds the checkpoint of an unfinished run (tick {meta.get('ticks')}); "
                         f"continue it with --resume {out}, or remove the file, or choose another --out")


def resumed(args: argparse.Namespace, config: RunConfig) -> params.PolicyTables | None:
    """The checkpoint to continue from, checked against this command's run before any work."""
    if args.resume is None:
        return None
    checkpoint = params.load(args.resume)
    if checkpoint.meta.get("complete", True) or "resume" not in checkpoint.meta:
        raise UsageError(f"--resume {args.resume}: not the checkpoint of an unfinished run (it holds finished "
                         "tables); give the --out of an interrupted igrl train or run")
    saved, current = checkpoint.meta["resume"].get("identity", {}), config.identity()
    differ = [k for k in sorted(set(saved) | set(current)) if saved.get(k) != current.get(k)]
    if differ:
        raise UsageError(f"--resume {args.resume}: the checkpoint was written by another run: its "
                         f"{', '.join(differ)} differ from this command's; resume with the options of the run "
                         "that wrote it")
    return checkpoint


# ---------------------------------------------------------------- running it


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


def execute(args: argparse.Namespace, config: RunConfig, runtime_factory, label: str, extra: dict,
            more_outputs: list[tuple[str, str]] = (), max_restarts: int = 0) -> int:
    """Run the job on the runtime `runtime_factory()` builds, once everything is checked,
    supervised (`orchestrator.supervision`: up to `max_restarts` deaths of its processes);
    write the outputs."""
    resume = resumed(args, config)
    out, curve_path = checked_outputs(args, more_outputs)
    total = config.curriculum.total_ticks
    first_tick = resume.meta["ticks"] if resume is not None else 0
    meter = Progress(label, total, not args.quiet, done_before=first_tick)
    failed_checkpoint: list[OSError] = []

    runtimes = []  # the one running, then each restarted one

    def start():
        runtimes.append(runtime_factory())
        return runtimes[-1]

    def progress(tick: int, curve) -> None:
        last = f"{curve.efficiency[-1].mean:.1f} fusions/1000 ticks" if curve.efficiency else "no window yet"
        meter.update(tick, f"{last}, {len(runtimes[-1].agents)} agents")

    def restarting(death, checkpoint) -> None:
        meter.close()
        journal = getattr(runtimes[-1], "journal", None)
        if journal is not None:
            journal.write("died", process=death.child.name, how=death.how,
                          rewound_to=checkpoint.meta["ticks"] if checkpoint else 0)
        since = f"its last checkpoint (tick {checkpoint.meta['ticks']})" if checkpoint else "the start"
        print(f"igrl {args.command}: {death.child.name} {death.how}; every process starts anew and the run rewinds "
              f"to {since}", file=sys.stderr, flush=True)

    def checkpoint_failed(error: OSError) -> None:
        if not failed_checkpoint:
            meter.close()
            print(f"igrl {args.command}: warning: cannot write the checkpoint {out}: {error.strerror or error}; "
                  "going on (an older checkpoint, if any, stays in place)", file=sys.stderr)
        failed_checkpoint.append(error)

    began = time.perf_counter()
    with stop_on_signals() as stop:
        try:
            result = supervise(config, start, resume, max_restarts, restarting, stop=stop, on_progress=progress,
                               on_checkpoint_error=checkpoint_failed)
        except Unrecoverable as failure:
            meter.close()
            kept = (f"the last checkpoint (tick {failure.last.meta['ticks']}) is in {out}; continue with the same "
                    f"command and --resume {out}" if failure.last is not None and not failure.last.meta["complete"]
                    and out.is_file() else "no checkpoint was written")
            print(f"igrl {args.command}: error: {failure}, more than --max-restarts {max_restarts}; {kept} "
                  f"(logs in {extra.get('run_dir', 'the run folder')}/logs/)", file=sys.stderr)
            return EXIT_RUNTIME
        except Interrupted as interrupted:
            meter.close()
            where = str(out)
            if failed_checkpoint:
                where = save_elsewhere(args, out, interrupted.result.tables)
                if where is None:
                    return EXIT_RUNTIME
            write_curve(args, curve_path, summary(args, config, interrupted.result, Path(where),
                                            time.perf_counter() - began, extra))
            print(f"igrl {args.command}: interrupted at tick {interrupted.tick} of {total}; the checkpoint is in "
                  f"{where}; continue with the same command and --resume {where}", file=sys.stderr)
            return EXIT_INTERRUPTED
        except KeyboardInterrupt:
            meter.close()
            written = out.is_file() and out.stat().st_mtime >= time.time() - (time.perf_counter() - began)
            kept = (f"the last checkpoint is in {out} (continue with --resume {out})" if written and
                    not failed_checkpoint else "no checkpoint was written")
            print(f"igrl {args.command}: stopped at once; {kept}", file=sys.stderr)
            return EXIT_INTERRUPTED
    meter.close()
    try:
        params.save(out, result.tables)
        saved = out
    except OSError as error:
        print(f"igrl {args.command}: error: --out {out}: cannot write the parameters: {error.strerror or error}",
              file=sys.stderr)
        where = save_elsewhere(args, out, result.tables)
        if where is None:
            return EXIT_RUNTIME
        saved = Path(where)
    data = summary(args, config, result, saved, time.perf_counter() - began, extra)
    failed = write_curve(args, curve_path, data)
    final = result.curve.efficiency[-1] if result.curve.efficiency else None
    text = (f"{label}: {config.batch} world(s) x {len(result.tables.colours)} agents, {total} ticks "
            f"({len(config.curriculum.experiments)} experiments) in {data['seconds']:.1f} s\n"
            f"efficiency over the last {config.window} ticks (fusions per 1000 ticks, mean [95% CI] over worlds): "
            f"{final if final else 'no full window'}\nsaved {saved}")
    emit(args, data, text)
    return EXIT_RUNTIME if failed or saved != out else 0


def save_elsewhere(args: argparse.Namespace, out: Path, tables: params.PolicyTables) -> str | None:
    """--out cannot be written (a full disk): the tables go to the temporary directory
    instead, and the user is told where; None when that fails too."""
    fd, fallback = tempfile.mkstemp(prefix=f"igrl-{out.stem}-", suffix=out.suffix or ".npz")
    os.close(fd)
    try:
        params.save(fallback, tables)
    except OSError as error:
        Path(fallback).unlink(missing_ok=True)
        print(f"igrl {args.command}: error: the parameters could not be saved anywhere ({out}: no room or no "
              f"access; {fallback}: {error.strerror or error}); free some space and run again", file=sys.stderr)
        return None
    print(f"igrl {args.command}: the parameters were saved to {fallback} instead of {out}", file=sys.stderr)
    return fallback


def summary(args, config: RunConfig, result: TrainResult, out: Path, seconds: float, extra: dict) -> dict:
    final = result.curve.efficiency[-1] if result.curve.efficiency else None
    return {
        "params": str(out), "complete": result.complete, "ticks": result.tables.meta["ticks"],
        "batch": config.batch, "first_world": config.first_world, "seed": config.seed,
        "world_seeds": result.tables.meta["world_seeds"],
        "seconds": round(seconds, 2), "experiments": result.experiments,
        "final_efficiency": final.as_dict() if final else None, "curve": result.curve.as_dict(), **extra,
        "provenance": provenance(),
    }


def write_curve(args: argparse.Namespace, path: Path | None, data: dict) -> bool:
    """Write the curve file atomically; on failure say so (the params are safe) and return True."""
    if path is None:
        return False
    try:
        write_atomically(path, json.dumps(finite_json(data), indent=2, allow_nan=False) + "\n")
    except OSError as error:
        print(f"igrl {args.command}: error: --curve-out {path}: cannot be written: {error.strerror or error}; "
              f"the parameters are in {data['params']}", file=sys.stderr)
        return True
    return False


def train(args: argparse.Namespace) -> int:
    if args.replica is not None and args.batch is not None:
        raise UsageError("give at most one of --batch and --replica (--replica B plays world B of the run alone)")
    batch, first = (1, args.replica) if args.replica is not None else (args.batch or DEFAULT_BATCH, 0)
    config = config_from(args, batch, first)
    return execute(args, config, lambda: InProcessRuntime(config.world_seeds(), config.rules), "train",
                   {"runtime": "in-process"})


def run(args: argparse.Namespace) -> int:
    from ..zenoh_runtime import RuntimeFailure, ZenohRuntime

    config = config_from(args, args.batch or DEFAULT_BATCH, args.world)
    where = args.listen or (DEFAULT_ENDPOINT if _port_free(DEFAULT_ENDPOINT) else free_loopback_endpoint())
    run_dir = Path(args.run_dir) if args.run_dir else Path(f"{args.out}.run")
    secret = run_secret.from_environment() or run_secret.new_secret()  # one for the run, restarts included
    started = []

    def start():
        if not started:  # every check passed: the run begins
            write_run_file(run_dir, config, args.start, Path(args.out))  # what igrl replay plays again
        for attempt in range(5 if started else 1):  # a restarted world may find its port still held a moment
            try:
                runtime = ZenohRuntime(args.run_id, args.seed, config.rules, run_dir, where, world=args.world,
                                       deadline=args.deadline, max_misses=args.max_misses,
                                       checkpoint_every=args.checkpoint_every, view=args.view, batch=config.batch,
                                       secret=secret)
                break
            except RuntimeFailure:
                if attempt == 4 or not started:
                    raise
                time.sleep(1.0)
        started.append(runtime)
        if not args.quiet:  # once the world is up
            print(f"igrl run {args.run_id}: world service at {where}; attach more agents with:\n"
                  f"  igrl attach {args.run_id} --connect {where} --secret-file {runtime.secret_file} --colour yellow "
                  "--copy-from 0\n"
                  f"logs and worker checkpoints in {run_dir}/", file=sys.stderr, flush=True)
        return runtime

    return execute(args, config, start, f"run {args.run_id}",
                   {"runtime": "zenoh", "run_id": args.run_id, "endpoint": where, "run_dir": str(run_dir)},
                   more_outputs=[(str(run_dir / "logs" / "world.log"), "--run-dir")], max_restarts=args.max_restarts)


def _port_free(where: str) -> bool:
    import socket

    host, _, port = where.partition("/")[2].rpartition(":")
    with socket.socket() as s:
        try:
            s.bind((host, int(port)))
        except OSError:
            return False
    return True
