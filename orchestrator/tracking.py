"""TensorBoard scalars of a learning curve: one point per curve window, at the step of the
window's last tick, with the tags

    efficiency        fusions per 1000 ticks in the window, mean over the worlds
    fusions           fusions in the window, all worlds together
    agents            agents learning (at the end of the window)
    ticks_per_second  ticks of the run per wall-clock second since the point before

The writer is tensorboardX, an optional extra (`pip install 'igrl[tracking]'`): the files are
TensorBoard's own event files (TFRecords of Event protobufs), which `tensorboard --logdir DIR`
reads as they grow."""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from agent_worker.params import OutputPathError

from .checks import UsageError, check_output
from .training import Curve

HOW = "pip install 'igrl[tracking]'"
TAGS = ("efficiency", "fusions", "agents", "ticks_per_second")


@dataclass(frozen=True)
class Point:
    """One window of a curve; a field left None is not written."""

    tick: int
    efficiency: float
    fusions: int | None = None
    agents: int | None = None
    ticks_per_second: float | None = None


def check_folder(folder: str | os.PathLike, option: str = "--tensorboard") -> Path:
    """The folder, made if need be and writable, and the writer importable: refused with one line
    (UsageError) naming `option` otherwise."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        raise UsageError(f"{option} {folder}: TensorBoard scalars need the tracking extra: {HOW}") from None
    try:
        check_output(str(Path(folder) / "events"), option)
    except OutputPathError as error:
        raise UsageError(str(error)) from None
    return Path(folder)


class Scalars:
    """An event file in `folder`, points added as they come.  Points at or before tick `after`
    (a resumed run's, already written by the run it resumes) are left out, and so are those a
    rewound run plays again."""

    def __init__(self, folder: str | os.PathLike, after: int = -1) -> None:
        from tensorboardX import SummaryWriter

        # A name of its own for every file: tensorboardX names one by the second and the host, and a
        # second writer in the same second (a job resumed at once) would write over the first's file.
        self.writer = SummaryWriter(logdir=str(check_folder(folder)), flush_secs=10,
                                    filename_suffix=f".{os.getpid()}.{uuid.uuid4().hex[:8]}")
        self.last = after
        self.clock = (max(after, 0), time.monotonic())

    def add(self, point: Point) -> None:
        if point.tick <= self.last:
            return
        for tag in TAGS:
            value = getattr(point, tag)
            if value is not None:
                self.writer.add_scalar(tag, value, global_step=point.tick)
        self.last = point.tick

    def follow(self, tick: int, curve: Curve, agents: int) -> None:
        """After a try that ended at `tick`: the curve's windows not written yet."""
        new = [i for i, t in enumerate(curve.ticks) if t > self.last]
        if not new:
            return
        now = time.monotonic()
        since, then = self.clock
        rate = (tick - since) / max(now - then, 1e-9)
        for i in new:
            mean = curve.efficiency[i].mean
            fusions = round(mean * curve.efficiency[i].n * curve.window / 1000)
            self.add(Point(curve.ticks[i], mean, fusions, agents, rate))
        self.clock = (tick, now)

    def rewound(self, tick: int) -> None:
        """The run starts again from its checkpoint at `tick` (its processes restarted)."""
        self.clock = (tick, time.monotonic())

    def close(self) -> None:
        self.writer.close()


def write_points(points: Iterable[Point], folder: str | os.PathLike) -> Path:
    """The points of a curve, in order, into a new event file in `folder`."""
    scalars = Scalars(folder)
    try:
        for point in points:
            scalars.add(point)
    finally:
        scalars.close()
    return Path(folder)
