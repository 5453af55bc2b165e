"""Tabular softmax policies and the OLPOMDP learner (spec section 4), batched over N tables.

A learner holds N independent agents (rows): the in-process runner gives one learner per
agent id with one row per world, a worker process one learner with one row.  The loop:

    learner.begin_try(tick)                       # a try (episode) starts: the trace is reset
    actions = learner.act(observations, tick)     # draw a_t ~ pi(s_t, .)
    ...the world steps...
    learner.observe(rewards)                      # r_{t+1}: trace and parameter update

`agent_worker.step.AgentStep` drives it from the world's raw perceptions.  The hot path
(drawing actions, OLPOMDP's updates) is compiled once, in `agent_worker/_tabular.c`: a
learner owns its state as numpy arrays and the kernel reads and writes them in place.  Observations
are whatever the table is indexed by: `observation = "reduced"` (0..255, the symmetry
reduction applied by AgentStep) or `"raw"` (0..1023).  Action draws are
uniform(key(seed, ACTION, agent id, tick)), so an agent's actions depend only on (world
seed, agent id, tick) and its own table.  `get_params` / `set_params` read and replace
the tables (cloning, checkpoints); `config()` is what `agent_worker.registry` needs to
build the same learner again.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from protocol import backend
from protocol.draws import Stream, key
from protocol.observations import N_RAW_OBSERVATIONS

from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

_tabular = backend.load("agent_worker._tabular", "agent_worker._tabular_py")

DEFAULT_ALPHA = 0.15  # OLPOMDP's step size and trace decay, as tuned (docs/results.md)
DEFAULT_BETA = 0.85


class Learner(Protocol):
    """What a runner needs of a learner of N agents."""

    n: int
    name: str
    observation: str  # "reduced" or "raw"

    def begin_try(self, tick: int) -> None: ...

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray: ...

    def observe(self, rewards: np.ndarray) -> None: ...

    def get_params(self) -> np.ndarray:
        """The parameters, (N, n_obs, n_actions), as a new array."""
        ...

    def set_params(self, params: np.ndarray) -> None:
        """Replace the parameters (same shape); any trace or other running state restarts."""
        ...

    def config(self) -> dict:
        """The options this learner was built with (JSON-able), for `registry.make_learner`."""
        ...


def check_table(theta: np.ndarray, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Parameters as a float64 array (N, n_obs, n_actions), finite, of `shape` when given."""
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim != 3:
        raise ValueError(f"theta must have shape (N, n_obs, n_actions), got {theta.shape}")
    if shape is not None and theta.shape != shape:
        raise ValueError(f"parameters of shape {theta.shape} where {shape} is expected")
    if not np.isfinite(theta).all():
        raise ValueError("parameters hold non-finite values")
    return theta


class TabularPolicy:
    """softmax(scale * theta[s, .]) over N tables of shape (n_obs, n_actions), never learning;
    actions drawn by inverse CDF from uniform(key(seed, ACTION, agent id, tick))."""

    name = "frozen"
    observation = "reduced"
    _MODE = _tabular.FROZEN

    def __init__(self, theta: np.ndarray, seeds, agent_ids, scale: float = 1.0) -> None:
        theta = check_table(theta)
        self.n, self.n_obs, self.n_actions = theta.shape
        if self.n_obs == N_RAW_OBSERVATIONS:  # a table over raw observations wants them raw
            self.observation = "raw"
        self._scale = float(scale)
        self._row0 = np.arange(self.n) * self.n_obs
        seeds = np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (self.n,))
        agent_ids = np.broadcast_to(np.asarray(agent_ids, dtype=np.int64), (self.n,))
        self._prefix = np.ascontiguousarray(key(seeds, Stream.ACTION, agent_ids), dtype=np.uint64)
        self._obs = np.zeros(self.n, dtype=np.int64)
        self._actions = np.zeros(self.n, dtype=np.int64)
        self._pi = np.zeros((self.n, self.n_actions))
        self._last_grad = np.zeros((self.n, self.n_actions))
        self._restart(theta.reshape(self.n * self.n_obs, self.n_actions))

    def _restart(self, table: np.ndarray) -> None:
        """Take `table` (rows, n_actions) as the parameters and bind the kernel to the state."""
        self._table = np.array(table, dtype=np.float64, order="C")
        self._bind(self._table)

    def _bind(self, table: np.ndarray, written=None, dirty=None, e=None, epoch=None, w=None, powers=None,
              alpha: float = 0.0, beta: float = 0.0) -> None:
        none_f, none_i = np.zeros(self.n), np.zeros(self.n, dtype=np.int64)
        self._obs.flags.writeable = True  # for the kernel to take it writable; locked below
        self._kernel = _tabular.Tabular(
            self._MODE, self.n, self.n_obs, self.n_actions, alpha, beta, self._scale, table,
            np.zeros(0, dtype=bool) if written is None else written,
            np.zeros(0, dtype=np.int64) if dirty is None else dirty,
            none_f if e is None else e, none_i if epoch is None else epoch, none_f.copy() if w is None else w,
            np.ones(1) if powers is None else powers, self._prefix, self._obs, self._actions, self._pi,
            self._last_grad)
        # The kernel indexes its table by the observations it keeps and lists the rows `written`
        # marks: both locked against writes from outside (it writes through the buffers it took
        # above), so none can make it read or write out of bounds.
        self._obs.flags.writeable = False
        if written is not None:
            written.flags.writeable = False

    @property
    def theta(self) -> np.ndarray:
        """The parameters, (N, n_obs, n_actions)."""
        return self._table.reshape(self.n, self.n_obs, self.n_actions)

    def checked(self, observations) -> np.ndarray:
        """Observations as an int64 array of N indices into the table, or a ValueError."""
        observations = np.ascontiguousarray(observations, dtype=np.int64)
        if observations.shape != (self.n,):
            raise ValueError(f"expected {self.n} observations, got shape {observations.shape}")
        if self.n and (observations.min() < 0 or observations.max() >= self.n_obs):
            raise ValueError(f"observations must lie in 0..{self.n_obs - 1}")
        return observations

    def probabilities(self, observations) -> np.ndarray:
        """pi(s, .) for each agent's observation, as `act` would draw from (for inspection)."""
        preferences = self.theta.reshape(-1, self.n_actions)[self._row0 + self.checked(observations)] * self._scale
        e = np.exp(preferences - preferences.max(axis=1, keepdims=True))
        return e / e.sum(axis=1, keepdims=True)

    def begin_try(self, tick: int) -> None:
        self._kernel.begin_try(tick)

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        observations = np.ascontiguousarray(observations, dtype=np.int64)
        if observations.shape != (self.n,):  # the kernel checks the values
            raise ValueError(f"expected {self.n} observations, got shape {observations.shape}")
        self._kernel.act(observations, tick)
        return self._actions.copy()

    def act_raw(self, raw: np.ndarray, tick: int, reduced_of_raw: np.ndarray, turns_of_raw: np.ndarray) -> np.ndarray:
        """World actions for raw observations: each reduced by the tables, acted on in the turned
        frame and turned back, `(act(reduced_of_raw[raw]) + turns_of_raw[raw]) % n_actions`, in
        one compiled call (the agent-side step's fast path; `agent_worker.step`)."""
        raw = np.ascontiguousarray(raw, dtype=np.int64)
        if raw.shape != (self.n,):
            raise ValueError(f"expected {self.n} observations, got shape {raw.shape}")
        actions = np.empty(self.n, dtype=np.int64)
        self._kernel.act_raw(raw, tick, reduced_of_raw, turns_of_raw, actions)
        return actions

    def observe(self, rewards: np.ndarray) -> None:
        self._kernel.observe(np.ascontiguousarray(rewards, dtype=np.float64))

    def get_params(self) -> np.ndarray:
        return self.theta.copy()

    def set_params(self, params: np.ndarray) -> None:
        self._restart(check_table(params, (self.n, self.n_obs, self.n_actions)).reshape(-1, self.n_actions))

    def config(self) -> dict:
        return {}


class UniformRandom(TabularPolicy):
    """The untrained policy: every action with probability 1/n_actions.  Its parameters
    read as a zero table (what it would be cloned as); it stores none."""

    name = "random"
    _MODE = _tabular.UNIFORM

    def __init__(self, n: int, seeds, agent_ids, n_actions: int = N_ACTIONS) -> None:
        super().__init__(np.zeros((n, 1, n_actions)), seeds, agent_ids)

    def _restart(self, table: np.ndarray) -> None:
        self.n_obs = N_REDUCED_OBSERVATIONS
        self._table = np.zeros((0, self.n_actions))
        self._bind(self._table)

    @property
    def theta(self) -> np.ndarray:
        return np.zeros((self.n, self.n_obs, self.n_actions))

    def set_params(self, params: np.ndarray) -> None:
        check_table(params, (self.n, self.n_obs, self.n_actions))  # accepted, and ignored


class Olpomdp(TabularPolicy):
    """Baxter & Bartlett's online policy gradient with an eligibility trace per table.

        z     <- beta * z + g_t,   g_t = grad log pi(a_t | s_t)  (row s_t only: e_{a_t} - pi(s_t, .))
        theta <- theta + alpha * r_{t+1} * z

    computed exactly, in O(actions) per agent and tick, rewarded or not.  Unrolled over an
    epoch that starts at tick t0 with theta0 and z = 0, with w_t = beta ** (t - t0):

        z_t     = w_t * A,                A = sum_{u <= t} g_u / w_u
        theta_t = theta0 + alpha * (E_t * A - B),   E_t = sum_{u < t} r_{u+1} w_u,
                                                    B = sum_{u <= t} (g_u / w_u) * E_u

    where A and B change only in the row just visited and E is one number per agent, so
    reading theta[s_t] and updating costs a few row operations.  A try's start folds A and B
    into theta0 and zeroes them (the reset of z).  An agent's epoch is also renewed, z kept
    (A <- w_t A, B <- 0, E <- 0), once |E_t| / w_t exceeds 1e6: E * A - B cancels, with a
    rounding error near 1e-16 * |E_t| / w_t, so this bounds it by about 1e-10; and before
    w_t underflows.  Agents without rewards never need it.  With beta = 0 the trace is the
    last gradient alone and theta is updated directly.  (The arithmetic is in
    agent_worker/_tabular.c, in this order.)
    """

    name = "olpomdp"
    _MODE = _tabular.OLPOMDP
    _SMALLEST_WEIGHT = 1e-250

    def __init__(self, theta: np.ndarray, seeds, agent_ids, alpha: float, beta: float) -> None:
        if not 0.0 <= beta < 1.0:
            raise ValueError(f"beta must lie in [0, 1), got {beta}")
        if not 0.0 <= alpha <= 1e6:
            raise ValueError(f"alpha must lie in [0, 1e6], got {alpha}")
        self.alpha, self.beta = float(alpha), float(beta)
        # beta ** k for every k an epoch can last before renewal; w_t is a lookup.
        last = int(np.log(self._SMALLEST_WEIGHT) / np.log(beta)) if beta > 0.0 else 0
        self._powers = beta ** np.arange(last + 1, dtype=np.float64)
        super().__init__(theta, seeds, agent_ids)

    def _restart(self, table: np.ndarray) -> None:
        """Parameters `table`, a zero trace, a new epoch at tick 0."""
        # theta0, A and B of a row side by side: one cache line pair per agent and tick.
        # A and B are zero outside the rows written this epoch.
        rows = len(table)
        self._state = np.zeros((rows, 3, self.n_actions))
        self._state[:, 0] = table
        self._table = self._state[:, 0]
        self._written = np.zeros(rows, dtype=bool)
        self._e = np.zeros(self.n)
        self._epoch_tick = np.zeros(self.n, dtype=np.int64)
        self._w = np.ones(self.n)
        self._bind(self._state, self._written, np.zeros(rows, dtype=np.int64), self._e, self._epoch_tick, self._w,
                   self._powers, self.alpha, self.beta)

    def _learned(self, rows: np.ndarray) -> np.ndarray:
        """alpha * (E * A - B): what the epoch has added to theta0 in these rows."""
        ab, e = self._state[rows, 1:], self._e[rows // self.n_obs]
        return self.alpha * (e[:, None] * ab[:, 0] - ab[:, 1])

    def config(self) -> dict:
        return {"alpha": self.alpha, "beta": self.beta}

    @property
    def theta(self) -> np.ndarray:
        """The current parameters, (N, n_obs, n_actions), as a new array."""
        table = self._table.copy()
        if self.beta > 0.0:
            rows = np.flatnonzero(self._written)
            table[rows] += self._learned(rows)
        return table.reshape(self.n, self.n_obs, self.n_actions)

    def trace(self) -> np.ndarray:
        """The current trace z, (N, n_obs, n_actions), as a new array."""
        z = np.zeros((self.n, self.n_obs, self.n_actions))
        if self.beta == 0.0:
            z.reshape(-1, self.n_actions)[self._row0 + self._obs] = self._last_grad
        else:
            z[:] = self._w[:, None, None] * self._state[:, 1].reshape(self.n, self.n_obs, self.n_actions)
        return z
