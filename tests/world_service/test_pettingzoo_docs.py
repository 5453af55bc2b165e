"""The examples of docs/pettingzoo.md run as written, and the README shows the first one."""

import re
from pathlib import Path

import pytest

pytest.importorskip("pettingzoo")

ROOT = Path(__file__).resolve().parents[2]


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_the_random_agents_example_runs(capsys):
    exec(python_blocks(ROOT / "docs" / "pettingzoo.md")[0], {})
    assert re.search(r"\d+ fusions in 1000 ticks", capsys.readouterr().out)


def test_the_trainer_example_runs():
    pytest.importorskip("supersuit")
    namespace = {}
    first, second = python_blocks(ROOT / "docs" / "pettingzoo.md")[:2]
    exec(first, namespace)
    exec(second, namespace)
    assert namespace["observations"].shape == (32, 5)


def test_the_readme_shows_the_example():
    assert python_blocks(ROOT / "docs" / "pettingzoo.md")[0] in python_blocks(ROOT / "README.md")


def test_the_video_example_makes_frames_of_one_shape():
    """The video example runs as written but for moviepy, which is not installed here: its
    save_video is replaced by one that keeps the frames."""
    from world_service.pettingzoo import parallel_env

    saved = []
    namespace = {"parallel_env": parallel_env,
                 "save_video": lambda frames, folder, fps: saved.append((frames, folder, fps))}
    video = python_blocks(ROOT / "docs" / "pettingzoo.md")[2]
    import_line = "from gymnasium.utils.save_video import save_video\n"
    assert import_line in video
    exec(video.replace(import_line, ""), namespace)
    [(frames, folder, fps)] = saved
    assert len(frames) == 201 and {frame.shape for frame in frames} == {(160, 160, 3)} and fps == 10
