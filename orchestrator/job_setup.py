"""Everything a job of `igrl train` or `igrl run` checks before its first tick: from its
`TrainConfig` to the `RunConfig` the curriculum loop plays (the curriculum, the learner, the
window, the memory it needs, the start tables), then the checkpoint to resume and the output
paths.  Each refusal is a UsageError naming the option and what would be accepted."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from agent_worker import params
from agent_worker.params import OutputPathError, ParamsFileError
from agent_worker.registry import LearnerSpec, factory, make_learner
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS
from world_service.rules import fits

from .checks import LEARNING_TABLES, UsageError, check_grid, check_memory, check_output
from .configs import DEFAULT_WINDOW, TrainConfig
from .curriculum import Curriculum, load_curriculum, random_placement
from .tracking import check_folder
from .training import DEFAULT_TRY_TICKS, RunConfig


def try_ticks_of(job: TrainConfig) -> int:
    """Ticks per try: given, or 1000, or the whole run when it is shorter."""
    if job.try_ticks is not None:
        return job.try_ticks
    return min(DEFAULT_TRY_TICKS, job.then_ticks or job.ticks) or DEFAULT_TRY_TICKS


def curriculum_of(job: TrainConfig) -> Curriculum:
    check_grid(job.width, job.height, f"--width {job.width} --height {job.height}")
    try_ticks = try_ticks_of(job)
    if job.curriculum is None:
        if job.then_ticks:
            raise UsageError("--then-ticks goes with --curriculum; without one, give --ticks")
        if job.ticks % try_ticks:
            raise UsageError(f"--ticks {job.ticks} is not a whole number of tries of {try_ticks} (--try-ticks)")
        if not fits(job.width, job.height, job.agents, job.cubes):
            raise UsageError(f"{job.agents} agents and {job.cubes} cubes do not fit a {job.width}x{job.height} grid")
        return random_placement(job.width, job.height, job.agents, job.cubes, try_ticks, job.ticks // try_ticks)
    curriculum = load_curriculum(job.curriculum, job.agents, job.cubes)
    for i, e in enumerate(curriculum.experiments):
        check_grid(e.width, e.height, f"{curriculum.source}: experiment {i + 1}")
    if job.then_ticks:
        tries, rest = divmod(job.then_ticks, try_ticks)
        if rest:
            raise UsageError(f"--then-ticks {job.then_ticks} is not a whole number of tries of {try_ticks}")
        curriculum = curriculum.then(try_ticks, tries)
    return curriculum


def learner_of(job: TrainConfig) -> LearnerSpec:
    if job.learner_config is None:
        spec = LearnerSpec(job.learner, {"alpha": job.alpha, "beta": job.beta} if job.learner == "olpomdp" else {})
    else:
        spec = LearnerSpec(job.learner, dict(job.learner_config))
    factory(spec.name)  # unknown names and unloadable entry points fail now, and so do bad options:
    try:
        make_learner(spec, 1, 0, 0, np.zeros((1, N_REDUCED_OBSERVATIONS, N_ACTIONS)))
    except ValueError as error:
        raise UsageError(f"--learner {spec.name}: {error}") from None
    if job.start is None:
        try:
            make_learner(spec, 1, 0, 0, None)
        except ValueError as error:
            raise UsageError(f"--learner {spec.name}: {error}; give them with --start PARAMS") from None
    return spec


def run_config(job: TrainConfig) -> RunConfig:
    """The curriculum loop's config of a job, every part of it checked."""
    curriculum = curriculum_of(job)
    learner = learner_of(job)
    window = job.window
    if window is None:
        window = min(DEFAULT_WINDOW, curriculum.total_ticks)
    elif window > curriculum.total_ticks:
        raise UsageError(f"--window {window} is longer than the run ({curriculum.total_ticks} ticks): the "
                         "learning curve would have no point; give a --window of at most the run's ticks")
    agents = max(len(e.agent_colours) for e in curriculum.experiments)
    width = max(e.width for e in curriculum.experiments)
    height = max(e.height for e in curriculum.experiments)
    longest_try = max(e.ticks for e in curriculum.experiments)
    check_memory(job.batch, agents, width, height, LEARNING_TABLES, job.max_memory, "--batch (or the agents, the "
                 "grid or the ticks per try)", longest_try)
    start = params.load(job.start) if job.start is not None else None
    if start is not None:
        start.for_roster(curriculum.agent_colours, 1)  # a file without the colours needed fails now
    return RunConfig(curriculum, job.seed, job.batch, job.world, learner, job.rules, window, start,
                     None if job.out is None else Path(job.out), job.checkpoint_every)


def resumed(job: TrainConfig, config: RunConfig) -> params.PolicyTables | None:
    """The checkpoint to continue from, checked against this job's run before any work."""
    if job.resume is None:
        return None
    checkpoint = params.load(job.resume)
    if checkpoint.meta.get("complete", True) or "resume" not in checkpoint.meta:
        raise UsageError(f"--resume {job.resume}: not the checkpoint of an unfinished run (it holds finished "
                         "tables); give the --out of an interrupted igrl train or run")
    saved, current = checkpoint.meta["resume"].get("identity", {}), config.identity()
    differ = [k for k in sorted(set(saved) | set(current)) if saved.get(k) != current.get(k)]
    if differ:
        raise UsageError(f"--resume {job.resume}: the checkpoint was written by another run: its "
                         f"{', '.join(differ)} differ from this command's; resume with the options of the run "
                         "that wrote it")
    return checkpoint


def checked_outputs(job: TrainConfig, more: list[tuple[str, str]] = ()) -> tuple[Path | None, Path | None]:
    """The output files (and the TensorBoard folder), checked (and their directories made) last,
    once all else is valid; `more` are other (path, option) the job will write."""
    try:
        out = check_output(None if job.out is None else str(job.out), "--out")
        curve = check_output(None if job.curve_out is None else str(job.curve_out), "--curve-out")
        for path, option in more:
            check_output(path, option)
    except OutputPathError as error:
        raise UsageError(str(error)) from None
    if curve is not None and out is not None and curve.resolve() == out.resolve():
        raise UsageError("--curve-out and --out name the same file")
    if curve is not None and curve.suffix == ".png":
        raise UsageError(f"--curve-out {curve}: the curve's picture goes beside the JSON, as the same name with "
                         ".png; give the JSON another name, such as curve.json")
    if job.tensorboard is not None:
        check_folder(job.tensorboard)
    if out is not None and (job.resume is None or Path(job.resume).resolve() != out.resolve()):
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
