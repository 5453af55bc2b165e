"""The wheel as a user gets it: built from this checkout (pip wheel, without build isolation,
so nothing is downloaded), installed into a fresh virtual environment, and run with no C
compiler about and from outside the checkout, it loads its own compiled kernels and learns
exactly the parameters the source install learns.  Built with no compiler, it leaves the
kernels out and says so."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

CHECKOUT = Path(__file__).resolve().parents[1]
SOURCE_IGRL = Path(sys.executable).with_name("igrl")
PIP = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
# A map to learn a first push on, then random placement with more agents: 3500 ticks in 4 worlds.
CURRICULUM = """\
[[experiment]]
ticks = 50
tries = 30
map = '''
......
.YybB.
......
'''
[[experiment]]
ticks = 500
tries = 4
random = { width = 8, height = 8 }
agents = 4
cubes = 4
"""
TRAIN = ["train", "--curriculum", "curriculum.toml", "--batch", "4", "--seed", "11", "--quiet", "--out", "params.npz"]


def run(*command, **kwargs) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(c) for c in command], capture_output=True, text=True, timeout=120, **kwargs)
    assert proc.returncode == 0, f"{' '.join(map(str, command))} failed ({proc.returncode}):\n{proc.stderr}"
    return proc


def copy_of_checkout(to: Path) -> Path:
    """The working tree, what the source install runs, less what builds and runs leave: a build
    of its own, which leaves no build/ in the checkout."""
    shutil.copytree(CHECKOUT, to, ignore=shutil.ignore_patterns(
        ".git", ".venv*", "build", "runs", "*.egg-info", "__pycache__", ".pytest_cache", "*.so"))
    return to


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the installed igrl, its python, the environment to run them in) in a fresh venv."""
    tmp = tmp_path_factory.mktemp("wheel")
    try:
        source = copy_of_checkout(tmp / "source")
        run(*PIP, "wheel", "--no-deps", "--no-build-isolation", "--no-cache-dir", "-w", tmp / "dist", source)
        (wheel,) = (tmp / "dist").glob("igrl-*.whl")
        if not [n for n in zipfile.ZipFile(wheel).namelist() if n.endswith((".so", ".pyd"))]:
            pytest.skip("no C compiler could build the kernels here, so the wheel holds none (the build without a "
                        "compiler is tested below)")

        environment = tmp / "venv"
        venv.create(environment, with_pip=False)
        bin_dir = environment / ("Scripts" if os.name == "nt" else "bin")
        python = bin_dir / ("python.exe" if os.name == "nt" else "python")
        run(*PIP, "--python", python, "install", "--no-deps", "--no-index", "--no-cache-dir", wheel)
        # The dependencies (numpy, zenoh, msgpack) from this environment, added after the install so that
        # pip never sees the source install of igrl; site does not read the .pth files of a directory a
        # .pth file adds, so that install's editable finder stays out.
        site_packages = run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])").stdout.strip()
        ours = dict.fromkeys(sysconfig.get_paths()[kind] for kind in ("purelib", "platlib"))
        (Path(site_packages) / "igrl-deps.pth").write_text("".join(f"{p}\n" for p in ours))

        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "IGRL_PURE_PYTHON")}
        env["CC"] = "/bin/false"  # no compiler: the wheel must not need one
        yield bin_dir / "igrl", python, env, tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def test_the_installed_wheel_runs_its_own_compiled_kernels(installed):
    igrl, python, env, tmp = installed
    where = run(python, "-c", "import protocol, world_service._kernel as k, agent_worker._tabular as t; "
                "print(protocol.__file__, k.__file__, t.__file__, sep='\\n')", cwd=tmp, env=env).stdout.split()
    assert all(Path(p).is_relative_to(tmp / "venv") for p in where), where
    version = run(igrl, "--version", cwd=tmp, env=env).stdout.strip()
    assert version == f"igrl {metadata.version('igrl')} (kernels: compiled)"  # no commit: no checkout


def test_the_installed_wheel_learns_what_the_source_install_learns(installed):
    igrl, _, env, tmp = installed
    tables = {}
    for name, command in (("wheel", igrl), ("source", SOURCE_IGRL)):
        folder = tmp / f"run-{name}"
        folder.mkdir()
        (folder / "curriculum.toml").write_text(CURRICULUM)
        run(command, *TRAIN, cwd=folder, env=env)
        with np.load(folder / "params.npz") as data:
            tables[name] = data["theta"], data["colours"]
    (theta, colours), (source_theta, source_colours) = tables["wheel"], tables["source"]
    assert theta.shape == (4, 4, 256, 4) and np.abs(theta).sum() > 0  # it learned something
    assert np.array_equal(theta, source_theta) and np.array_equal(colours, source_colours)


@pytest.fixture
def scratch(tmp_path):
    """tmp_path, emptied afterwards (a copy of the checkout and a build in it)."""
    yield tmp_path
    shutil.rmtree(tmp_path, ignore_errors=True)


def test_without_a_compiler_the_build_leaves_the_kernels_out_and_says_so(scratch):
    source = copy_of_checkout(scratch / "source")
    built = run(*PIP, "wheel", "-v", "--no-deps", "--no-build-isolation", "--no-cache-dir", "-w", scratch / "dist",
                source, env={**os.environ, "CC": "/bin/false"})
    lines = [line.strip() for line in (built.stdout + built.stderr).splitlines()]
    said = [line for line in lines if line.startswith("igrl:")]
    assert said == ["igrl: the compiled kernels (world_service._kernel, agent_worker._tabular) were skipped, as they "
                    "could not be built here (no working C compiler, or see its errors above); igrl will run its "
                    "pure-Python fallback: the same results, 8 to 50 times slower (bench/bench_backends.py)"]
    (wheel,) = (scratch / "dist").glob("igrl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "world_service/engine.py" in names and not [n for n in names if n.endswith((".so", ".pyd"))]
