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
        self.theta = theta.copy()
        self._flat = self.theta.reshape(self.n * self.n_obs, self.n_actions)
        self._row0 = np.arange(self.n) * self.n_obs
        seeds = np.broadcast_to(np.asarray(seeds, dtype=np.uint64), (self.n,))
        agent_ids = np.broadcast_to(np.asarray(agent_ids, dtype=np.int64), (self.n,))
        self._draw_prefix = key(seeds, Stream.ACTION, agent_ids)

    def probabilities(self, observations: np.ndarray) -> np.ndarray:
        prefs = self._flat[self._row0 + observations]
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

        z     <- beta * z + grad log pi(a_t | s_t)     (row s_t only: e_{a_t} - pi(s_t, .))
        theta <- theta + alpha * r_{t+1} * z

    The trace is stored lazily: each row keeps the tick it was last written, and its true
    value is the stored one times beta ** (ticks since).  A tick then costs O(actions) per
    agent; the O(n_obs * n_actions) update happens only on ticks with a nonzero reward.
    Rows last written before the current try began count as zero (the reset of z).
    """

    def __init__(self, theta: np.ndarray, seeds, agent_ids, alpha: float, beta: float) -> None:
        super().__init__(theta, seeds, agent_ids)
        if not 0.0 <= beta < 1.0:
            raise ValueError(f"beta must lie in [0, 1), got {beta}")
        if alpha < 0.0:
            raise ValueError(f"alpha must be >= 0, got {alpha}")
        self.alpha, self.beta = float(alpha), float(beta)
        self._z = np.zeros_like(self._flat)
        self._z_tick = np.full(self.n * self.n_obs, -1, dtype=np.int64)
        self._try_start = 0
        self._tick = 0

    def begin_try(self, tick: int) -> None:
        self._try_start = tick

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        self._tick = tick
        return super().act(observations, tick)

    def _decay(self, written: np.ndarray) -> np.ndarray:
        """beta ** (ticks since written), 0 for rows written before this try."""
        return np.where(written >= self._try_start, self.beta ** (self._tick - written), 0.0)

    def observe(self, rewards: np.ndarray) -> None:
        rows = self._row0 + self._obs
        grad = -self._pi
        grad[np.arange(self.n), self._actions] += 1.0
        self._z[rows] = self._z[rows] * self._decay(self._z_tick[rows])[:, None] + grad
        self._z_tick[rows] = self._tick
        rewarded = np.flatnonzero(rewards)
        if len(rewarded) == 0 or self.alpha == 0.0:
            return
        z = self._z.reshape(self.n, self.n_obs, self.n_actions)[rewarded]
        decay = self._decay(self._z_tick.reshape(self.n, self.n_obs)[rewarded])
        step = (self.alpha * np.asarray(rewards)[rewarded])[:, None, None]
        self.theta[rewarded] += step * z * decay[:, :, None]

    def trace(self) -> np.ndarray:
        """The true current trace z, (N, n_obs, n_actions); for tests and inspection."""
        decay = self._decay(self._z_tick).reshape(self.n, self.n_obs)
        return self._z.reshape(self.n, self.n_obs, self.n_actions) * decay[:, :, None]
