"""Tabular softmax policies and the OLPOMDP learner (spec section 4), batched over N tables.

The loop, per tick, for a learner over N independent agents (rows):

    actions = learner.act(observations, tick)     # draw a_t ~ pi(s_t, .)
    ...the world steps...
    learner.observe(rewards)                      # r_{t+1}: trace and parameter update

and `learner.begin_try(tick)` at the start of every try (episode).  Observations here are
already whatever the table is indexed by (the cube world uses reduced observations, see
`symmetry`).  Action draws are uniform(key(seed, ACTION, agent id, tick)), so an agent's
actions depend only on (run seed, agent id, tick) and its own table.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from protocol.draws import Stream, extend, key, uniform


class Learner(Protocol):
    """What a runner needs of a learner of N agents."""

    n: int

    def begin_try(self, tick: int) -> None: ...

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray: ...

    def observe(self, rewards: np.ndarray) -> None: ...


def sample(probabilities: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF draw per row: the first action whose cumulative probability exceeds u."""
    cdf = np.cumsum(probabilities, axis=1)
    return (cdf[:, :-1] <= u[:, None]).sum(axis=1)


class TabularPolicy:
    """softmax(theta[s, .]) over N tables of shape (n_obs, n_actions), never learning."""

    def __init__(self, theta: np.ndarray, seeds, agent_ids) -> None:
        theta = np.asarray(theta, dtype=np.float64)
        if theta.ndim != 3:
            raise ValueError(f"theta must have shape (N, n_obs, n_actions), got {theta.shape}")
        self.n, self.n_obs, self.n_actions = theta.shape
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
        return self._table[rows]

    def probabilities(self, observations: np.ndarray) -> np.ndarray:
        prefs = self._preferences(self._row0 + observations)
        prefs = np.exp(prefs - prefs.max(axis=1, keepdims=True))
        return prefs / prefs.sum(axis=1, keepdims=True)

    def begin_try(self, tick: int) -> None:
        pass

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        observations = np.asarray(observations, dtype=np.int64)
        self._obs = observations
        self._pi = self.probabilities(observations)
        self._actions = sample(self._pi, uniform(extend(self._draw_prefix, tick)))
        return self._actions

    def observe(self, rewards: np.ndarray) -> None:
        pass


class UniformRandom(TabularPolicy):
    """The untrained policy: every action with probability 1/n_actions."""

    def __init__(self, n: int, seeds, agent_ids, n_actions: int = 4) -> None:
        super().__init__(np.zeros((n, 1, n_actions)), seeds, agent_ids)

    def probabilities(self, observations: np.ndarray) -> np.ndarray:
        return np.full((len(observations), self.n_actions), 1.0 / self.n_actions)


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
    into theta0 and empties them (the reset of z); so does a long try, keeping z, whenever
    w_t falls below 1e-4: E * A - B cancels, and its rounding error grows as 1 / w_t.  Rows not written in the current epoch count as zero.  With beta = 0 the
    trace is the last gradient alone and theta is updated directly.
    """

    _RENORMALISE_BELOW = 1e-4

    def __init__(self, theta: np.ndarray, seeds, agent_ids, alpha: float, beta: float) -> None:
        super().__init__(theta, seeds, agent_ids)
        if not 0.0 <= beta < 1.0:
            raise ValueError(f"beta must lie in [0, 1), got {beta}")
        if alpha < 0.0:
            raise ValueError(f"alpha must be >= 0, got {alpha}")
        self.alpha, self.beta = float(alpha), float(beta)
        self._a = np.zeros_like(self._table)
        self._b = np.zeros_like(self._table)
        self._row_epoch = np.full(len(self._table), -1, dtype=np.int64)
        self._e = np.zeros(self.n)
        self._epoch = 0
        self._epoch_tick = 0
        self._w = 1.0
        self._last_grad = np.zeros((self.n, self.n_actions))  # the trace when beta = 0

    # --- epochs
    def _live_rows(self) -> np.ndarray:
        return np.flatnonzero(self._row_epoch == self._epoch)

    def _fold(self, rows: np.ndarray) -> None:
        """theta0 <- theta in `rows`, B <- 0, E <- 0 (A and the rows' liveness are the caller's)."""
        e = self._e[rows // self.n_obs][:, None]
        self._table[rows] += self.alpha * (e * self._a[rows] - self._b[rows])
        self._b[rows] = 0.0
        self._e[:] = 0.0

    def begin_try(self, tick: int) -> None:
        if self.beta > 0.0:
            self._fold(self._live_rows())
        self._epoch += 1
        self._epoch_tick = tick
        self._last_grad[:] = 0.0

    def _renormalise(self, tick: int, w: float) -> None:
        rows = self._live_rows()
        self._fold(rows)
        self._a[rows] *= w
        self._epoch_tick = tick

    # --- the loop
    def _preferences(self, rows: np.ndarray) -> np.ndarray:
        if self.beta == 0.0:
            return self._table[rows]
        live = (self._row_epoch[rows] == self._epoch)[:, None]
        learned = self._e[:, None] * self._a[rows] - self._b[rows]
        return self._table[rows] + np.where(live, self.alpha * learned, 0.0)

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        if self.beta > 0.0:
            self._w = self.beta ** (tick - self._epoch_tick)
            if self._w < self._RENORMALISE_BELOW:
                self._renormalise(tick, self._w)
                self._w = 1.0
        return super().act(observations, tick)

    def observe(self, rewards: np.ndarray) -> None:
        rows = self._row0 + self._obs
        grad = -self._pi
        grad[np.arange(self.n), self._actions] += 1.0
        rewards = np.asarray(rewards, dtype=np.float64)
        if self.beta == 0.0:
            self._last_grad = grad
            self._last_rows = rows
            self._table[rows] += (self.alpha * rewards)[:, None] * grad
            return
        live = (self._row_epoch[rows] == self._epoch)[:, None]
        scaled = grad / self._w
        self._a[rows] = np.where(live, self._a[rows], 0.0) + scaled
        self._b[rows] = np.where(live, self._b[rows], 0.0) + scaled * self._e[:, None]
        self._row_epoch[rows] = self._epoch
        self._e += rewards * self._w

    # --- inspection
    @property
    def theta(self) -> np.ndarray:
        """The current parameters, (N, n_obs, n_actions), as a new array."""
        table = self._table.copy()
        if self.beta > 0.0:
            rows = self._live_rows()
            e = self._e[rows // self.n_obs][:, None]
            table[rows] += self.alpha * (e * self._a[rows] - self._b[rows])
        return table.reshape(self.n, self.n_obs, self.n_actions)

    def trace(self) -> np.ndarray:
        """The current trace z, (N, n_obs, n_actions), as a new array."""
        z = np.zeros_like(self._table)
        if self.beta == 0.0:
            if hasattr(self, "_last_rows"):
                z[self._last_rows] = self._last_grad
        else:
            rows = self._live_rows()
            z[rows] = self._w * self._a[rows]
        return z.reshape(self.n, self.n_obs, self.n_actions)
