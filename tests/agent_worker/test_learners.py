"""OLPOMDP against its formula, and its gradient estimate against finite differences."""

import numpy as np
import pytest

from agent_worker.learners import DEFAULT_ALPHA, DEFAULT_BETA, Olpomdp, TabularPolicy, UniformRandom
from agent_worker.registry import LearnerSpec, available, make_learner
from protocol.draws import Stream, key, uniform


def softmax(x):
    e = np.exp(x - x.max())
    return e / e.sum()


def test_sampling_is_inverse_cdf():
    """The first action whose cumulative probability exceeds u = uniform(key(seed, ACTION, id, tick))."""
    rng = np.random.default_rng(4)
    n, tick = 5000, 17
    theta = rng.normal(size=(n, 3, 4)) * 2
    seeds, ids = rng.integers(0, 2**40, n).astype(np.uint64), rng.integers(0, 50, n)
    obs = rng.integers(0, 3, n)
    actions = TabularPolicy(theta, seeds, ids).act(obs, tick)
    u = uniform(key(seeds, Stream.ACTION, ids, tick))
    cdf = np.cumsum([softmax(theta[i, obs[i]]) for i in range(n)], axis=1)
    assert actions.tolist() == [int(np.sum(c[:-1] <= x)) for c, x in zip(cdf, u)]
    one_hot = TabularPolicy(np.log([[[1e-300, 1.0, 1e-300, 1e-300]]] * 3), seeds[:3], ids[:3])
    assert one_hot.act(np.zeros(3, dtype=int), tick).tolist() == [1, 1, 1]


def test_hand_worked_steps():
    alpha, beta = 0.5, 0.5
    learner = Olpomdp(np.zeros((1, 2, 2)), seeds=[3], agent_ids=[0], alpha=alpha, beta=beta)
    learner.begin_try(0)
    a0 = int(learner.act(np.array([0]), 0)[0])
    learner.observe(np.array([0.0]))
    z = np.zeros((2, 2))
    z[0] = np.eye(2)[a0] - [0.5, 0.5]
    assert np.allclose(learner.trace()[0], z)
    assert np.allclose(learner.theta, 0.0)  # no reward, no change

    a1 = int(learner.act(np.array([1]), 1)[0])
    learner.observe(np.array([2.0]))
    z = beta * z
    z[1] += np.eye(2)[a1] - [0.5, 0.5]
    theta = alpha * 2.0 * z
    assert np.allclose(learner.trace()[0], z)
    assert np.allclose(learner.theta[0], theta)
    # e.g. a0 = 0, a1 = 1: theta = [[0.25, -0.25], [-0.5, 0.5]]

    a2 = int(learner.act(np.array([0]), 2)[0])
    pi = softmax(theta[0])
    assert np.allclose(learner._pi[0], pi)
    learner.observe(np.array([1.0]))
    z = beta * z
    z[0] += np.eye(2)[a2] - pi
    theta = theta + alpha * 1.0 * z
    assert np.allclose(learner.theta[0], theta)

    learner.begin_try(3)  # a new try resets the trace
    assert np.allclose(learner.trace(), 0.0)


@pytest.mark.parametrize("try_ticks", [37, 1000])
@pytest.mark.parametrize("beta", [0.0, 0.3, 0.9, 0.999])
def test_lazy_trace_equals_the_dense_formula_over_long_random_runs(beta, try_ticks):
    rng = np.random.default_rng(int(beta * 1000))
    n, n_obs, alpha = 5, 6, 0.1
    learner = Olpomdp(rng.normal(size=(n, n_obs, 3)), np.arange(n), np.arange(n), alpha, beta)
    theta = learner.theta.copy()
    z = np.zeros_like(theta)
    for tick in range(400):
        if tick % try_ticks == 0:
            learner.begin_try(tick)
            z[:] = 0.0
        obs = rng.integers(0, n_obs, n)
        actions = learner.act(obs, tick)
        rewards = rng.choice([0.0, 0.0, 0.0, 1.0, -2.0], n)
        for i in range(n):
            pi = softmax(theta[i, obs[i]])
            z[i] *= beta
            z[i, obs[i]] += np.eye(3)[actions[i]] - pi
            theta[i] += alpha * rewards[i] * z[i]
        learner.observe(rewards)
        assert np.allclose(learner.theta, theta, atol=1e-9)
    assert np.allclose(learner.trace(), z, atol=1e-9)


def test_frozen_and_uniform_policies_do_not_learn_and_draw_as_expected():
    many = TabularPolicy(np.repeat(np.log([[[0.7, 0.1, 0.1, 0.1]]]), 20000, 0), np.arange(20000), 0)
    counts = np.bincount(many.act(np.zeros(20000, dtype=int), 5), minlength=4) / 20000
    assert np.allclose(counts, [0.7, 0.1, 0.1, 0.1], atol=0.015)
    many.observe(np.ones(20000))
    assert np.allclose(many.theta, np.log([0.7, 0.1, 0.1, 0.1]))
    uniform = UniformRandom(20000, np.arange(20000), 1)
    counts = np.bincount(uniform.act(np.zeros(20000, dtype=int), 0), minlength=4) / 20000
    assert np.allclose(counts, 0.25, atol=0.015)


def test_draws_depend_only_on_seed_agent_and_tick():
    theta = np.random.default_rng(0).normal(size=(6, 4, 4))
    seeds, ids = np.array([1, 1, 2, 2, 3, 3]), np.array([0, 1, 0, 1, 0, 1])
    together = TabularPolicy(theta, seeds, ids).act(np.array([0, 1, 2, 3, 0, 1]), 42)
    alone = [TabularPolicy(theta[i:i + 1], seeds[i], ids[i]).act(np.array([[0, 1, 2, 3, 0, 1][i]]), 42)[0]
             for i in range(6)]
    assert together.tolist() == alone


# A two-state chain; the agent sees the state. Reward 1 on entering state 1.
# T[s, a, s'] : in 0, action 1 leads to 1 w.p. 0.9; in 1, action 1 leaves w.p. 0.7.
T = np.array([[[0.9, 0.1], [0.1, 0.9]], [[0.3, 0.7], [0.7, 0.3]]])


def average_reward(theta):
    pi = np.array([softmax(theta[s]) for s in range(2)])
    P = np.einsum("sa,sat->st", pi, T)
    evals, evecs = np.linalg.eig(P.T)
    d = np.real(evecs[:, np.argmin(abs(evals - 1))])
    d /= d.sum()
    return d[1]


def test_gradient_estimate_agrees_with_finite_differences():
    theta0 = np.array([[0.2, -0.1], [0.3, 0.0]])
    fd = np.zeros_like(theta0)
    for idx in np.ndindex(theta0.shape):
        h = np.zeros_like(theta0)
        h[idx] = 1e-5
        fd[idx] = (average_reward(theta0 + h) - average_reward(theta0 - h)) / 2e-5

    n, ticks, alpha, beta = 4000, 600, 1e-6, 0.95
    rng = np.random.default_rng(1)
    learner = Olpomdp(np.repeat(theta0[None], n, 0), np.arange(n), np.zeros(n), alpha, beta)
    state = (rng.random(n) < average_reward(theta0)).astype(int)  # start near stationarity
    learner.begin_try(0)
    for tick in range(ticks):
        a = learner.act(state, tick)
        state = (rng.random(n) < T[state, a, 1]).astype(int)
        learner.observe((state == 1).astype(float))
    estimate = (learner.theta - theta0).mean(axis=0) / (alpha * ticks)
    assert np.abs(estimate - fd).max() < 0.15 * np.abs(fd).max(), (estimate, fd)
    assert np.sign(estimate[0, 1] - estimate[0, 0]) == np.sign(fd[0, 1] - fd[0, 0])


def test_observations_outside_the_table_are_refused():
    learner = Olpomdp(np.zeros((2, 256, 4)), [0, 0], [0, 1], alpha=0.3, beta=0.8)
    with pytest.raises(ValueError, match="0..255"):
        learner.act(np.array([3, 256]), 0)
    with pytest.raises(ValueError, match="expected 2 observations"):
        learner.act(np.array([3]), 0)
    assert np.array_equal(learner.theta, np.zeros((2, 256, 4)))


@pytest.mark.parametrize("beta", [0.0, 0.5, 0.9])
def test_a_new_try_resets_the_trace_for_every_beta(beta):
    """After begin_try the first reward moves theta by alpha * r * (e_a - pi) in the row just
    seen, and nowhere else: nothing of the last try's trace is left."""
    alpha = 0.5
    learner = Olpomdp(np.zeros((2, 3, 4)), seeds=[1, 2], agent_ids=[0, 1], alpha=alpha, beta=beta)
    learner.begin_try(0)
    for tick, obs in enumerate([0, 1, 2, 1]):
        learner.act(np.array([obs, obs]), tick)
        learner.observe(np.array([1.0, 0.0]))  # rewards on the way: a trace worth keeping, were it kept
    assert np.abs(learner.trace()).sum() > 0
    learner.begin_try(4)
    assert np.array_equal(learner.trace(), np.zeros((2, 3, 4)))
    before = learner.theta.copy()
    pi = learner.probabilities(np.array([0, 0]))
    actions = learner.act(np.array([0, 0]), 4)
    learner.observe(np.array([2.0, 3.0]))
    change = learner.theta - before
    for i, reward in enumerate((2.0, 3.0)):
        expected = np.zeros((3, 4))
        expected[0] = alpha * reward * (np.eye(4)[actions[i]] - pi[i])
        assert np.allclose(change[i], expected, atol=1e-12), (beta, i)
    z = np.zeros((2, 3, 4))
    z[:, 0] = np.eye(4)[actions] - pi
    assert np.allclose(learner.trace(), z)


def test_a_trace_decay_of_one_and_observations_past_the_table_are_refused_by_name():
    with pytest.raises(ValueError, match=r"beta must lie in \[0, 1\)"):
        Olpomdp(np.zeros((1, 256, 4)), [0], [0], alpha=0.3, beta=1.0)
    policy = TabularPolicy(np.zeros((2, 256, 4)), [0, 0], [0, 1])
    assert policy.checked(np.array([0, 255])).tolist() == [0, 255]
    for outside in ([0, 256], [-1, 0]):
        with pytest.raises(ValueError, match="0..255"):
            policy.checked(np.array(outside))


def test_a_uniform_policy_takes_tables_of_its_shape_only_and_keeps_none():
    uniform_policy = UniformRandom(2, [0, 0], [0, 1])
    uniform_policy.set_params(np.ones((2, 256, 4)))  # accepted, and ignored
    assert np.array_equal(uniform_policy.get_params(), np.zeros((2, 256, 4)))
    for shape in ((1, 256, 4), (2, 1024, 4)):
        with pytest.raises(ValueError, match="parameters of shape"):
            uniform_policy.set_params(np.ones(shape))


def test_alpha_zero_is_a_learner_that_keeps_its_table():
    """alpha lies in [0, 1e6]: 0 is taken (a learner that acts and traces but never moves its table)."""
    theta = np.random.default_rng(2).normal(size=(2, 4, 4))
    learner = Olpomdp(theta, seeds=[1, 2], agent_ids=[0, 0], alpha=0.0, beta=0.5)
    learner.begin_try(0)
    for tick in range(20):
        learner.act(np.array([tick % 4, 3]), tick)
        learner.observe(np.array([5.0, 5.0]))
    assert np.array_equal(learner.get_params(), theta)
    with pytest.raises(ValueError, match=r"alpha must lie in \[0, 1e6\]"):
        Olpomdp(theta, seeds=[1, 2], agent_ids=[0, 0], alpha=-1e-9, beta=0.5)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_tables_with_non_finite_values_are_refused(bad):
    theta = np.zeros((1, 4, 4))
    theta[0, 2, 1] = bad
    for make in (lambda t: Olpomdp(t, [1], [0], 0.1, 0.5), lambda t: TabularPolicy(t, [1], [0])):
        with pytest.raises(ValueError, match="non-finite"):
            make(theta)
    learner = Olpomdp(np.zeros((1, 4, 4)), [1], [0], 0.1, 0.5)
    with pytest.raises(ValueError, match="non-finite"):
        learner.set_params(theta)


def test_olpomdp_by_name_takes_the_tuned_step_size_and_trace_decay():
    """docs/results.md: alpha 0.15 and beta 0.85 unless a learner's configuration says otherwise."""
    default = make_learner(LearnerSpec("olpomdp"), 1, [1], 0)
    assert (default.alpha, default.beta) == (DEFAULT_ALPHA, DEFAULT_BETA) == (0.15, 0.85)
    chosen = make_learner(LearnerSpec("olpomdp", {"alpha": 0.3, "beta": 0.5}), 1, [1], 0)
    assert (chosen.alpha, chosen.beta) == (0.3, 0.5)


def test_q_learning_drops_the_last_transition_of_a_try_when_the_next_begins():
    """agent_worker/qlearning.py: the update of (s_t, a_t) waits for s_{t+1}; a try that starts
    first drops it (the next state belongs to another situation)."""
    seeds = np.array([2], dtype=np.uint64)
    across, within = (make_learner(LearnerSpec("qlearning"), 1, seeds, 0) for _ in range(2))
    for learner in (across, within):
        learner.begin_try(0)
        (action,) = learner.act(np.array([5]), 0)
        learner.observe(np.array([1.0]))
    across.begin_try(1)
    for learner in (across, within):
        learner.act(np.array([7]), 1)
    assert not across.get_params().any()
    expected = np.zeros((1, 256, 4))
    expected[0, 5, action] = 0.1  # alpha * (r + gamma * max Q(s') - Q(s, a)), every Q zero
    assert np.array_equal(within.get_params(), expected)
    # Tables set between two ticks (a policy_set, a resume) drop the pending update too: it
    # belonged to the table that was replaced.
    given = np.random.default_rng(3).normal(size=(1, 256, 4))
    within.observe(np.array([1.0]))
    within.set_params(given)
    within.act(np.array([9]), 2)
    assert np.array_equal(within.get_params(), given)


def test_a_learners_unknown_option_is_refused_by_name():
    with pytest.raises(ValueError, match=r"learner 'olpomdp': bad options \{'gamma': 1\}"):
        make_learner(LearnerSpec("olpomdp", {"gamma": 1}), 1, np.array([1], dtype=np.uint64), 0)


def test_a_third_party_learner_that_cannot_be_loaded_is_refused_by_name(tmp_path, monkeypatch):
    """An installed entry point whose module fails to import: a usage error naming the learner
    and its entry point, not the third party's own traceback."""
    (tmp_path / "broken_learner.py").write_text("import no_such_dependency_of_igrl\n")
    info = tmp_path / "broken_learner-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-learner\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[igrl.learners]\nbroken = broken_learner:make\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "broken" in available()
    with pytest.raises(ValueError, match=r"^learner 'broken' \(broken_learner:make\) cannot be loaded: "
                                         r"No module named 'no_such_dependency_of_igrl'$"):
        make_learner(LearnerSpec("broken"), 1, [0], [0])


def test_a_learner_reports_the_options_it_was_built_with():
    """What a params file and a welcome carry as the learner's config, to build it again."""
    olpomdp = make_learner(LearnerSpec("olpomdp", {"alpha": 0.3, "beta": 0.8}), 1, [0], [0])
    assert olpomdp.config() == {"alpha": 0.3, "beta": 0.8}
    q = make_learner(LearnerSpec("qlearning", {"alpha": 0.5, "gamma": 0.7, "temperature": 0.4}), 1, [0], [0])
    assert q.config() == {"alpha": 0.5, "gamma": 0.7, "temperature": 0.4}


def test_qlearning_takes_gamma_below_1_only_and_bootstraps_from_each_worlds_own_table():
    seeds = np.array([1, 2], dtype=np.uint64)
    with pytest.raises(ValueError, match=r"gamma must lie in \[0, 1\), got 1.0"):
        make_learner(LearnerSpec("qlearning", {"gamma": 1.0}), 1, seeds[:1], 0)
    assert make_learner(LearnerSpec("qlearning", {"gamma": 0.0}), 1, seeds[:1], 0).config()["gamma"] == 0.0
    q = np.zeros((2, 256, 4))
    q[1, 9] = [4.0, 0.0, 0.0, 0.0]  # world 1 alone values state 9
    learner = make_learner(LearnerSpec("qlearning", {"alpha": 0.5, "gamma": 0.5}), 2, seeds, 0, q)
    actions = learner.act(np.array([5, 5]), 0)
    learner.observe(np.zeros(2))
    learner.act(np.array([9, 9]), 1)  # the update: alpha * (r + gamma * max Q_b(9) - Q_b(5, a))
    after = learner.get_params()
    assert after[0, 5, actions[0]] == 0.0 and after[1, 5, actions[1]] == 0.5 * 0.5 * 4.0


def test_qlearning_moves_q_toward_its_target_and_draws_from_softmax_of_q_over_the_temperature():
    """docs/learner.md's Q-learning: Q(s, a) <- Q + alpha (r + gamma max Q(s') - Q), and
    pi(s, .) = softmax(Q(s, .) / temperature)."""
    worlds = 2000
    q = np.zeros((worlds, 256, 4))
    q[:, 5] = [1.0, 0.0, 0.0, 0.0]
    q[:, 9] = [0.0, 2.0, 0.0, 0.0]
    learner = make_learner(LearnerSpec("qlearning", {"alpha": 0.5, "gamma": 0.5, "temperature": 0.1}), worlds,
                           np.arange(worlds, dtype=np.uint64), 0, q)
    actions = learner.act(np.full(worlds, 5), 0)
    # softmax([10, 0, 0, 0]): action 0 in all but about 3 in 22,000
    assert (actions == 0).mean() > 0.99
    learner.observe(np.ones(worlds))
    learner.act(np.full(worlds, 9), 1)
    after = learner.get_params()
    took = actions == 0
    assert np.array_equal(after[took, 5, 0], np.full(took.sum(), 1.0 + 0.5 * (1.0 + 0.5 * 2.0 - 1.0)))
