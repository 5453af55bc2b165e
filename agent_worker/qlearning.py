"""One-step Q-learning with softmax exploration: a learner of another kind than OLPOMDP.

The paper reports trying Q-learning on the same problem.  Here Q has the shape of an
OLPOMDP table, (N, n_obs, n_actions), starts at zero, and

    pi(s, .) = softmax(Q[s, .] / temperature)
    Q[s_t, a_t] <- Q[s_t, a_t] + alpha * (r_{t+1} + gamma * max_a Q[s_{t+1}, a] - Q[s_t, a_t])

The update of (s_t, a_t) waits for s_{t+1}, seen at the next `act`.  When a try starts
first, the pending transition is dropped: a try is cut short, and the next state belongs
to another situation.  (So parameters read between tries, and set again, continue exactly.)
"""

from __future__ import annotations

import numpy as np

from .learners import TabularPolicy


class QLearning(TabularPolicy):
    name = "qlearning"

    def __init__(self, q: np.ndarray, seeds, agent_ids, alpha: float = 0.1, gamma: float = 0.9,
                 temperature: float = 0.2) -> None:
        if not 1e-3 <= temperature <= 1e3:
            raise ValueError(f"temperature must lie in [0.001, 1000], got {temperature}")
        super().__init__(q, seeds, agent_ids, scale=1.0 / temperature)
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must lie in [0, 1], got {alpha}")
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must lie in [0, 1), got {gamma}")
        self.alpha, self.gamma, self.temperature = float(alpha), float(gamma), float(temperature)
        self._pending: tuple[np.ndarray, np.ndarray] | None = None  # rows and actions awaiting s_{t+1}
        self._rewards = np.zeros(self.n)

    def _update(self, bootstrap: np.ndarray) -> None:
        rows, actions = self._pending
        q = self._table[rows, actions]
        self._table[rows, actions] = q + self.alpha * (self._rewards + self.gamma * bootstrap - q)
        self._pending = None

    def begin_try(self, tick: int) -> None:
        self._pending = None

    def act(self, observations: np.ndarray, tick: int) -> np.ndarray:
        observations = self.checked(observations)
        if self._pending is not None:
            self._update(np.take(self._table, self._row0 + observations, axis=0).max(axis=1))
        return super().act(observations, tick)  # draws from the updated table, softmax(Q / temperature)

    def act_raw(self, raw, tick, reduced_of_raw, turns_of_raw) -> np.ndarray:
        raw = np.asarray(raw, dtype=np.int64)
        if raw.size and (raw.min() < 0 or raw.max() >= len(reduced_of_raw)):
            raise ValueError(f"raw observations must lie in 0..{len(reduced_of_raw) - 1}")
        return (self.act(reduced_of_raw[raw], tick) + turns_of_raw[raw]) % self.n_actions

    def observe(self, rewards: np.ndarray) -> None:
        self._pending = (self._row0 + self._obs, self._actions.copy())
        self._rewards = np.asarray(rewards, dtype=np.float64)

    def set_params(self, params: np.ndarray) -> None:
        super().set_params(params)
        self._pending = None

    def config(self) -> dict:
        return {"alpha": self.alpha, "gamma": self.gamma, "temperature": self.temperature}
