"""Running a job of learning: `train` in this process, `run` over a world service and one
worker process per agent (zenoh), both supervised by `orchestrator.supervision`.

Everything is checked before the first tick (`orchestrator.job_setup`).  During the job the
params file (`out`) is rewritten atomically every `checkpoint_every` ticks as a checkpoint;
when `stop` is set the current try finishes, a checkpoint and the curve file are written and
the job returns unfinished; a job given `resume=OUT` continues exactly where it stopped.  What a
person would be told on the way goes to a `Reporter` (the command line's prints it); the
`Training` returned records the same facts.
"""

from __future__ import annotations

import json
import os
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from agent_worker import params
from agent_worker.params import PolicyTables, write_atomically
from protocol import secret as run_secret
from protocol.provenance import provenance
from protocol.session import DEFAULT_ENDPOINT, free_loopback_endpoint

from .checks import UsageError, finite_json
from .configs import TrainConfig, ZenohConfig
from .curriculum import chosen, to_toml
from .figures import draw_auto, draw_curve
from .inprocess import InProcessRuntime
from .job_setup import checked_outputs, resumed, run_config
from .replay import write_run_file
from .runtime import Runtime
from .stats import Interval
from .supervision import supervise
from .tracking import Scalars
from .training import Curve, Interrupted, RunConfig, TrainResult


class ParamsNotSaved(RuntimeError):
    """The learned tables could be written neither to `out` nor to the temporary directory."""


class Reporter:
    """What happens during a job, for whoever shows it; here every method does nothing."""

    def begin(self, total: int, done_before: int) -> None:
        """The job starts: `total` ticks in all, `done_before` of them played before (a resume)."""

    def progress(self, tick: int, curve: Curve, agents: int) -> None:
        """A try ended at `tick`, with `agents` agents."""

    def world_up(self, run_id: str, endpoint: str, secret_file: Path, run_dir: Path) -> None:
        """`run`: the world service of the run (or of a restart) is up."""

    def restarting(self, process: str, how: str, checkpoint: PolicyTables | None) -> None:
        """A process died; the world and what died start anew and the job rewinds to `checkpoint` (None: the start)."""

    def checkpoint_failed(self, out: Path, error: OSError) -> None:
        """The first checkpoint that could not be written; the job goes on."""

    def params_not_written(self, out: Path, error: OSError) -> None:
        """The final tables could not be written to `out`; they go to the temporary directory."""

    def saved_elsewhere(self, fallback: Path, out: Path) -> None:
        """The tables were written to `fallback` instead of `out`."""

    def output_not_written(self, what: str, error: OSError, params: Path | None) -> None:
        """An output beside the tables (`what`: '--curve-out PATH') could not be written."""


@dataclass
class Training:
    """A job's outcome: the learned tables and curve, and what was written where."""

    result: TrainResult
    config: RunConfig
    """The curriculum loop's config the job played."""
    summary: dict
    """The curve file's object (`igrl train --json`, docs/cli.md)."""
    params: Path | None
    """Where the tables were saved: `out`, a fallback after a write failure, or None (no `out`)."""
    interrupted_at: int | None = None
    """The tick the job stopped at on request (None: it played the whole curriculum)."""
    outputs_failed: bool = False
    """An output beside the tables (the curve file) could not be written."""
    checkpoint_errors: list[OSError] = field(default_factory=list)

    @property
    def tables(self) -> PolicyTables:
        return self.result.tables

    @property
    def curve(self) -> Curve:
        return self.result.curve

    @property
    def complete(self) -> bool:
        return self.result.complete

    @property
    def final_efficiency(self) -> Interval | None:
        """The curve's last point (fusions per 1000 ticks, mean and interval over the worlds)."""
        return self.curve.efficiency[-1] if self.curve.efficiency else None


def train(job: TrainConfig, *, stop: threading.Event | None = None, reporter: Reporter | None = None) -> Training:
    """The job in this process, batched over `job.batch` worlds."""
    config = run_config(job)
    return execute(job, config, lambda _previous: InProcessRuntime(config.world_seeds(), config.rules),
                   {"runtime": "in-process"}, stop=stop, reporter=reporter)


def run_dir_of(job: TrainConfig, zenoh: ZenohConfig) -> Path:
    """The run's folder: given, or OUT.run beside the job's params file."""
    return Path(zenoh.run_dir) if zenoh.run_dir is not None else Path(f"{job.out}.run")


def run(job: TrainConfig, zenoh: ZenohConfig = ZenohConfig(), *, stop: threading.Event | None = None,
        reporter: Reporter | None = None) -> Training:
    """The job over a world service of `job.batch` worlds and one worker process per agent,
    on zenoh; a death of the world or a worker restarts every process and rewinds the job to
    its last checkpoint, at most `zenoh.max_restarts` times (then `Unrecoverable`)."""
    from .zenoh_runtime import RuntimeFailure, ZenohRuntime

    config = run_config(job)
    if job.out is None:
        raise UsageError("--out: a run over processes writes its parameters and checkpoints; give a params file")
    reporter = reporter or Reporter()
    where = zenoh.listen or (DEFAULT_ENDPOINT if _port_free(DEFAULT_ENDPOINT) else free_loopback_endpoint())
    run_dir = run_dir_of(job, zenoh)
    secret = run_secret.from_environment() or run_secret.new_secret()  # one for the run, restarts included
    started: list[ZenohRuntime] = []

    def start(previous: ZenohRuntime | None) -> ZenohRuntime:
        if not started:  # every check passed: the run begins
            write_run_file(run_dir, config, None if job.start is None else str(job.start), Path(job.out))
        standing_by = [] if previous is None else previous.stand_down()  # its workers rejoin the new world
        for attempt in range(5 if started else 1):  # a restarted world may find its port still held a moment
            try:
                runtime = ZenohRuntime(zenoh.run_id, job.seed, config.rules, run_dir, where, world=job.world,
                                       deadline=zenoh.deadline, max_misses=zenoh.max_misses,
                                       checkpoint_every=job.checkpoint_every, view=zenoh.view, batch=config.batch,
                                       local_link=zenoh.local_link, secret=secret,
                                       standing_by=[c for c in standing_by if c.process.poll() is None],
                                       labels_from=0 if previous is None else previous.launched)
                break
            except RuntimeFailure:
                if attempt == 4 or not started:
                    raise
                time.sleep(1.0)
        started.append(runtime)
        reporter.world_up(zenoh.run_id, where, runtime.secret_file, run_dir)
        return runtime

    return execute(job, config, start,
                   {"runtime": "zenoh", "run_id": zenoh.run_id, "endpoint": where, "run_dir": str(run_dir)},
                   more_outputs=[(str(run_dir / "logs" / "world.log"), "--run-dir")],
                   max_restarts=zenoh.max_restarts, stop=stop, reporter=reporter)


def execute(job: TrainConfig, config: RunConfig, start_runtime, extra: dict, more_outputs: list[tuple[str, str]] = (),
            max_restarts: int = 0, stop: threading.Event | None = None,
            reporter: Reporter | None = None) -> Training:
    """Play the job on the runtimes `start_runtime(previous)` builds, once everything is checked,
    supervised (up to `max_restarts` deaths of its processes); write the outputs."""
    reporter = reporter or Reporter()
    resume = resumed(job, config)
    out, curve_path = checked_outputs(job, more_outputs)
    first_tick = resume.meta["ticks"] if resume is not None else 0
    reporter.begin(config.curriculum.total_ticks, first_tick)
    failed_checkpoints: list[OSError] = []
    runtimes: list[Runtime] = []  # the one running, then each restarted one
    scalars = Scalars(job.tensorboard, after=first_tick) if job.tensorboard is not None else None

    def start(previous: Runtime | None) -> Runtime:
        runtimes.append(start_runtime(previous))
        return runtimes[-1]

    def progress(tick: int, curve: Curve) -> None:
        agents = len(runtimes[-1].agents)
        if scalars is not None:
            scalars.follow(tick, curve, agents)
        reporter.progress(tick, curve, agents)

    def restarting(death, checkpoint: PolicyTables | None) -> None:
        rewound_to = checkpoint.meta["ticks"] if checkpoint else 0
        journal = getattr(runtimes[-1], "journal", None)
        if journal is not None:
            journal.write("died", process=death.child.name, how=death.how, rewound_to=rewound_to)
        if scalars is not None:
            scalars.rewound(rewound_to)
        reporter.restarting(death.child.name, death.how, checkpoint)

    def checkpoint_failed(error: OSError) -> None:
        if not failed_checkpoints:
            reporter.checkpoint_failed(out, error)
        failed_checkpoints.append(error)

    began = time.perf_counter()
    try:
        result = supervise(config, start, resume, max_restarts, restarting, stop=stop, on_progress=progress,
                           on_checkpoint_error=checkpoint_failed)
    except Interrupted as interrupted:
        where = out
        if failed_checkpoints:
            where = save_elsewhere(out, interrupted.result.tables, reporter)
        data = summary(config, interrupted.result, where, time.perf_counter() - began, extra)
        failed = write_curve(curve_path, data, reporter) | write_auto(out, config, interrupted.result, reporter)
        return Training(interrupted.result, config, data, where, interrupted.tick, failed, failed_checkpoints)
    finally:
        if scalars is not None:
            scalars.close()
    saved = out
    if out is not None:
        try:
            params.save(out, result.tables)
        except OSError as error:
            reporter.params_not_written(out, error)
            saved = save_elsewhere(out, result.tables, reporter)
    data = summary(config, result, saved, time.perf_counter() - began, extra)
    failed = write_curve(curve_path, data, reporter) | write_auto(out, config, result, reporter)
    return Training(result, config, data, saved, None, failed, failed_checkpoints)


def save_elsewhere(out: Path, tables: PolicyTables, reporter: Reporter) -> Path:
    """`out` cannot be written (a full disk): the tables go to the temporary directory instead."""
    fd, fallback = tempfile.mkstemp(prefix=f"igrl-{out.stem}-", suffix=out.suffix or ".npz")
    os.close(fd)
    try:
        params.save(fallback, tables)
    except OSError as error:
        Path(fallback).unlink(missing_ok=True)
        raise ParamsNotSaved(f"the parameters could not be saved anywhere ({out}: no room or no access; {fallback}: "
                             f"{error.strerror or error}); free some space and run again") from None
    reporter.saved_elsewhere(Path(fallback), out)
    return Path(fallback)


def summary(config: RunConfig, result: TrainResult, out: Path | None, seconds: float, extra: dict) -> dict:
    final = result.curve.efficiency[-1] if result.curve.efficiency else None
    return {
        "params": None if out is None else str(out), "complete": result.complete,
        "ticks": result.tables.meta["ticks"], "batch": config.batch, "first_world": config.first_world,
        "seed": config.seed, "world_seeds": result.tables.meta["world_seeds"],
        "seconds": round(seconds, 2), "experiments": result.experiments,
        "final_efficiency": final.as_dict() if final else None, "curve": result.curve.as_dict(), **extra,
        **({"auto": {str(i): record for i, record in result.auto.items()}} if result.auto else {}),
        "provenance": provenance(),
    }


def write_curve(path: Path | None, data: dict, reporter: Reporter) -> bool:
    """Write the curve file atomically, and beside it its picture (PATH with .png) when
    matplotlib is there; on a failure tell the reporter (the params are safe) and return True."""
    if path is None:
        return False
    picture = path.with_suffix(".png")
    try:
        write_atomically(path, json.dumps(finite_json(data), indent=2, allow_nan=False) + "\n")
    except OSError as error:
        reporter.output_not_written(f"--curve-out {path}", error, data["params"])
        return True
    try:
        draw_curve(data, picture)
    except OSError as error:
        reporter.output_not_written(f"--curve-out {picture}", error, data["params"])
        return True
    return False


def auto_paths(out: Path) -> tuple[Path, Path]:
    """Beside the params file OUT of a run with an automatic curriculum: the starts it chose as a
    curriculum file (OUT.auto.toml, which trains the same tables again) and their figure (OUT.auto.png)."""
    return Path(f"{out}.auto.toml"), Path(f"{out}.auto.png")


def write_auto(out: Path | None, config: RunConfig, result: TrainResult, reporter: Reporter) -> bool:
    """The automatic curriculum's choices beside `out` (nothing without one, or without an
    automatic experiment); on a failure tell the reporter and return True."""
    if out is None or not result.auto:
        return False
    toml, picture = auto_paths(out)
    try:
        write_atomically(toml, to_toml(chosen(config.curriculum, result.auto)))
        draw_auto(result.auto, picture)
    except OSError as error:
        reporter.output_not_written(f"{toml} or {picture}", error, out)
        return True
    return False


def _port_free(where: str) -> bool:
    import socket

    host, _, port = where.partition("/")[2].rpartition(":")
    with socket.socket() as s:
        try:
            s.bind((host, int(port)))
        except OSError:
            return False
    return True
