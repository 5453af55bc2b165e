"""agent_worker._tabular_py against the compiled agent_worker._tabular: bit for bit, every bound array, every
step, in every mode (and the backend selector picks the twin when told to)."""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agent_worker import _tabular_py, learners
from agent_worker.symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS, REDUCED_OF_RAW, TURNS_OF_RAW
from protocol.draws import Stream, key

_tabular = pytest.importorskip("agent_worker._tabular")

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("table", "written", "dirty", "e", "epoch", "w", "powers", "prefix", "obs", "actions", "pi", "last_grad")
REWARDS = np.array([0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.5, 3.0, -2.5, 1e3, -1e4, 1e6, 1e8])


def state(mode: int, n: int, n_obs: int, n_act: int, powers: np.ndarray, rng: np.random.Generator) -> dict:
    """The arrays a learner of `mode` binds (agent_worker.learners), with a random table."""
    rows = 0 if mode == _tabular.UNIFORM else n * n_obs
    state_rows = n * n_obs if mode == _tabular.OLPOMDP else 0
    theta = rng.normal(size=(rows, n_act)) * 2
    if mode == _tabular.OLPOMDP:  # theta0, A and B side by side
        table = np.zeros((rows, 3, n_act))
        table[:, 0] = theta
    else:
        table = theta
    return {"table": table, "written": np.zeros(state_rows, dtype=bool), "dirty": np.zeros(state_rows, dtype=np.int64),
            "e": np.zeros(n), "epoch": np.zeros(n, dtype=np.int64), "w": np.ones(n), "powers": powers,
            "prefix": key(rng.integers(0, 2**40, n).astype(np.uint64), Stream.ACTION, np.arange(n)),
            "obs": np.zeros(n, dtype=np.int64), "actions": np.zeros(n, dtype=np.int64), "pi": np.zeros((n, n_act)),
            "last_grad": np.zeros((n, n_act))}


def twins(mode: int, n: int, n_obs: int, n_act: int, alpha: float, beta: float, scale: float, arrays: dict):
    """The compiled kernel over `arrays` (positional) and the twin over copies of them (by keyword)."""
    mine = copy.deepcopy(arrays)
    compiled = _tabular.Tabular(mode, n, n_obs, n_act, alpha, beta, scale, *(arrays[k] for k in NAMES))
    pure = _tabular_py.Tabular(mode=mode, n=n, n_obs=n_obs, n_actions=n_act, alpha=alpha, beta=beta, scale=scale,
                               **mine)
    return compiled, pure, mine


def assert_same(a: dict, b: dict, when: str) -> None:
    for name in NAMES:
        assert np.array_equal(a[name], b[name]), (name, when)
        assert a[name].tobytes() == b[name].tobytes(), (name, when)  # bitwise: -0.0 is not 0.0


def powers_of(beta: float, length: int) -> np.ndarray:
    return beta ** np.arange(length, dtype=np.float64)


def drive(mode: int, beta: float, powers: np.ndarray, *, n: int = 7, n_obs: int = 9, n_act: int = 4,
          alpha: float = 0.3, scale: float = 1.0, ticks: int = 500, seed: int = 0) -> tuple[dict, dict]:
    """A long random run of both kernels (tries, act and act_raw, rewards of every size), compared at every step."""
    rng = np.random.default_rng(seed)
    arrays = state(mode, n, n_obs, n_act, powers, rng)
    compiled, pure, mine = twins(mode, n, n_obs, n_act, alpha, beta, scale, arrays)
    n_raw = 3 * n_obs
    reduced_of_raw = rng.integers(0, n_obs, n_raw)
    turns_of_raw = rng.integers(-n_act, 2 * n_act, n_raw)  # outside 0..n_act-1 too: C's % on negatives
    tick = 0
    for step in range(ticks):
        if step % 61 == 0 or rng.random() < 0.01:
            compiled.begin_try(tick)
            pure.begin_try(tick)
            assert_same(arrays, mine, f"begin_try {step}")
        if rng.random() < 0.5:
            obs = rng.integers(0, n_obs, n)
            compiled.act(obs, tick)
            pure.act(obs.copy(), tick)
        else:
            raw = rng.integers(0, n_raw, n)
            out_c, out_p = np.full(n, -7), np.full(n, -7)
            compiled.act_raw(raw, tick, reduced_of_raw, turns_of_raw, out_c)
            pure.act_raw(raw.copy(), tick, reduced_of_raw.copy(), turns_of_raw.copy(), out_p)
            assert np.array_equal(out_c, out_p), step
        assert_same(arrays, mine, f"act {step}")
        if rng.random() < 0.95:
            rewards = rng.choice(REWARDS, n) * np.where(rng.random(n) < 0.3, rng.random(n), 1.0)
            compiled.observe(rewards)
            pure.observe(rewards.copy())
            assert_same(arrays, mine, f"observe {step}")
        tick += int(rng.choice([1, 1, 1, 2, 5]))
    return arrays, mine


@pytest.mark.parametrize("beta", [0.0, 0.5, 0.85, 0.999])
def test_olpomdp_with_short_powers_renews_and_stays_identical(beta):
    arrays, _ = drive(_tabular.OLPOMDP, beta, powers_of(beta, 1 if beta == 0.0 else 13), seed=int(beta * 1000))
    if beta > 0.0:
        assert arrays["written"].any()


@pytest.mark.parametrize("beta", [0.5, 0.85, pytest.param(0.999, marks=pytest.mark.slow)])
def test_olpomdp_with_the_learners_powers_stays_identical(beta):
    """Epochs as long as the learner makes them: renewals come from the cancellation bound alone."""
    powers = learners.Olpomdp(np.zeros((1, 1, 2)), 0, 0, 0.1, beta)._powers
    drive(_tabular.OLPOMDP, beta, powers, n=5, n_obs=256, ticks=400, seed=7, alpha=0.15)


def test_renewals_happen_in_both_ways():
    """The short tables of the tests above renew by age, large rewards by the cancellation bound."""
    rng = np.random.default_rng(3)
    n, n_obs, n_act, beta = 4, 3, 3, 0.9
    arrays = state(_tabular.OLPOMDP, n, n_obs, n_act, powers_of(beta, 200), rng)
    compiled, pure, mine = twins(_tabular.OLPOMDP, n, n_obs, n_act, 0.2, beta, 1.0, arrays)
    for tick in range(150):
        obs = rng.integers(0, n_obs, n)
        compiled.act(obs, tick)
        pure.act(obs, tick)
        assert_same(arrays, mine, f"act {tick}")
        rewards = np.array([1e7, 0.0, 1.0, 0.0])
        compiled.observe(rewards)
        pure.observe(rewards)
        assert_same(arrays, mine, f"observe {tick}")
    # Agent 0 renewed by the bound (its epoch is recent), agent 1 never (no reward, 200 ticks not reached).
    assert arrays["epoch"][0] > 100 and arrays["epoch"][1] == 0


@pytest.mark.parametrize("scale", [1.0, 0.25, 7.5])
def test_frozen_with_a_scale(scale):
    drive(_tabular.FROZEN, 0.0, np.ones(1), scale=scale, n_act=5, seed=11)


@pytest.mark.parametrize("n_act", [2, 4, 16])
def test_uniform(n_act):
    drive(_tabular.UNIFORM, 0.0, np.ones(1), n_act=n_act, n_obs=N_REDUCED_OBSERVATIONS, ticks=100, seed=n_act)


@pytest.mark.parametrize("n_act", [2, 3, 16])
def test_olpomdp_action_counts(n_act):
    drive(_tabular.OLPOMDP, 0.85, powers_of(0.85, 9), n_act=n_act, ticks=200, seed=n_act)


def test_construction_recounts_dirty_from_written():
    """A kernel bound to a state with written rows takes them, in row order, as its dirty list."""
    rng = np.random.default_rng(5)
    n, n_obs, n_act = 3, 6, 4
    arrays = state(_tabular.OLPOMDP, n, n_obs, n_act, powers_of(0.7, 30), rng)
    arrays["written"][rng.random(n * n_obs) < 0.4] = True
    arrays["table"][arrays["written"], 1:] = rng.normal(size=(int(arrays["written"].sum()), 2, n_act))
    arrays["dirty"][:] = rng.integers(0, 1000, n * n_obs)  # stale: overwritten up to the count
    arrays["e"][:] = rng.normal(size=n)
    compiled, pure, mine = twins(_tabular.OLPOMDP, n, n_obs, n_act, 0.4, 0.7, 1.0, arrays)
    assert_same(arrays, mine, "construction")
    obs = rng.integers(0, n_obs, n)
    compiled.act(obs, 3)
    pure.act(obs, 3)
    compiled.observe(np.ones(n))
    pure.observe(np.ones(n))
    assert_same(arrays, mine, "observe")
    compiled.begin_try(4)
    pure.begin_try(4)
    assert_same(arrays, mine, "begin_try")
    assert not arrays["written"].any()


def test_the_learners_on_the_twin(monkeypatch):
    """The learners built on either kernel, driven by the symmetry's real tables, agree bit for bit."""
    rng = np.random.default_rng(9)
    n = 6
    theta = rng.normal(size=(n, N_REDUCED_OBSERVATIONS, N_ACTIONS))
    seeds, ids = rng.integers(0, 2**40, n).astype(np.uint64), np.arange(n)

    def build():
        return [learners.Olpomdp(theta, seeds, ids, 0.15, 0.85), learners.Olpomdp(theta, seeds, ids, 0.5, 0.0),
                learners.TabularPolicy(theta, seeds, ids, scale=2.0), learners.UniformRandom(n, seeds, ids)]

    compiled = build()
    monkeypatch.setattr(learners, "_tabular", _tabular_py)
    pure = build()
    assert all(isinstance(p._kernel, _tabular_py.Tabular) for p in pure)
    for c, p in zip(compiled, pure):
        for tick in range(300):
            if tick % 50 == 0:
                c.begin_try(tick)
                p.begin_try(tick)
            raw = rng.integers(0, len(REDUCED_OF_RAW), n)
            if tick % 3:
                assert np.array_equal(c.act_raw(raw, tick, REDUCED_OF_RAW, TURNS_OF_RAW),
                                      p.act_raw(raw, tick, REDUCED_OF_RAW, TURNS_OF_RAW))
            else:
                assert np.array_equal(c.act(REDUCED_OF_RAW[raw], tick), p.act(REDUCED_OF_RAW[raw], tick))
            rewards = rng.choice(REWARDS[:9], n)
            c.observe(rewards)
            p.observe(rewards)
            assert np.array_equal(c._pi, p._pi) and np.array_equal(c.theta, p.theta), (c.name, tick)
            if isinstance(c, learners.Olpomdp):
                assert np.array_equal(c.trace(), p.trace()), (c.name, tick)
                for name in ("_state", "_written", "_e", "_epoch_tick", "_w", "_last_grad"):
                    assert np.array_equal(getattr(c, name), getattr(p, name)), (c.name, name, tick)
        c.set_params(c.get_params())
        p.set_params(p.get_params())
        assert np.array_equal(c.theta, p.theta)


def calls(k, n: int):
    """The refused calls of a kernel of n agents, 8 observations, 4 actions (each raises before any change)."""
    ints = np.zeros(n, dtype=np.int64)
    read_only = ints.copy()
    read_only.flags.writeable = False
    return [
        lambda: k.act(np.zeros(n, dtype=np.int32), 0),
        lambda: k.act(np.zeros(2 * n, dtype=np.int64)[::2], 0),
        lambda: k.act(np.zeros(n + 1, dtype=np.int64), 0),
        lambda: k.act(np.full(n, 8), 0),
        lambda: k.act(np.full(n, -1), 0),
        lambda: k.observe(np.zeros(n, dtype=np.float32)),
        lambda: k.observe(np.zeros(n + 2)),
        lambda: k.act_raw(ints, 0, np.zeros(5, dtype=np.int64), np.zeros(5, dtype=np.int64), read_only),
        lambda: k.act_raw(np.full(n, 5), 0, np.zeros(5, dtype=np.int64), np.zeros(5, dtype=np.int64), ints.copy()),
        lambda: k.act_raw(ints, 0, np.full(5, 8), np.zeros(5, dtype=np.int64), ints.copy()),
        lambda: k.act_raw(ints, 0, np.zeros(5, dtype=np.int64), np.zeros(4, dtype=np.int64), ints.copy()),
        lambda: k.act_raw(ints, 0, np.zeros((5, 2), dtype=np.int64), np.zeros(5, dtype=np.int64), ints.copy()),
    ]


def refusal(call) -> tuple[type, str]:
    with pytest.raises((ValueError, TypeError)) as caught:
        call()
    return caught.type, str(caught.value)


def test_the_same_refusals_with_the_same_messages():
    rng = np.random.default_rng(2)
    n, n_obs, n_act = 3, 8, 4
    arrays = state(_tabular.OLPOMDP, n, n_obs, n_act, powers_of(0.5, 5), rng)
    compiled, pure, mine = twins(_tabular.OLPOMDP, n, n_obs, n_act, 0.1, 0.5, 1.0, arrays)
    for i, (c, p) in enumerate(zip(calls(compiled, n), calls(pure, n))):
        assert refusal(c) == refusal(p), i
        assert_same(arrays, mine, f"refusal {i}")

    def construct(module, **changes):
        args = {"mode": _tabular.OLPOMDP, "n": n, "n_obs": n_obs, "n_actions": n_act, "alpha": 0.1, "beta": 0.5,
                "scale": 1.0, **copy.deepcopy(arrays)}
        return lambda: module.Tabular(**{**args, **changes})

    for changes in [{"mode": 3}, {"n": -1}, {"n_obs": 0}, {"n_actions": 1}, {"n_actions": 17}, {"powers": np.ones(0)},
                    {"table": np.zeros((n * n_obs, n_act))}, {"written": np.zeros(n * n_obs, dtype=np.uint8)},
                    {"dirty": np.zeros(n * n_obs, dtype=np.uint64)}, {"e": np.zeros(n + 1)},
                    {"epoch": np.zeros(n)}, {"prefix": np.zeros(n, dtype=np.int64)}, {"pi": np.zeros((n, 3))},
                    {"last_grad": np.zeros((n, n_act))[:, ::2]}, {"obs": [0] * n}, {"alpha": "0.1"}]:
        assert refusal(construct(_tabular, **changes)) == refusal(construct(_tabular_py, **changes)), changes
    for mode in (2**31 - 1, 2**31, -2**31, -2**31 - 1):  # a C int's ends, and one past each
        with pytest.raises((ValueError, OverflowError)) as compiled_error:
            construct(_tabular, mode=mode)()
        with pytest.raises((ValueError, OverflowError)) as twin_error:
            construct(_tabular_py, mode=mode)()
        assert compiled_error.type is twin_error.type, mode
    assert compiled_error.type is OverflowError


def test_a_non_native_byte_order_is_read_as_the_c_reads_it():
    """protocol/buffers.h skips the byte-order character of a buffer's format: the bytes are taken as native."""
    rng = np.random.default_rng(4)
    n, n_obs, n_act = 3, 5, 4
    arrays = state(_tabular.OLPOMDP, n, n_obs, n_act, powers_of(0.5, 5), rng)
    compiled, pure, mine = twins(_tabular.OLPOMDP, n, n_obs, n_act, 0.1, 0.5, 1.0, arrays)
    for k in (compiled, pure):
        k.act(np.array([0, 1, 2]).view(">i8"), 1)  # the bytes of 0, 1, 2
        k.observe(np.array([1.0, 2.0, 3.0], dtype=">f8"))
    assert_same(arrays, mine, "non-native")
    swapped = np.array([1, 0, 0], dtype=">i8")  # read as 2 ** 56
    assert refusal(lambda: compiled.act(swapped, 2)) == refusal(lambda: pure.act(swapped, 2))


def test_an_unready_kernel_refuses_every_method():
    for module in (_tabular, _tabular_py):
        kernel = module.Tabular.__new__(module.Tabular)
        for call in (lambda: kernel.begin_try(0), lambda: kernel.observe(np.zeros(1)),
                     lambda: kernel.act(np.zeros(1, dtype=np.int64), 0)):
            with pytest.raises(RuntimeError, match="not set up"):
                call()


def test_no_agents():
    arrays = state(_tabular.OLPOMDP, 0, 4, 3, powers_of(0.5, 4), np.random.default_rng(0))
    compiled, pure, mine = twins(_tabular.OLPOMDP, 0, 4, 3, 0.1, 0.5, 1.0, arrays)
    for k in (compiled, pure):
        k.begin_try(0)
        k.act(np.zeros(0, dtype=np.int64), 1)
        k.observe(np.zeros(0))
    assert_same(arrays, mine, "empty")


def test_constants():
    assert (_tabular_py.FROZEN, _tabular_py.OLPOMDP, _tabular_py.UNIFORM) == (
        _tabular.FROZEN, _tabular.OLPOMDP, _tabular.UNIFORM)


def test_the_backend_selector_loads_the_twin_when_told():
    script = "import agent_worker.learners as l; print(l._tabular.__name__)"
    for value, expected in (("1", "agent_worker._tabular_py"), ("0", "agent_worker._tabular")):
        env = {**os.environ, "IGRL_PURE_PYTHON": value}
        done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, env=env, capture_output=True, text=True,
                              check=True)
        assert done.stdout.strip() == expected
