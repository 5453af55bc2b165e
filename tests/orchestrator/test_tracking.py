"""Tracking: `--tensorboard DIR` scalars read back from the event files (framing and checksums
checked, tests/orchestrator/event_files.py) against the run's own curve, a resumed run's
points once each, the refusal without the extra; the curve's PNG beside its JSON."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from dataclasses import replace
from types import SimpleNamespace

import pytest

from orchestrator import api
from orchestrator.tracking import Point, write_points
from tests.orchestrator.event_files import events, records, scalars
from tests.orchestrator.igrl_process import IGRL, igrl, igrl_json

GROWING = """[[experiment]]
ticks = 10
tries = 20
map = '''
......
.YybB.
......
'''
[[experiment]]
ticks = 100
tries = 4
random = { width = 6, height = 6 }
agents = 4
cubes = 2
"""


def test_train_writes_a_scalar_of_each_tag_per_curve_window(tmp_path):
    (tmp_path / "grow.toml").write_text(GROWING)
    summary = igrl_json("train", "--curriculum", tmp_path / "grow.toml", "--batch", 3, "--window", 200, "--seed", 2,
                        "--out", tmp_path / "p.npz", "--tensorboard", tmp_path / "tb", "--quiet")
    found = scalars(tmp_path / "tb")
    ticks = summary["curve"]["ticks"]
    assert ticks == [200, 400, 600] and sorted(found) == ["agents", "efficiency", "fusions", "ticks_per_second"]
    assert all([step for step, _ in points] == ticks for points in found.values())
    means = [e["mean"] for e in summary["curve"]["efficiency"]]
    assert [value for _, value in found["efficiency"]] == pytest.approx(means, rel=1e-6)  # float32 in the file
    assert [value for _, value in found["fusions"]] == [round(m * 3 * 200 / 1000) for m in means]
    assert found["fusions"][0][1] > 0
    assert [value for _, value in found["agents"]] == [2, 4, 4]  # the group grew at tick 200
    assert all(value > 0 for _, value in found["ticks_per_second"])


def test_a_resumed_job_adds_each_window_once(tmp_path):
    stop = threading.Event()

    class StopAtTick300(api.Reporter):
        def progress(self, tick, curve, agents):
            if tick == 300:
                stop.set()

    job = api.TrainConfig(ticks=600, try_ticks=100, width=5, height=5, batch=2, window=100, out=tmp_path / "p.npz",
                          tensorboard=tmp_path / "tb")
    assert api.train(job, stop=stop, reporter=StopAtTick300()).interrupted_at == 300
    resumed = api.train(replace(job, resume=tmp_path / "p.npz"))
    found = scalars(tmp_path / "tb")
    assert len(list((tmp_path / "tb").glob("events.out.tfevents.*"))) == 2
    assert [step for step, _ in found["efficiency"]] == [100, 200, 300, 400, 500, 600] == resumed.curve.ticks
    assert [v for _, v in found["efficiency"]] == pytest.approx([e.mean for e in resumed.curve.efficiency], rel=1e-6)


def test_write_points_leaves_out_what_a_point_does_not_have(tmp_path):
    write_points([Point(1000, 12.5, agents=2), Point(2000, 20.0, 40)], tmp_path / "tb")
    (path,) = (tmp_path / "tb").glob("events.out.tfevents.*")
    assert [e["scalars"] for e in events(path)[1:]] == [{"efficiency": 12.5}, {"agents": 2.0}, {"efficiency": 20.0},
                                                        {"fusions": 40.0}]
    assert len(records(path)) == 5


def test_a_corrupted_event_file_is_caught_by_the_reader(tmp_path):
    write_points([Point(1000, 12.5)], tmp_path / "tb")
    (path,) = (tmp_path / "tb").glob("events.out.tfevents.*")
    data = bytearray(path.read_bytes())
    data[-6] ^= 1
    path.write_bytes(bytes(data))
    with pytest.raises(AssertionError, match="bad data checksum"):
        records(path)


def without(module: str, *args) -> subprocess.CompletedProcess:
    """`igrl ARGS` in a Python where `module` cannot be imported, as where its extra is not installed."""
    code = (f"import sys; sys.modules[{module!r}] = None; from orchestrator.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=120)


def test_without_the_tracking_extra_tensorboard_is_refused_in_one_line_before_any_work(tmp_path):
    proc = without("tensorboardX", "train", "--ticks", 100, "--size", 5, "--out", tmp_path / "p.npz", "--tensorboard",
                   tmp_path / "tb")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == (f"igrl train: error: --tensorboard {tmp_path / 'tb'}: TensorBoard scalars need the "
                           "tracking extra: pip install 'igrl[tracking]'\n")
    assert list(tmp_path.iterdir()) == []


def test_the_tensorboard_folder_is_checked_with_the_outputs(tmp_path):
    (tmp_path / "file").write_text("")
    proc = igrl("train", "--ticks", 100, "--size", 5, "--out", tmp_path / "p.npz", "--tensorboard",
                tmp_path / "file" / "tb", check=False)
    assert proc.returncode == 2 and "--tensorboard" in proc.stderr and "is a file, not a directory" in proc.stderr
    assert not (tmp_path / "p.npz").exists()


def test_the_curve_is_drawn_beside_its_json(tmp_path):
    igrl("train", "--ticks", 400, "--try-ticks", 100, "--size", 5, "--window", 100, "--out", tmp_path / "p.npz",
         "--curve-out", tmp_path / "curve.json", "--quiet")
    picture = (tmp_path / "curve.png").read_bytes()
    assert picture[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(picture[16:20], "big"), int.from_bytes(picture[20:24], "big")
    assert width > 500 and height > 300
    assert json.loads((tmp_path / "curve.json").read_text())["ticks"] == 400


def test_without_matplotlib_the_json_alone_is_written(tmp_path):
    proc = without("matplotlib", "train", "--ticks", 200, "--try-ticks", 100, "--size", 5, "--out",
                   tmp_path / "p.npz", "--curve-out", tmp_path / "curve.json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "curve.json").is_file() and not (tmp_path / "curve.png").exists()


def test_a_curve_file_named_png_is_refused(tmp_path):
    proc = igrl("train", "--ticks", 100, "--size", 5, "--out", tmp_path / "p.npz", "--curve-out",
                tmp_path / "curve.png", check=False)
    assert proc.returncode == 2 and proc.stderr.startswith(f"igrl train: error: --curve-out {tmp_path / 'curve.png'}:")
    assert str(IGRL)  # the subprocesses above ran the installed igrl


def test_a_resumed_runs_first_rate_counts_the_ticks_it_played_itself(tmp_path, monkeypatch):
    """ticks_per_second of a run resumed at tick 5,000: (ticks since the resume) / (seconds since)."""
    pytest.importorskip("tensorboardX")
    from orchestrator import tracking
    from orchestrator.stats import Interval
    from orchestrator.training import Curve

    clock = iter([100.0, 102.0])  # the module's clock only (tensorboardX's threads keep the real one)
    monkeypatch.setattr(tracking, "time", SimpleNamespace(monotonic=lambda: next(clock)))
    written = tracking.Scalars(tmp_path / "tb", after=5000)
    curve = Curve(window=1000, batch=2, ticks=[5000, 6000], efficiency=[Interval(10.0, None, None, 2)] * 2)
    written.follow(6000, curve, agents=2)
    written.close()
    assert scalars(tmp_path / "tb")["ticks_per_second"] == [(6000, pytest.approx(500.0))]
