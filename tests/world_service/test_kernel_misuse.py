"""Python cannot crash the compiled kernels: the engine's state is read-only from outside, and
a kernel whose set-up failed (or never ran) refuses every call."""

from __future__ import annotations

import numpy as np
import pytest

from agent_worker.learners import Olpomdp, _tabular
from protocol.seeds import world_seeds
from world_service.engine import CubeWorld, _kernel


@pytest.mark.parametrize("name", ["grid", "agent_cell", "cube_cell", "cube_left_tick", "cube_left_rank",
                                  "agent_colour", "agent_present", "cube_colour", "inner", "cell_x", "cell_y",
                                  "seeds"])
def test_the_engines_state_cannot_be_written_from_outside(name):
    world = CubeWorld(6, 6, world_seeds(1, 2), [0, 1], [0, 1])
    world.place_randomly()
    with pytest.raises(ValueError, match="read-only"):
        getattr(world, name)[...] = 10**9 if getattr(world, name).dtype.kind in "iu" else True
    world.step(np.zeros((2, 2), dtype=np.int64))  # and the world plays on


def test_a_world_kernel_whose_set_up_failed_refuses_calls():
    world = CubeWorld(6, 6, world_seeds(1, 1), [0, 1], [0, 1])
    kernel = world.kernel
    with pytest.raises(ValueError):
        kernel.__init__(2, 2, world._grid, world._agent_cell, world._cube_cell, world._cube_left_tick,
                        world._cube_left_rank, world._agent_colour, world._agent_present, world._cube_colour,
                        world._inner, world._blank, world._cell_x, world._cell_y, world._seeds, True, 5.0, 0)
    for call in (lambda: kernel.step(0, np.zeros(2, dtype=np.int64), np.zeros(2), np.zeros(1, dtype=np.int64)),
                 lambda: kernel.place(0), lambda: kernel.random_cells(0, 0, np.zeros(1, dtype=np.int64)),
                 lambda: kernel.perceive(np.zeros(2, dtype=np.int64))):
        with pytest.raises(RuntimeError, match="not set up"):
            call()
    with pytest.raises(RuntimeError, match="not set up"):
        _kernel.Kernel.__new__(_kernel.Kernel).place(0)


def test_a_learner_kernel_whose_set_up_failed_refuses_calls():
    learner = Olpomdp(np.zeros((1, 256, 4)), 1, 0, 0.1, 0.8)
    kernel = learner._kernel
    with pytest.raises(ValueError):
        kernel.__init__(99, 1, 256, 4, 0.1, 0.8, 1.0, *([np.zeros(1)] * 12))
    for call in (lambda: kernel.act(np.zeros(1, dtype=np.int64), 0), lambda: kernel.observe(np.zeros(1)),
                 lambda: kernel.begin_try(0)):
        with pytest.raises(RuntimeError, match="not set up"):
            call()
    with pytest.raises(RuntimeError, match="not set up"):
        _tabular.Tabular.__new__(_tabular.Tabular).begin_try(0)


# The reproductions of issue 13, run in a child process: a crash there fails the test instead of
# taking pytest down with it.
MISUSES = {
    "engine": """
import numpy as np
from protocol.seeds import world_seeds
from world_service.engine import CubeWorld
world = CubeWorld(6, 6, world_seeds(1, 2), [0, 1], [0, 1])
world.place_randomly()
world.add_agent(0)
world.remove_agent(1)
for name in CubeWorld._STATE:
    try:
        getattr(world, name)[...] = 10**9 if getattr(world, name).dtype.kind in "iu" else True
    except ValueError as e:
        assert "read-only" in str(e), e
    else:
        raise SystemExit(f"{name} was written")
world.step(np.zeros((2, 3), dtype=np.int64))
""",
    "learner": """
import numpy as np
from agent_worker.learners import Olpomdp
learner = Olpomdp(np.zeros((1, 256, 4)), 1, 0, 0.1, 0.8)
learner.act(np.zeros(1, dtype=np.int64), 0)
learner.set_params(np.zeros((1, 256, 4)))  # binds anew, locks again
learner.act(np.zeros(1, dtype=np.int64), 1)
for name in ("_obs", "_written"):
    try:
        getattr(learner, name)[...] = 10**12 if name == "_obs" else False
    except ValueError as e:
        assert "read-only" in str(e), e
    else:
        raise SystemExit(f"{name} was written")
learner.observe(np.ones(1))
learner.begin_try(2)
""",
}


@pytest.mark.parametrize("what", sorted(MISUSES))
def test_private_state_arrays_refuse_writes_and_the_kernel_plays_on(what):
    """The arrays the kernels index by (cells, object ids, observations, written rows) are
    locked also under their private names, and stay locked after the set-up that writes them."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", MISUSES[what]], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)
