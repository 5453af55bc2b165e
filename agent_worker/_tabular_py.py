"""The pure numpy/Python twin of agent_worker/_tabular.c, the hot path of the tabular learners.

`protocol.backend` loads it where the extension is not built, or everywhere with
IGRL_PURE_PYTHON=1.  It must stay bit-identical to the C: the same class `Tabular`, methods,
constants and ValueError refusals, bound to the same numpy arrays and writing them in place,
with the same numbers.  Every floating-point expression below is the C's, operation by
operation in the same order (the C is compiled without fused multiply-adds); the work is
vectorised over the N agents (rows) and looped over the few actions, and sums over actions are
sequential, p0 + p1 + ..., as in the C loops (never np.sum, which pairs).  A change to either
file is a change to both.
"""

from __future__ import annotations

import math

import numpy as np

from protocol import buffers
from protocol.draws import extend, uniform

FROZEN, OLPOMDP, UNIFORM = 0, 1, 2
MAX_ACTIONS = 16
CANCELLATION_BOUND = 1e6

def _exp(x: np.ndarray) -> np.ndarray:
    """exp elementwise by math.exp, the libm exp the C calls (np.exp's SIMD exp differs in the last bit)."""
    return np.fromiter(map(math.exp, x.ravel().tolist()), np.float64, x.size).reshape(x.shape)


def _real(value) -> float:
    """A double argument as the C takes it (a number, not a string)."""
    if not hasattr(type(value), "__float__") and not hasattr(type(value), "__index__"):
        raise TypeError(f"must be real number, not {type(value).__name__}")
    return float(value)


class Tabular:
    """A tabular learner's state arrays, bound for act / observe / begin_try (the twin of the compiled one)."""

    _ready = False  # initialised: the methods may run

    def __init__(self, mode, n, n_obs, n_actions, alpha, beta, scale, table, written, dirty, e, epoch, w,
                 powers, prefix, obs, actions, pi, last_grad) -> None:
        mode = buffers.integer(mode, buffers.INT_BITS)
        N, n_obs, n_act = (buffers.integer(v, buffers.SSIZE_BITS) for v in (n, n_obs, n_actions))
        alpha, beta, scale = _real(alpha), _real(beta), _real(scale)
        self._ready = False
        if not FROZEN <= mode <= UNIFORM or N < 0 or n_obs < 1 or not 2 <= n_act <= MAX_ACTIONS:
            raise ValueError("a tabular learner needs a mode, N >= 0, n_obs >= 1, 2..16 actions")
        width = 3 * n_act if mode == OLPOMDP else n_act
        rows = 0 if mode == UNIFORM else N * n_obs
        state_rows = N * n_obs if mode == OLPOMDP else 0
        L = len(powers)
        if L < 1:
            raise ValueError("powers: at least beta ** 0")
        self._table = buffers.view(table, "table", "f", 8, rows * width, True).reshape(rows, width)
        self._written = buffers.view(written, "written", "b", 1, state_rows, True)
        self._dirty = buffers.view(dirty, "dirty", "i", 8, state_rows, True)
        self._e = buffers.view(e, "e", "f", 8, N, True)
        self._epoch = buffers.view(epoch, "epoch", "i", 8, N, True)
        self._w = buffers.view(w, "w", "f", 8, N, True)
        self._powers = buffers.view(powers, "powers", "f", 8, L, True)
        self._prefix = buffers.view(prefix, "prefix", "u", 8, N, True)
        self._obs = buffers.view(obs, "obs", "i", 8, N, True)
        self._actions = buffers.view(actions, "actions", "i", 8, N, True)
        self._pi = buffers.view(pi, "pi", "f", 8, N * n_act, True).reshape(N, n_act)
        self._last_grad = buffers.view(last_grad, "last_grad", "f", 8, N * n_act, True).reshape(N, n_act)
        self._mode, self._N, self._n_obs, self._n_act, self._L = mode, N, n_obs, n_act, L
        self._alpha, self._beta, self._scale = alpha, beta, scale
        self._learning = mode == OLPOMDP and beta > 0.0
        self._row0 = np.arange(N, dtype=np.int64) * n_obs
        self._action_index = np.arange(n_act, dtype=np.int64)
        written_rows = np.flatnonzero(self._written)
        self._dirty[:written_rows.size] = written_rows
        self._n_dirty = int(written_rows.size)
        self._ready = True

    # ------------------------------------------------------------------ OLPOMDP epochs

    def _fold(self, rows: np.ndarray, e: np.ndarray) -> np.ndarray:
        """The rows with theta0 <- theta0 + alpha (E A - B), E of each row's agent (a new array)."""
        n, block = self._n_act, self._table[rows]
        block[:, :n] += self._alpha * (e[:, None] * block[:, n:2 * n] - block[:, 2 * n:])
        return block

    def _renew(self, agents: np.ndarray, tick: int) -> None:
        """New epochs for `agents` at `tick` that keep their traces: fold, A <- w A, B <- 0, E <- 0."""
        n, n_obs = self._n_act, self._n_obs
        candidates = (agents[:, None] * n_obs + np.arange(n_obs)).ravel()
        rows = candidates[self._written[candidates]]
        owner = rows // n_obs
        block = self._fold(rows, self._e[owner])
        block[:, n:2 * n] *= self._w[owner][:, None]
        block[:, 2 * n:] = 0.0
        self._table[rows] = block
        self._e[agents] = 0.0
        self._epoch[agents] = tick
        self._w[agents] = 1.0

    # ------------------------------------------------------------------ the loop

    def act(self, observations, tick, /) -> None:
        """Draw every agent's action into the bound `actions` array (and `pi`, `obs`); observations (N,) int64 in
        0..n_obs-1, refused before anything changes."""
        buffers.check_ready(self._ready)
        tick = buffers.integer(tick, buffers.INT64_BITS)
        observations = buffers.view(observations, "observations", "i", 8, self._N, False)
        if self._N and observations.view(np.uint64).max() >= self._n_obs:
            raise ValueError(f"observations must lie in 0..{self._n_obs - 1}")
        self._obs[:] = observations
        self._draw(tick)

    def act_raw(self, raw, tick, reduced_of_raw, turns_of_raw, out, /) -> None:
        """act() on raw observations (N,) int64 in 0..len(reduced_of_raw)-1: each is reduced by the tables
        (agent_worker.symmetry), the action drawn in the turned frame (kept in `actions` for observe), and `out`
        (N,) int64 gets it turned back, (a' + k) mod n_actions."""
        buffers.check_ready(self._ready)
        tick = buffers.integer(tick, buffers.INT64_BITS)
        n_raw = len(reduced_of_raw)
        raw = buffers.view(raw, "raw", "i", 8, self._N, False)
        reduced = buffers.view(reduced_of_raw, "reduced_of_raw", "i", 8, n_raw, False)
        turns = buffers.view(turns_of_raw, "turns_of_raw", "i", 8, n_raw, False)
        out = buffers.view(out, "out", "i", 8, self._N, True)
        refusal = f"raw observations must lie in 0..{n_raw - 1}"
        if self._N and raw.view(np.uint64).max() >= n_raw:
            raise ValueError(refusal)
        observations = reduced[raw]
        if self._N and observations.view(np.uint64).max() >= self._n_obs:
            raise ValueError(refusal)
        self._obs[:] = observations
        self._draw(tick)
        out[:] = np.fmod(self._actions + turns[raw], self._n_act)  # C's %: the sign of the dividend

    def _draw(self, tick: int) -> None:
        """Draw every agent's action for the observations in the bound `obs`."""
        n, pi = self._n_act, self._pi
        if self._mode == UNIFORM:
            pi[:] = 1.0 / n
        else:
            if self._learning:
                age = tick - self._epoch
                self._w[:] = self._powers[np.clip(age, 0, self._L - 1)]
                renewed = np.flatnonzero((np.abs(self._e) > CANCELLATION_BOUND * self._w) | (age >= self._L - 1))
                if renewed.size:
                    self._renew(renewed, tick)
            row = self._table[self._row0 + self._obs]
            if self._learning:
                pref = row[:, :n] + self._alpha * (self._e[:, None] * row[:, n:2 * n] - row[:, 2 * n:])
            elif self._mode == OLPOMDP:
                pref = row[:, :n]
            else:
                pref = row * self._scale
            top = pref[:, 0]
            for a in range(1, n):
                top = np.where(pref[:, a] > top, pref[:, a], top)
            p = _exp(pref - top[:, None])
            total = p[:, 0]
            for a in range(1, n):
                total = total + p[:, a]
            pi[:] = p / total[:, None]
        # Inverse CDF: the first action whose cumulative probability exceeds u.
        u = uniform(extend(self._prefix, tick))
        cdf = pi[:, 0]
        action = (cdf <= u).astype(np.int64)
        for a in range(1, n - 1):
            cdf = cdf + pi[:, a]
            action += cdf <= u
        self._actions[:] = action

    def observe(self, rewards, /) -> None:
        """r_{t+1} of every agent (N,) float64: OLPOMDP's trace and parameter update for the actions of the last
        act(); frozen and uniform tables do not learn."""
        buffers.check_ready(self._ready)
        if self._mode != OLPOMDP:
            return
        rewards = buffers.view(rewards, "rewards", "f", 8, self._N, False)
        n, rows = self._n_act, self._row0 + self._obs
        g = (self._actions[:, None] == self._action_index).astype(np.float64) - self._pi
        self._last_grad[:] = g
        if self._beta == 0.0:
            step = self._alpha * rewards
            self._table[rows, :n] = self._table[rows, :n] + step[:, None] * g
            return
        scaled = g / self._w[:, None]
        block = self._table[rows, n:]
        block[:, :n] += scaled
        block[:, n:] += scaled * self._e[:, None]
        self._table[rows, n:] = block
        # The rows of one call are of distinct agents; the new ones join `dirty` in increasing agent order.
        new = rows[~self._written[rows]]
        self._written[new] = True
        self._dirty[self._n_dirty:self._n_dirty + new.size] = new
        self._n_dirty += int(new.size)
        self._e += rewards * self._w

    def begin_try(self, tick, /) -> None:
        """A try starts: fold every written row into theta0 and zero the trace (z = 0)."""
        buffers.check_ready(self._ready)
        tick = buffers.integer(tick, buffers.INT64_BITS)
        if self._mode != OLPOMDP:
            return
        if self._beta > 0.0:
            n, rows = self._n_act, self._dirty[:self._n_dirty]
            block = self._fold(rows, self._e[rows // self._n_obs])
            block[:, n:] = 0.0
            self._table[rows] = block
            self._written[rows] = False
            self._n_dirty = 0
            self._e[:] = 0.0
        self._epoch[:] = tick
        self._last_grad[:] = 0.0
