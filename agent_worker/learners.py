"""Tabular softmax policies and the OLPOMDP learner (spec section 4), batched over N tables.

A learner holds N independent agents (rows): the in-process runner gives one learner per
agent id with one row per world, a worker process one learner with one row.  The loop:

    learner.begin_try(tick)                       # a try (episode) starts: the trace is reset
    actions = learner.act(observations, tick)     # draw a_t ~ pi(s_t, .)
    ...the world steps...
    learner.observe(rewards)                      # r_{t+1}: trace and parameter update

`agent_worker.step.AgentStep` drives it from the world's raw perceptions.  Observations
are whatever the table is indexed by: `observation = "reduced"` (0..255, the symmetry
reduction applied by AgentStep) or `"raw"` (0..1023).  Action draws are
uniform(key(seed, ACTION, agent id, tick)), so an agent's actions depend only on (world
seed, agent id, tick) and its own table.  `get_params` / `set_params` read and replace
the tables (cloning, checkpoints); `config()` is what `agent_worker.registry` needs to
build the same learner again.
"""

from __future__ import annotations

from functools import reduce
from typing import Protocol

import numpy as np

from protocol.draws import Stream, extend, key, uniform
from protocol.observations import N_RAW_OBSERVATIONS

from .symmetry import N_ACTIONS, N_REDUCED_OBSERVATIONS

DEFAULT_ALPHA = 0.3  # OLPOMDP's step size and trace decay, as tuned (docs/learner.md)
DEFAULT_BETA = 0.8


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


# Row-wise operations on (N, n_actions) arrays are written column by column: numpy's axis-1
# reductions cost several times more on such narrow rows, and elementwise operations give
# every row the same rounding whatever N is.


def softmax(preferences: np.ndarray) -> np.ndarray:
    """Row-wise softmax, shifted by the row's maximum."""
    columns = preferences.T
    top = reduce(np.maximum, columns)
    e = np.exp(preferences - top[:, None])
    return e / reduce(np.add, e.T)[:, None]


def sample(probabilities: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF draw per row: the first action whose cumulative probability exceeds u."""
    cdf = probabilities[:, 0].copy()
    action = (cdf <= u).astype(np.int64)
    for column in probabilities.T[1:-1]:
        cdf += column
        action += cdf <= u
    return action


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
    """softmax(theta[s, .]) over N tables of shape (n_obs, n_actions), never learning."""

    name = "frozen"
    observation = "reduced"

    def __init__(self, theta: np.ndarray, seeds, agent_ids) -> None:
        theta = check_table(theta)
        self.n, self.n_obs, self.n_actions = theta.shape
        if self.n_obs == N_RAW_OBSERVATIONS:  # a table over raw observations wants them raw
            self.observation = "raw"
        self._table = theta.reshape(self.n * self.n_obs, self.n_actions).copy()
        self._row0 = np.arange(self.n) * self.n_obs
        seeds = np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (self.n,))
        agent_ids = np.broadcast_to(np.asarray(agent_ids, dtype=np.int64), (self.n,))
        self._draw_prefix = key(seeds, Stream.ACTION, agent_ids)

    @property
    def theta(self) -> np.ndarray:
        """The parameters, (N, n_obs, n_actions)."""
        return self._table.reshape(self.n, self.n_obs, self.n_actions)

    def _preferences(self, rows: np.ndarray) -> np.ndarray:
        return np.take(self._table, rows, axis=0)

    def checked(self, observations) -> np.ndarray:
        """Observations as an int64 array of N indices into the table, or a ValueError."""
        observations = np.asarray(observations, dtype=np.int64)
        if observations.shape != (self.n,):
            raise ValueError(f"expected {self.n} observations, got shape {observations.shape}")
        if self.n and (observations.min() < 0 or observations.max() >= self.n_obs):
            raise ValueError(f"observations must lie in 0..{self.n_obs - 1}")
        return observations

    def probabilities(self, observations: np.ndarray) -> np.ndarray:
        return self._probabilities_of(self.checked(observations))

    def _probabilities_of(self, observations: np.ndarray) -> np.ndarray:
        return softmax(self._preferences(self._row0 + observations))

    def begin_try(self, tick: int) -> None:
        pass

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        self._obs = self.checked(observations)
        self._pi = self._probabilities_of(self._obs)
        self._actions = sample(self._pi, uniform(extend(self._draw_prefix, tick)))
        return self._actions

    def observe(self, rewards: np.ndarray) -> None:
        pass

    def get_params(self) -> np.ndarray:
        return self.theta.copy()

    def set_params(self, params: np.ndarray) -> None:
        self._table[:] = check_table(params, (self.n, self.n_obs, self.n_actions)).reshape(self._table.shape)

    def config(self) -> dict:
        return {}


class UniformRandom(TabularPolicy):
    """The untrained policy: every action with probability 1/n_actions.  Its parameters
    read as a zero table (what it would be cloned as); it stores none."""

    name = "random"

    def __init__(self, n: int, seeds, agent_ids, n_actions: int = N_ACTIONS) -> None:
        super().__init__(np.zeros((n, 1, n_actions)), seeds, agent_ids)
        self.n_obs = N_REDUCED_OBSERVATIONS

    @property
    def theta(self) -> np.ndarray:
        return np.zeros((self.n, self.n_obs, self.n_actions))

    def _probabilities_of(self, observations: np.ndarray) -> np.ndarray:
        return np.full((len(observations), self.n_actions), 1.0 / self.n_actions)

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
    last gradient alone and theta is updated directly.
    """

    name = "olpomdp"
    _CANCELLATION_BOUND = 1e6
    _SMALLEST_WEIGHT = 1e-250

    def __init__(self, theta: np.ndarray, seeds, agent_ids, alpha: float, beta: float) -> None:
        super().__init__(theta, seeds, agent_ids)
        if not 0.0 <= beta < 1.0:
            raise ValueError(f"beta must lie in [0, 1), got {beta}")
        if not 0.0 <= alpha <= 1e6:
            raise ValueError(f"alpha must lie in [0, 1e6], got {alpha}")
        self.alpha, self.beta = float(alpha), float(beta)
        # beta ** k for every k an epoch can last before renewal; w_t is a lookup.
        last = int(np.log(self._SMALLEST_WEIGHT) / np.log(beta)) if beta > 0.0 else 0
        self._powers = beta ** np.arange(last + 1, dtype=np.float64)
        self._restart(self._table.copy())

    def _restart(self, theta: np.ndarray) -> None:
        """Parameters theta, a zero trace, a new epoch at tick 0."""
        # theta0, A and B of a row side by side: one gather, one cache miss, per agent and
        # tick.  A and B are zero outside the rows written this epoch.
        self._state = np.zeros((len(theta), 3, self.n_actions))
        self._state[:, 0] = theta
        self._table = self._state[:, 0]
        self._written = np.zeros(len(self._table), dtype=bool)  # rows written this epoch
        self._e = np.zeros(self.n)
        self._epoch_tick = np.zeros(self.n, dtype=np.int64)
        self._w = np.ones(self.n)
        self._last_grad = np.zeros((self.n, self.n_actions))  # the trace when beta = 0
        self._last_rows = np.zeros(0, dtype=np.int64)

    # --- epochs
    def _rows_of(self, agents: np.ndarray | None) -> np.ndarray:
        """Rows written in the epoch, of these agents (all when None)."""
        if agents is None:
            return np.flatnonzero(self._written)
        blocks = self._written.reshape(self.n, self.n_obs)[agents]
        which, obs = np.nonzero(blocks)
        return agents[which] * self.n_obs + obs

    def _learned(self, ab: np.ndarray, e: np.ndarray) -> np.ndarray:
        """alpha * (E * A - B): what the epoch has added to theta0 in these rows."""
        return self.alpha * (e[:, None] * ab[:, 0] - ab[:, 1])

    def _fold(self, agents: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """theta0 <- theta in the agents' written rows, E <- 0.  Returns the rows and a copy
        of their state for the caller to change and write back."""
        rows = self._rows_of(agents)
        state = np.take(self._state, rows, axis=0)
        state[:, 0] += self._learned(state[:, 1:], self._e[rows // self.n_obs])
        if agents is None:
            self._e[:] = 0.0
        else:
            self._e[agents] = 0.0
        return rows, state

    def begin_try(self, tick: int) -> None:
        if self.beta > 0.0:
            rows, state = self._fold(None)
            state[:, 1:] = 0.0
            self._state[rows] = state
            self._written[rows] = False
        self._epoch_tick[:] = tick
        self._last_grad[:] = 0.0

    def _renew(self, agents: np.ndarray, tick: int) -> None:
        """New epochs for these agents that keep z: A <- w_t * A, B <- 0."""
        rows, state = self._fold(agents)
        state[:, 1] *= self._w[rows // self.n_obs][:, None]
        state[:, 2] = 0.0
        self._state[rows] = state
        self._epoch_tick[agents] = tick
        self._w[agents] = 1.0

    # --- the loop
    def _preferences(self, rows: np.ndarray) -> np.ndarray:
        if self.beta == 0.0:
            return np.take(self._table, rows, axis=0)
        self._state_rows = np.take(self._state, rows, axis=0)  # kept for observe()
        return self._state_rows[:, 0] + self._learned(self._state_rows[:, 1:], self._e)

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        if self.beta > 0.0:
            age = tick - self._epoch_tick
            self._w = np.take(self._powers, np.minimum(age, len(self._powers) - 1))
            renew = (np.abs(self._e) > self._CANCELLATION_BOUND * self._w) | (age >= len(self._powers) - 1)
            if renew.any():
                self._renew(np.flatnonzero(renew), tick)
        return super().act(observations, tick)

    def observe(self, rewards: np.ndarray) -> None:
        rows = self._row0 + self._obs
        grad = (self._actions[:, None] == np.arange(self.n_actions)) - self._pi
        rewards = np.asarray(rewards, dtype=np.float64)
        if self.beta == 0.0:
            self._last_grad, self._last_rows = grad, rows
            self._table[rows] += (self.alpha * rewards)[:, None] * grad
            return
        state = self._state_rows
        scaled = grad / self._w[:, None]
        state[:, 1] += scaled
        state[:, 2] += scaled * self._e[:, None]
        self._state[rows] = state
        self._written[rows] = True
        self._e += rewards * self._w

    # --- parameters
    def set_params(self, params: np.ndarray) -> None:
        theta = check_table(params, (self.n, self.n_obs, self.n_actions))
        self._restart(theta.reshape(self.n * self.n_obs, self.n_actions))

    def config(self) -> dict:
        return {"alpha": self.alpha, "beta": self.beta}

    # --- inspection
    @property
    def theta(self) -> np.ndarray:
        """The current parameters, (N, n_obs, n_actions), as a new array."""
        table = self._table.copy()
        if self.beta > 0.0:
            rows = self._rows_of(None)
            table[rows] += self._learned(self._state[rows, 1:], self._e[rows // self.n_obs])
        return table.reshape(self.n, self.n_obs, self.n_actions)

    def trace(self) -> np.ndarray:
        """The current trace z, (N, n_obs, n_actions), as a new array."""
        z = np.zeros((self.n, self.n_obs, self.n_actions))
        if self.beta == 0.0:
            z.reshape(-1, self.n_actions)[self._last_rows] = self._last_grad
        else:
            z[:] = self._w[:, None, None] * self._state[:, 1].reshape(self.n, self.n_obs, self.n_actions)
        return z
