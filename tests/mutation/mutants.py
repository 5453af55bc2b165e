"""Small deliberate bugs, as data: the kind a developer makes (a check skipped, an off-by-one, an
index by position instead of by id, a swapped pair, a wrong constant, a rejection counted under
another kind, an early return), each with the tests that should catch it.  `tests.mutation.run`
puts each one in a copy of the tree in turn and runs its tests there (docs/testing.md).

Nine rounds.  FIRST_ROUND was written first, and tests were written afterwards for its survivors:
it no longer measures the suite honestly.  SECOND_ROUND was written later from the product code
alone, repeating none of the first round's edits; each of its mutants runs the whole test files
of its module's area (one constant per module below), not tests picked to catch it.  THIRD_ROUND
was written the same way, repeating no edit of the first two, FOURTH_ROUND the same way again
(from the product code and docs/, no test read), repeating no edit of the first three,
FIFTH_ROUND the same way again, repeating no edit of the first four, aimed at the modules and
functions they left untouched, SIXTH_ROUND the same way again, repeating no edit of the first
five, SEVENTH_ROUND the same way once more, repeating no edit of the first six, EIGHTH_ROUND
the same way again, repeating no edit of the first seven, and NINTH_ROUND the same way again,
repeating no edit of the first eight."""

from __future__ import annotations

from dataclasses import dataclass

SKIPPED = "a check skipped"
OFF_BY_ONE = "an off-by-one"
BY_POSITION = "an index by position instead of by id"
SWAPPED = "a swapped pair"
CONSTANT = "a wrong constant"
OTHER_KIND = "a rejection counted under another kind"
EARLY_RETURN = "an early return"


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str
    old: str
    """Text that occurs exactly once in the file."""
    new: str
    kind: str
    tests: tuple[str, ...]
    """pytest arguments: test files or node ids."""


RT = "tests/runtime/"
WORLD_RULES, ADMISSION, REJECTIONS = RT + "test_world_rules.py", RT + "test_admission.py", RT + "test_rejections.py"
GROWTH, EXPERIMENT_VALUES = "tests/orchestrator/test_growth_values.py", "tests/orchestrator/test_experiment_values.py"
MESSAGES = "tests/protocol/test_messages.py"
PENDING = RT + "test_batched_services.py::test_a_join_never_made_ready_gives_its_cell_back_within_two_seconds"

FIRST_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ world_service/service.py
    Mutant("service-any-key", "world_service/service.py",
           "if self.admission.sender_of(key) != agent_id or agent is None",
           "if agent is None", SKIPPED, (REJECTIONS,)),
    Mutant("service-token-unchecked", "world_service/service.py",
           "if not secrets.compare_digest(message.token, agent.token):", "if not message.token:", SKIPPED,
           (REJECTIONS,)),
    Mutant("service-other-tick-taken", "world_service/service.py",
           "if message_tick != tick or not isinstance(expected, str):", "if not isinstance(expected, str):",
           SKIPPED, (REJECTIONS,)),
    Mutant("service-late-answer-taken", "world_service/service.py",
           "if message_tick != tick or not isinstance(expected, str):",
           "if message.tick > tick or not isinstance(expected, str):", OFF_BY_ONE, (WORLD_RULES,)),
    Mutant("service-second-answer-taken", "world_service/service.py",
           "if message_tick != tick or not isinstance(expected, str):", "if message.tick != tick or expected is None:",
           SKIPPED, (REJECTIONS,)),
    Mutant("service-action-for-reward-only-tick", "world_service/service.py",
           "if (actions is None) != (expected == ACK):", "if actions is None and expected != ACK:", SKIPPED,
           (WORLD_RULES,)),
    Mutant("service-token-counted-as-agent", "world_service/service.py",
           'raise m.ProtocolError("token", f"wrong token for agent {message.agent}")',
           'raise m.ProtocolError("agent", f"wrong token for agent {message.agent}")', OTHER_KIND, (REJECTIONS,)),
    Mutant("service-detached-one-miss-late", "world_service/service.py",
           "if agent.misses >= self.config.max_misses:", "if agent.misses > self.config.max_misses:", OFF_BY_ONE,
           (WORLD_RULES,)),
    Mutant("service-misses-never-reset", "world_service/service.py",
           "agent.misses, agent.acted = 0, tick", "agent.acted = tick", SKIPPED, (WORLD_RULES,)),
    Mutant("service-actions-by-position", "world_service/service.py", "actions[:, agent_id] = action",
           "actions[:, list(answers).index(agent_id)] = action", BY_POSITION, (WORLD_RULES,)),
    Mutant("service-ticks-by-position", "world_service/service.py",
           "for agent in agents:\n            a = agent.id\n", "for a, agent in enumerate(agents):\n", BY_POSITION,
           (WORLD_RULES,)),
    Mutant("service-cell-not-freed", "world_service/service.py",
           "if agent.attached:\n            self.core.remove_agent(agent.id)\n", "if agent.attached:\n", SKIPPED,
           (WORLD_RULES,)),
    Mutant("service-leaver-waited-for", "world_service/service.py",
           "            self._awaiting.pop(agent.id, None)  # no need to wait out its deadline\n", "", SKIPPED,
           (WORLD_RULES + "::test_an_agent_leaving_during_a_tick_is_not_waited_for_and_its_cell_is_freed",)),
    Mutant("service-no-stop-on-detach", "world_service/service.py",
           'if kind != "left" and agent.publisher is not None:', 'if kind == "left" and agent.publisher is not None:',
           SWAPPED, (WORLD_RULES,)),
    Mutant("service-flush-tick-before", "world_service/service.py",
           "agent.send_tick(self.engine.tick, None,", "agent.send_tick(self.engine.tick - 1, None,", OFF_BY_ONE,
           (WORLD_RULES,)),
    Mutant("service-flush-counts-everyone", "world_service/service.py",
           "return sum(1 for v in answers.values() if v is None)", "return len(answers)", SKIPPED, (WORLD_RULES,)),
    Mutant("service-join-junk-not-counted", "world_service/service.py",
           '            self._reject(error, "join")\n', "", EARLY_RETURN, (REJECTIONS,)),
    # ------------------------------------------------------------ world_service/admission.py
    Mutant("admission-pending-cap", "world_service/admission.py", "MAX_PENDING = 64", "MAX_PENDING = 65",
           CONSTANT, (ADMISSION,)),
    Mutant("admission-full-off-by-one", "world_service/admission.py", "if free_cells < len(self.agents) + 1",
           "if free_cells < len(self.agents)", OFF_BY_ONE,
           (PENDING,)),
    Mutant("admission-ids-reused", "world_service/admission.py",
           "agent_id = max(slots, self._next_id)", "agent_id = max(self.agents, default=-1) + 1",
           SKIPPED, (ADMISSION,)),
    Mutant("admission-expected-unchecked", "world_service/admission.py",
           "        if only_expected and not any(a.label in self.expected for a in self.agents.values() if not "
           "a.attached):\n            return None\n", "", SKIPPED, (ADMISSION,)),
    Mutant("admission-ready-timeout", "world_service/admission.py", "READY_TIMEOUT = 1.5", "READY_TIMEOUT = 15",
           CONSTANT, (PENDING,)),
    # ------------------------------------------------------------ world_service/control.py, lockstep.py
    Mutant("control-remove-counted-as-field", "world_service/control.py",
           'raise m.ProtocolError("agent", f"no agent', 'raise _refuse(f"no agent', OTHER_KIND, (REJECTIONS,)),
    Mutant("control-try-missed-since-start", "world_service/control.py", '"missed": world.missed - missed',
           '"missed": world.missed', SKIPPED, (WORLD_RULES,)),
    Mutant("service-try-start-attaches-no-one", "world_service/service.py",
           "only_expected = self.config.orchestrated and not try_start", "only_expected = self.config.orchestrated",
           SKIPPED, (ADMISSION,)),
    Mutant("lockstep-reward-owed-twice", "world_service/lockstep.py", "        self._owed[:, agent] = 0.0\n", "",
           SKIPPED, (WORLD_RULES,)),
    Mutant("lockstep-new-try-every-tick", "world_service/lockstep.py",
           "            self._starting.discard(agent)\n            return True", "            return True", SKIPPED,
           (WORLD_RULES,)),
    Mutant("lockstep-new-try-by-position", "world_service/lockstep.py", "self._starting = set(self.present())",
           "self._starting = set(range(len(self.present())))", BY_POSITION, (WORLD_RULES,)),
    # ------------------------------------------------------------ world_service/engine.py and the kernels' twins
    Mutant("engine-resize-brings-back-the-absent", "world_service/engine.py",
           "world._agent_present[:] = self._agent_present", "world._agent_present[:] = True", SKIPPED,
           ("tests/world_service/test_placement_roster_and_order.py", WORLD_RULES)),
    Mutant("engine-map-by-position", "world_service/engine.py", "owners = ids[colours[ids] == colour]",
           "owners = np.flatnonzero(colours == colour)", BY_POSITION,
           ("tests/world_service/test_placement_roster_and_order.py", "tests/world_service/test_load_map.py",
            WORLD_RULES)),
    Mutant("engine-joining-cell-drawn-a-tick-late", "world_service/engine.py",
           "random_cells(self.tick, agent, cells)\n        else:",
           "random_cells(self.tick + 1, agent, cells)\n        else:",
           OFF_BY_ONE, ("tests/world_service/test_kernel.py",)),
    Mutant("engine-absent-agent-removed-again", "world_service/engine.py",
           "if not (0 <= agent < self.n_agents) or not self._agent_present[agent]:",
           "if not (0 <= agent < self.n_agents):", SKIPPED,
           ("tests/world_service/test_placement_roster_and_order.py", "tests/world_service/test_kernel_misuse.py")),
    Mutant("twin-diagonal-swapped", "world_service/_kernel_py.py", "np.where(dy > 0, 2, 3))",
           "np.where(dy > 0, 3, 2))", SWAPPED, ("tests/world_service/test_kernel_twin.py",)),
    Mutant("twin-sector-swapped", "world_service/_kernel_py.py", "np.where(dx > 0, 2, 6))", "np.where(dx > 0, 6, 2))",
           SWAPPED, ("tests/world_service/test_kernel_twin.py",)),
    Mutant("twin-mth-free-off-by-one", "world_service/_kernel_py.py", "np.cumsum(free, axis=1) > m[:, None]",
           "np.cumsum(free, axis=1) >= m[:, None]", OFF_BY_ONE, ("tests/world_service/test_kernel_twin.py",)),
    Mutant("twin-learner-reward-unweighted", "agent_worker/_tabular_py.py", "self._e += rewards * self._w",
           "self._e += rewards", CONSTANT, ("tests/agent_worker/test_tabular_twin.py",)),
    # ------------------------------------------------------------ agent_worker/worker.py, learners.py
    Mutant("worker-policy-set-sets-nothing", "agent_worker/worker.py",
           "self.set_tables(m.tables_of(request.shape, request.params), request.world)",
           "m.tables_of(request.shape, request.params)", EARLY_RETURN,
           (RT + "test_growth_values_over_zenoh.py::test_policy_set_then_policy_get_returns_exactly_what_was_set",)),
    Mutant("worker-policy-set-world-by-position", "agent_worker/worker.py", "current[world] = theta[0]",
           "current[0] = theta[0]", BY_POSITION,
           (RT + "test_growth_values_over_zenoh.py::test_policy_set_then_policy_get_returns_exactly_what_was_set",)),
    Mutant("worker-world-out-of-range", "agent_worker/worker.py", "if world is not None and world >= self.batch:",
           "if world is not None and world > self.batch:", OFF_BY_ONE,
           (RT + "test_growth_values_over_zenoh.py::test_policy_set_then_policy_get_returns_exactly_what_was_set",)),
    Mutant("worker-every-world-table-0", "agent_worker/worker.py", "return theta[np.arange(batch) % len(theta)]",
           "return theta[np.zeros(batch, dtype=np.int64)]", BY_POSITION, (RT + "test_growth_values_over_zenoh.py",)),
    Mutant("worker-start-from-agent-0", "agent_worker/worker.py", "agent = int(same[0])", "agent = 0", BY_POSITION,
           ("tests/agent_worker/test_params.py",)),
    Mutant("learner-beta-one-accepted", "agent_worker/learners.py", "if not 0.0 <= beta < 1.0:",
           "if not 0.0 <= beta <= 1.0:", OFF_BY_ONE, ("tests/agent_worker/test_learners.py",)),
    Mutant("learner-observation-bound", "agent_worker/learners.py", "observations.max() >= self.n_obs",
           "observations.max() > self.n_obs", OFF_BY_ONE, ("tests/agent_worker/test_learners.py",)),
    Mutant("learner-rewards-by-row", "agent_worker/learners.py", "self._e[rows // self.n_obs]",
           "self._e[rows % self.n]", BY_POSITION, ("tests/agent_worker/test_learners.py",
                                                     "tests/agent_worker/test_tabular_twin.py")),
    Mutant("learner-random-takes-any-table", "agent_worker/learners.py",
           "        check_table(params, (self.n, self.n_obs, self.n_actions))  # accepted, and ignored\n",
           "        pass\n", SKIPPED, ("tests/agent_worker/test_learners.py",)),
    # ------------------------------------------------------------ orchestrator/training.py, curriculum.py
    Mutant("training-clone-the-first", "orchestrator/training.py",
           "source = sources[colour][len(have) % len(sources[colour])]", "source = sources[colour][0]", BY_POSITION,
           (GROWTH,)),
    Mutant("training-clone-from-zeros", "orchestrator/training.py",
           "agent = runtime.add_agent(colour, learner, runtime.params(source), info)",
           "agent = runtime.add_agent(colour, learner, None, info)", SKIPPED, (GROWTH,)),
    Mutant("training-start-one-table", "orchestrator/training.py", "None if start is None else start[:, i], info)",
           "None if start is None else start[:, 0], info)", BY_POSITION, (GROWTH,)),
    Mutant("training-curve-window-overrun", "orchestrator/training.py",
           "take = min(fusions.shape[1] - done, self.window - self._in_window)", "take = fusions.shape[1] - done",
           SKIPPED, ("tests/orchestrator/test_measures.py",)),
    Mutant("training-resume-of-another-run", "orchestrator/training.py",
           '        _check_resumable(state["identity"], config.identity())\n', "", SKIPPED,
           ("tests/orchestrator/test_interrupt_and_resume.py::test_run_curriculum_resumes_only_a_checkpoint_of_its_own"
            "_run",)),
    Mutant("curriculum-shrink-by-one", "orchestrator/curriculum.py", "if has[colour] < had[colour]:",
           "if has[colour] < had[colour] - 1:", OFF_BY_ONE, ("tests/orchestrator/test_curriculum.py",)),
    Mutant("curriculum-then-swapped", "orchestrator/curriculum.py", "last.width, last.height, None,",
           "last.height, last.width, None,", SWAPPED, ("tests/orchestrator/test_curriculum.py",)),
    Mutant("curriculum-zero-ticks", "orchestrator/curriculum.py",
           "or isinstance(value, bool) or value < 1:", "or isinstance(value, bool) or value < 0:", OFF_BY_ONE,
           ("tests/orchestrator/test_curriculum.py",)),
    # ------------------------------------------------------------ orchestrator: supervision, zenoh_runtime, sweep
    Mutant("supervision-one-restart-short", "orchestrator/supervision.py", "if sum(deaths.values()) > max_restarts:",
           "if sum(deaths.values()) >= max_restarts:", OFF_BY_ONE,
           (RT + "test_supervision.py::test_a_worker_killed_mid_run_is_restarted_and_the_run_ends_as_undisturbed",)),
    Mutant("supervision-rewind-to-the-start", "orchestrator/supervision.py", "resume=last[0], on_checkpoint=keep",
           "resume=resume, on_checkpoint=keep", CONSTANT,
           (RT + "test_supervision.py::test_a_worker_attached_by_hand_exits_when_the_world_restarts_and_its_agent_"
            "comes_back",)),
    Mutant("zenoh-runtime-signal-sign", "orchestrator/zenoh_runtime.py", 'f"was killed by signal {-status}"',
           'f"was killed by signal {status}"', SWAPPED,
           (RT + "test_two_modes.py::test_kill_9_of_a_worker_mid_run_is_noticed_at_once",)),
    Mutant("zenoh-runtime-one-replica", "orchestrator/zenoh_runtime.py",
           'args += ["--params", str(start), "--params-agent", "0"]',
           'args += ["--params", str(start), "--params-agent", "0", "--params-replica", "0"]', BY_POSITION,
           (RT + "test_growth_values_over_zenoh.py",)),
    Mutant("zenoh-runtime-no-flush-before-reading", "orchestrator/zenoh_runtime.py",
           '        self.control("flush", timeout=10.0 + 2 * self.deadline)\n', "", SKIPPED,
           (RT + "test_two_modes.py::test_tables_read_after_a_try_have_learned_from_its_last_tick",)),
    Mutant("sweep-shares-to-the-busiest", "orchestrator/sweep.py", "k = loads.index(min(loads))",
           "k = loads.index(max(loads))", SWAPPED,
           ("tests/orchestrator/test_sweeps.py::test_every_unit_falls_in_exactly_one_share_and_shares_weigh_alike",)),
    Mutant("sweep-share-unchecked", "orchestrator/sweep.py",
           "if settings_json(found.settings) != settings_json(settings) or found.share != share:",
           "if settings_json(found.settings) != settings_json(settings):", SKIPPED,
           ("tests/orchestrator/test_sweeps.py::test_a_folder_of_another_experiment_is_refused",)),
    # ------------------------------------------------------------ orchestrator: experiments, evaluation, stats, checks
    Mutant("experiments-cloned-shares-scratch-seed", "orchestrator/experiments.py",
           "derived_seed(seed, phase, agents, cubes, start is not None)", "derived_seed(seed, phase, agents, cubes)",
           SKIPPED, (EXPERIMENT_VALUES,)),
    Mutant("experiments-measure-on-learning-worlds", "orchestrator/experiments.py",
           "scale.series, derived_seed(seed, 2, agents, cubes))", "scale.series, derived_seed(seed, 1))", CONSTANT,
           (EXPERIMENT_VALUES,)),
    Mutant("experiments-series-of-train-batch", "orchestrator/experiments.py",
           "Population(10, 10, agents, cubes, scale.series,", "Population(10, 10, agents, cubes, scale.train_batch,",
           CONSTANT, (EXPERIMENT_VALUES,)),
    Mutant("experiments-group-ticks-per-agent", "orchestrator/experiments.py",
           "self.group_agent_ticks // agents // self.try_ticks", "self.group_agent_ticks // self.try_ticks",
           SKIPPED, (EXPERIMENT_VALUES + "::test_a_groups_learning_budget_is_shared_out_by_agent_as_documented",)),
    Mutant("evaluation-one-replica-one-group", "orchestrator/evaluation.py", "if replicas > 1 else",
           "if replicas > 0 else", OFF_BY_ONE, ("tests/orchestrator/test_measures.py",)),
    Mutant("evaluation-replaced-every-chunk", "orchestrator/evaluation.py", "place=done == 0", "place=True",
           CONSTANT, ("tests/orchestrator/test_measures.py", "tests/orchestrator/test_reproducibility.py")),
    Mutant("stats-t-one-degree", "orchestrator/stats.py", "return 2 * theta / math.pi", "return theta / math.pi",
           CONSTANT, (EXPERIMENT_VALUES,)),
    Mutant("stats-t-degrees-off-by-one", "orchestrator/stats.py", "t_quantile(len(x) - 1)", "t_quantile(len(x))",
           OFF_BY_ONE, (EXPERIMENT_VALUES,)),
    Mutant("stats-group-means-by-count", "orchestrator/stats.py",
           "np.bincount(index, weights=values) / np.bincount(index)",
           "np.bincount(index, weights=values) / len(keys)", CONSTANT, ("tests/orchestrator/test_measures.py",)),
    Mutant("checks-height-unchecked", "orchestrator/checks.py", "if width < 3 or height < 3:", "if width < 3:",
           SKIPPED, ("tests/orchestrator/test_api.py::test_a_grid_under_three_cells_a_side_is_refused_either_way",)),
    Mutant("checks-utf8-line-off-by-one", "orchestrator/checks.py",
           "line = data[:failure.start].count(b\"\\n\") + 1", "line = data[:failure.start].count(b\"\\n\")",
           OFF_BY_ONE, ("tests/orchestrator/test_cli_refusals.py",)),
    # ------------------------------------------------------------ protocol: messages, seeds, draws
    Mutant("messages-upper-bound-excluded", "protocol/messages.py", "not low <= value <= high:",
           "not low <= value < high:", OFF_BY_ONE, (MESSAGES,)),
    Mutant("messages-bool-as-int", "protocol/messages.py",
           "    if type(value) is not int or not low <= value <= high:",
           "    if not isinstance(value, int) or not low <= value <= high:", SKIPPED, (MESSAGES,)),
    Mutant("messages-version-as-float", "protocol/messages.py",
           "if type(version) is not int or version != PROTOCOL_VERSION:", "if version != PROTOCOL_VERSION:",
           SKIPPED, (MESSAGES, REJECTIONS)),
    Mutant("messages-oversized-at-the-limit", "protocol/messages.py", "if len(payload) > limit:",
           "if len(payload) >= limit:", OFF_BY_ONE, (MESSAGES,)),
    Mutant("messages-fixmap-of-15-refused", "protocol/messages.py", "range(0x80, 0x90)", "range(0x80, 0x8F)",
           OFF_BY_ONE, (MESSAGES,)),
    Mutant("messages-long-actions-taken", "protocol/messages.py", "if len(packed) != batch:",
           "if len(packed) < batch:", SKIPPED, (REJECTIONS,)),
    Mutant("messages-observation-1024", "protocol/messages.py", "if observations.max() > 1023:",
           "if observations.max() > 1024:",
           OFF_BY_ONE, (MESSAGES,)),
    Mutant("seeds-first-world-ignored", "protocol/seeds.py", "np.arange(first, first + batch, dtype=np.uint64)",
           "np.arange(batch, dtype=np.uint64)", SKIPPED, ("tests/orchestrator/test_reproducibility.py",
                                                           "tests/orchestrator/test_measures.py")),
    Mutant("seeds-derived-on-the-world-stream", "protocol/seeds.py", "Stream.DERIVED, *counters",
           "Stream.WORLD, *counters", CONSTANT, (EXPERIMENT_VALUES,)),
    Mutant("seeds-largest-refused", "protocol/seeds.py", "not 0 <= int(seed) <= MAX_SEED",
           "not 0 <= int(seed) < MAX_SEED", OFF_BY_ONE, ("tests/protocol/test_seeds.py",)),
    Mutant("draws-shifts-swapped", "protocol/draws.py", "x = x ^ (x >> _S30)\n    x = x * _M1\n    x = x ^ (x >> _S27)",
           "x = x ^ (x >> _S27)\n    x = x * _M1\n    x = x ^ (x >> _S30)", SWAPPED, (MESSAGES,)),
    Mutant("draws-counter-without-golden", "protocol/draws.py", "return _mix(h + c * GOLDEN + GOLDEN)",
           "return _mix(h + c * GOLDEN)", CONSTANT, (MESSAGES,)),
    Mutant("draws-uniform-52-bits", "protocol/draws.py", "for s in (30, 27, 31, 11))", "for s in (30, 27, 31, 12))",
           CONSTANT, (MESSAGES,)),
)


# ---------------------------------------------------------------------------------------- the second round
# The test files a developer changing each module would run: whole files, by area, the same for
# every mutant of the module.  Its first run (2026-12-18, docs/testing.md): 33 of 48 caught; each of
# the 15 survivors changes what the code does and breaks a documented promise, none is equivalent,
# so none was taken out.

OR = "tests/orchestrator/"
AW = "tests/agent_worker/"
WORLD_SERVICE = (WORLD_RULES, REJECTIONS, ADMISSION, RT + "test_batched_services.py", RT + "test_services.py",
                 RT + "test_missed_deadlines.py", RT + "test_local_link.py")
"""world_service/service.py, admission.py, control.py, command.py: the runtime tests that drive a world service."""
LOCKSTEP = WORLD_SERVICE + (OR + "test_reproducibility.py", GROWTH)
"""world_service/lockstep.py, the core of both runtimes: the world service's tests and the in-process ones."""
WORKER = (RT + "test_growth_values_over_zenoh.py", RT + "test_forgeries.py", RT + "test_services.py",
          RT + "test_missed_deadlines.py", AW + "test_params.py", RT + "test_local_link.py")
WORKER_COMMAND = (AW + "test_params.py", RT + "test_services.py", OR + "test_cli_refusals.py",
                  OR + "test_rough_edges.py")
LEARNERS = (AW + "test_learners.py", AW + "test_tabular_twin.py", AW + "test_step.py")
PARAMS = (AW + "test_params.py", GROWTH, OR + "test_measures.py", OR + "test_cli_refusals.py",
          OR + "test_rough_edges.py")
STEP = (AW + "test_step.py", AW + "test_learners.py", AW + "test_symmetry.py", OR + "test_reproducibility.py")
TRAINING = (GROWTH, OR + "test_curriculum.py", OR + "test_reproducibility.py", OR + "test_interrupt_and_resume.py",
            OR + "test_measures.py", RT + "test_two_modes.py")
ZENOH_RUNTIME = (RT + "test_two_modes.py", RT + "test_growth_values_over_zenoh.py")
SUPERVISION = (RT + "test_supervision.py", OR + "test_interrupt_and_resume.py", RT + "test_rejoin.py")
REPLAY = (OR + "test_replay_journal.py", RT + "test_replay.py")
CURRICULUM = (OR + "test_curriculum.py", OR + "test_auto_curriculum.py", GROWTH, OR + "test_replay_journal.py")
AUTO_CURRICULUM = (OR + "test_auto_curriculum.py", OR + "test_curriculum.py", RT + "test_auto_over_zenoh.py")
STATS = (EXPERIMENT_VALUES, OR + "test_measures.py")
EXPERIMENTS = (EXPERIMENT_VALUES, OR + "test_experiments.py", OR + "test_measures.py")
EXPERIMENT_RUN = (OR + "test_experiments.py", OR + "test_sweeps.py", OR + "test_cli_refusals.py")
SWEEP = (OR + "test_sweeps.py", OR + "test_experiments.py", RT + "test_experiments_over_processes.py")
CLI = (OR + "test_cli.py", OR + "test_cli_refusals.py", OR + "test_rough_edges.py", OR + "test_json_docs.py")
"""orchestrator/commands/*.py and job_setup.py: the command line's tests."""
API = (OR + "test_api.py", RT + "test_api_docs.py", RT + "test_api_run.py")
PROTOCOL = (MESSAGES, REJECTIONS, RT + "test_forgeries.py", "tests/protocol/test_inbox.py",
            "tests/protocol/test_local_link.py", RT + "test_local_link.py")
SESSION = ("tests/protocol/test_secret.py", "tests/protocol/test_tls.py", RT + "test_tls_netns.py",
           RT + "test_services.py")
SEEDS = ("tests/protocol/test_seeds.py", MESSAGES, OR + "test_reproducibility.py")
"""protocol/seeds.py and draws.py."""

SECOND_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ world_service/service.py
    Mutant("service2-unattached-sender-taken", "world_service/service.py",
           "or agent is None or not agent.attached:", "or agent is None:", SKIPPED, WORLD_SERVICE),
    Mutant("service2-stale-counted-as-field", "world_service/service.py",
           'raise m.ProtocolError("stale", f"action of agent', 'raise m.ProtocolError("field", f"action of agent',
           OTHER_KIND, WORLD_SERVICE),
    Mutant("service2-action-for-a-later-tick-taken", "world_service/service.py",
           "if message_tick != tick or not isinstance(expected, str):",
           "if message.tick < tick or not isinstance(expected, str):", OFF_BY_ONE, WORLD_SERVICE),
    Mutant("service2-missed-deadlines-detach-as-left", "world_service/service.py",
           'self.remove(agent, "detached", f"missed', 'self.remove(agent, "left", f"missed', CONSTANT, WORLD_SERVICE),
    Mutant("service2-expired-id-keeps-its-cell", "world_service/service.py",
           "        self.core.remove_agent(self.core.add_agent(colour))\n", "        self.core.add_agent(colour)\n",
           SKIPPED, WORLD_SERVICE),
    Mutant("service2-leave-without-its-token", "world_service/service.py",
           "if not secrets.compare_digest(message.token, agent.token):",
           "if not isinstance(message, m.Leave) and not secrets.compare_digest(message.token, agent.token):",
           SKIPPED, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/admission.py
    Mutant("admission2-ready-agent-expires", "world_service/admission.py",
           "agent is not None and not agent.ready and now - agent.welcomed",
           "agent is not None and now - agent.welcomed", SKIPPED, WORLD_SERVICE),
    Mutant("admission2-pending-cap-counts-the-attached", "world_service/admission.py",
           "if len(self.agents) - len(self.roster) >= MAX_PENDING:", "if len(self.agents) >= MAX_PENDING:", SKIPPED,
           WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/control.py
    Mutant("control2-try-agents-by-position", "world_service/control.py", '"agents": [a.id for a in world.attached()]',
           '"agents": list(range(len(world.attached())))', BY_POSITION, WORLD_SERVICE),
    Mutant("control2-try-unplaced-by-default", "world_service/control.py",
           'place = m.bool_field(args, "place") if "place" in args else True',
           'place = m.bool_field(args, "place") if "place" in args else False', CONSTANT, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/lockstep.py, command.py
    Mutant("lockstep2-reward-handed-over-as-zero", "world_service/lockstep.py", "reward = self._owed[:, agent].copy()",
           "reward = self._owed[:, agent]", SKIPPED, LOCKSTEP),
    Mutant("lockstep2-joiner-begins-no-try", "world_service/lockstep.py",
           "        self._starting.add(agent)\n        return agent\n", "        return agent\n", SKIPPED, LOCKSTEP),
    Mutant("world-command2-deadline-and-misses-swapped", "world_service/command.py",
           "args.rules or rules_from(args), args.deadline, args.max_misses,",
           "args.rules or rules_from(args), args.max_misses, args.deadline,", SWAPPED, WORLD_SERVICE),
    # ------------------------------------------------------------ agent_worker/worker.py, command.py
    Mutant("worker2-replayed-ticks-taken", "agent_worker/worker.py", "            self._signed = number\n", "", SKIPPED,
           WORKER),
    Mutant("worker2-policy-set-keeps-the-old-lineage", "agent_worker/worker.py",
           "                    self.lineage = dict(request.lineage)\n", "", SKIPPED, WORKER),
    Mutant("worker2-world-gone-exits-0", "agent_worker/worker.py", "return 1 if worker.world_gone else 0", "return 0",
           CONSTANT, WORKER),
    Mutant("worker-command2-checkpoint-checked-at-exit", "agent_worker/command.py",
           '        check_output(args.checkpoint.replace("{agent}", "0"), "--checkpoint")  # made writable now, not at '
           "exit\n", "", SKIPPED, WORKER_COMMAND),
    # ------------------------------------------------------------ agent_worker/learners.py, params.py, step.py
    Mutant("learner2-raw-table-fed-reduced", "agent_worker/learners.py",
           "        if self.n_obs == N_RAW_OBSERVATIONS:  # a table over raw observations wants them raw\n"
           '            self.observation = "raw"\n', "", SKIPPED, LEARNERS),
    Mutant("params2-start-copied-by-position-not-colour", "agent_worker/params.py",
           "            learned = np.flatnonzero(self.colours == c)",
           "            learned = np.arange(len(self.colours))", BY_POSITION, PARAMS),
    Mutant("params2-every-world-from-replica-0", "agent_worker/params.py",
           "worlds = np.arange(replicas) % self.theta.shape[0]", "worlds = np.zeros(replicas, dtype=np.int64)",
           BY_POSITION, PARAMS),
    Mutant("step2-new-try-before-the-last-reward", "agent_worker/step.py",
           "        self.finish(reward)\n        if new_try:\n            self.learner.begin_try(tick)\n",
           "        if new_try:\n            self.learner.begin_try(tick)\n        self.finish(reward)\n",
           SWAPPED, STEP),
    # ------------------------------------------------------------ orchestrator/training.py (growth, resume)
    Mutant("training2-clones-become-sources", "orchestrator/training.py",
           "sources = {c: list(ids) for c, ids in by_colour.items()}", "sources = by_colour", SKIPPED, TRAINING),
    Mutant("training2-grows-one-too-many", "orchestrator/training.py", "        if len(have) >= wanted:",
           "        if len(have) > wanted:", OFF_BY_ONE, TRAINING),
    Mutant("training2-resume-at-tick-0", "orchestrator/training.py",
           "runtime.configure(e.width, e.height, e.cube_colours, tick=position.tick)",
           "runtime.configure(e.width, e.height, e.cube_colours)", SKIPPED, TRAINING),
    # ------------------------------------------------------------ orchestrator/zenoh_runtime.py, supervision.py
    Mutant("zenoh-runtime2-fusions-world-first", "orchestrator/zenoh_runtime.py",
           'dtype="<u4").reshape(ticks, self.batch)\n        return fusions.T.astype(np.int64)',
           'dtype="<u4").reshape(self.batch, ticks)\n        return fusions.astype(np.int64)', SWAPPED, ZENOH_RUNTIME),
    Mutant("zenoh-runtime2-world-not-orchestrated", "orchestrator/zenoh_runtime.py",
           '"--log-level", "info", "--orchestrated"]', '"--log-level", "info"]', SKIPPED, ZENOH_RUNTIME),
    Mutant("supervision2-told-it-rewinds-to-the-start", "orchestrator/supervision.py",
           "on_restart(death, last[0])", "on_restart(death, resume)", CONSTANT, SUPERVISION),
    # ------------------------------------------------------------ orchestrator/replay.py
    Mutant("replay2-hand-agent-taken-before-its-tick", "orchestrator/replay.py",
           "self._changes[0].agent == core.world.n_agents and self._changes[0].tick == core.tick:",
           "self._changes[0].agent == core.world.n_agents:", SKIPPED, REPLAY),
    # ------------------------------------------------------------ orchestrator/curriculum.py, auto_curriculum.py
    Mutant("curriculum2-growth-from-no-agent-of-the-colour", "orchestrator/curriculum.py",
           "        if has[colour] > had[colour] and had[colour] == 0:\n            raise CurriculumError(\n"
           '                f"{where}: {has[colour]} {COLOUR_NAMES[colour]} agents where the experiment before it has '
           'none "\n                "to copy them from")\n', "", SKIPPED, CURRICULUM),
    Mutant("curriculum2-written-without-its-growth", "orchestrator/curriculum.py",
           "if before is None or before.agent_colours != e.agent_colours:", "if before is None:", SKIPPED, CURRICULUM),
    Mutant("auto2-success-over-ticks-not-worlds", "orchestrator/auto_curriculum.py", "np.mean(fusions.sum(axis=1) > 0)",
           "np.mean(fusions.sum(axis=0) > 0)", SWAPPED, AUTO_CURRICULUM),
    # ------------------------------------------------------------ orchestrator/stats.py, experiments.py
    Mutant("stats2-t-searched-below-t1", "orchestrator/stats.py", "low, high = 0.0, 13.0", "low, high = 0.0, 12.0",
           CONSTANT, STATS),
    Mutant("experiments2-2a2c-on-fig2s-run-seed", "orchestrator/experiments.py",
           "config = RunConfig(curriculum, derived_seed(seed, 1), scale.train_batch,",
           "config = RunConfig(curriculum, derived_seed(seed, 4), scale.train_batch,", CONSTANT, EXPERIMENTS),
    Mutant("experiments2-one-seed-without-its-interval", "orchestrator/experiments.py",
           "interval = values[0] if len(values) == 1 else mean_interval([v.mean for v in values])",
           "interval = mean_interval([v.mean for v in values])", SKIPPED, EXPERIMENTS),
    # ------------------------------------------------------------ orchestrator/experiment_run.py, sweep.py
    Mutant("experiment-run2-out-not-checked-first", "orchestrator/experiment_run.py",
           '    check_output(str(folder / "results.json"), "--out")\n    if config.runtime', "    if config.runtime",
           SKIPPED, EXPERIMENT_RUN),
    Mutant("experiment-run2-curve-ticks-truncated", "orchestrator/experiment_run.py",
           "if scale.then_ticks % scale.try_ticks or scale.curve_ticks % scale.try_ticks:",
           "if scale.then_ticks % scale.try_ticks:", SKIPPED, EXPERIMENT_RUN),
    Mutant("sweep2-share-off-by-one", "orchestrator/sweep.py", "owner[u.key] == share.index - 1]",
           "owner[u.key] == share.index]", OFF_BY_ONE, SWEEP),
    Mutant("sweep2-cut-line-off-by-one", "orchestrator/sweep.py", "if number == len(lines):",
           "if number == len(lines) - 1:", OFF_BY_ONE, SWEEP),
    # ------------------------------------------------------------ the command line: job_setup.py, commands/*.py; api.py
    Mutant("job-setup2-then-ticks-truncated", "orchestrator/job_setup.py",
           '        if rest:\n            raise UsageError(f"--then-ticks {job.then_ticks} is not a whole number of '
           'tries of {try_ticks}")\n', "", SKIPPED, CLI),
    Mutant("cli2-repeated-seeds-accepted", "orchestrator/commands/experiment.py",
           "any(s < 0 or s >= 2**64 for s in seeds) or len(set(seeds)) != len(seeds):",
           "any(s < 0 or s >= 2**64 for s in seeds):", SKIPPED, CLI),
    Mutant("cli2-two-run-ids-accepted", "orchestrator/commands/services.py",
           "    if args.run_id and args.run_option and args.run_id != args.run_option:\n"
           '        raise UsageError(f"two run ids, {args.run_id} and --run {args.run_option}: give one")\n', "",
           SKIPPED, CLI),
    Mutant("api2-learned-in-counts-world-0-only", "orchestrator/api.py",
           "world_seeds(config.seed, config.series))", "world_seeds(config.seed, 1))", CONSTANT, API),
    # ------------------------------------------------------------ protocol: messages, session, seeds, draws
    Mutant("messages2-non-finite-reward-taken", "protocol/messages.py",
           "    if not np.isfinite(rewards).all():\n        raise ProtocolError(\"field\", \"'reward' holds a "
           "non-finite number\")\n", "", SKIPPED, PROTOCOL),
    Mutant("messages2-unknown-control-op-taken", "protocol/messages.py",
           "        if op not in CONTROL_OPS:\n            raise ProtocolError(\"field\", f\"unknown control op "
           "{op!r}; known: {', '.join(CONTROL_OPS)}\")\n", "", SKIPPED, PROTOCOL),
    Mutant("messages2-type-not-accepted-taken", "protocol/messages.py",
           "if kind is None or (accepted and kind not in accepted):", "if kind is None:", SKIPPED, PROTOCOL),
    Mutant("session2-loopback-listen-with-tls", "protocol/session.py",
           "return [] if run_tls.current() is not None else [ANY_LOOPBACK_PORT]", "return [ANY_LOOPBACK_PORT]",
           SKIPPED, SESSION),
    Mutant("seeds2-bool-taken-as-a-seed", "protocol/seeds.py",
           "if isinstance(seed, bool) or not isinstance(seed, (int, np.integer))",
           "if not isinstance(seed, (int, np.integer))", SKIPPED, SEEDS),
    Mutant("draws2-seed-without-golden", "protocol/draws.py", "np.asarray(seed, dtype=np.uint64)) + GOLDEN)",
           "np.asarray(seed, dtype=np.uint64)))", CONSTANT, SEEDS),
)


# ---------------------------------------------------------------------------------------- the third round
# Written later again from the product code alone, repeating no edit of the first two rounds; each
# mutant runs the area constant of its module (new ones below for modules no constant covered).

WS = "tests/world_service/"
ENGINE = (WS + "test_placement_roster_and_order.py", WS + "test_load_map.py", WS + "test_kernel.py",
          WS + "test_kernel_misuse.py", WS + "test_engine_vs_reference.py", WS + "test_rules.py",
          WS + "test_pettingzoo.py")
"""world_service/engine.py: the engine's tests."""
MAPS = (WS + "test_load_map.py", WS + "test_placement_roster_and_order.py", OR + "test_curriculum.py",
        OR + "test_cli_refusals.py")
"""world_service/maps.py: maps loaded, parsed in curricula and map files."""
PERCEPTION = (WS + "test_perception.py", WS + "test_pettingzoo.py", OR + "test_cli.py")
"""world_service/perception.py: perception, the PettingZoo observations, igrl perceive."""
REGISTRY = (AW + "test_learners.py", AW + "test_step.py", OR + "test_cli_refusals.py", RT + "test_services.py")
"""agent_worker/registry.py: learners by name, in-process and in a worker."""
HEURISTIC = (AW + "test_heuristic.py", EXPERIMENT_VALUES)
"""agent_worker/heuristic.py."""

THIRD_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ world_service/service.py
    Mutant("service3-late-agent-given-twice-the-deadline", "world_service/service.py",
           "due = time.monotonic() + self.config.deadline", "due = time.monotonic() + 2 * self.config.deadline",
           CONSTANT, WORLD_SERVICE),
    Mutant("service3-flush-rewards-by-roster-position", "world_service/service.py",
           "self.core.owed(agent.id)", "self.core.owed(self.attached().index(agent))", BY_POSITION, WORLD_SERVICE),
    Mutant("service3-leave-counted-as-detached", "world_service/service.py",
           'self.remove(agent, "left", "it asked to leave")', 'self.remove(agent, "detached", "it asked to leave")',
           CONSTANT, WORLD_SERVICE),
    Mutant("service3-action-for-a-reward-only-tick-counted-as-stale", "world_service/service.py",
           'raise m.ProtocolError("field", "an action answers a perception',
           'raise m.ProtocolError("stale", "an action answers a perception', OTHER_KIND, WORLD_SERVICE),
    Mutant("service3-full-by-inner-cells", "world_service/service.py",
           "free = self.engine.width * self.engine.height - self.engine.n_cubes",
           "free = (self.engine.width - 2) * (self.engine.height - 2) - self.engine.n_cubes", CONSTANT,
           WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/admission.py
    Mutant("admission3-attached-before-its-worker-is-ready", "world_service/admission.py",
           "if agent is None or not agent.ready:", "if agent is None:", SKIPPED, WORLD_SERVICE),
    Mutant("admission3-action-key-by-roster-position", "world_service/admission.py",
           "self._action_keys[self.keys.action(agent.id)] = agent.id",
           "self._action_keys[self.keys.action(agent.id)] = len(self.roster) - 1", BY_POSITION, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/control.py
    Mutant("control3-configure-that-does-not-fit-taken", "world_service/control.py",
           "    if not fits(width, height, agents, len(cubes)):\n"
           '        raise _refuse(f"{agents} agents and {len(cubes)} cubes do not fit {width}x{height}")\n', "",
           SKIPPED, WORLD_SERVICE),
    Mutant("control3-remove-reason-ignored", "world_service/control.py", 'world.remove(agent, "detached", reason)',
           'world.remove(agent, "detached", "removed by the orchestrator")', CONSTANT, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/engine.py, maps.py, perception.py
    Mutant("engine3-cell-freed-in-world-0-only", "world_service/engine.py",
           "self._grid[np.flatnonzero(placed), self._agent_cell[placed, agent]] = EMPTY",
           "self._grid[0, self._agent_cell[0, agent]] = EMPTY", BY_POSITION, ENGINE),
    Mutant("engine3-far-border-inner", "world_service/engine.py",
           "self._inner = (x >= 1) & (x < width - 1) & (y >= 1) & (y < height - 1)",
           "self._inner = (x >= 1) & (x < width) & (y >= 1) & (y < height)", OFF_BY_ONE, ENGINE),
    Mutant("engine3-resize-resets-the-clock", "world_service/engine.py", "        world.tick = self.tick\n", "",
           SKIPPED, ENGINE),
    Mutant("maps3-cube-on-the-far-border-taken", "world_service/maps.py",
           "if x in (0, width - 1) or y in (0, height - 1):", "if x in (0, width) or y in (0, height):", OFF_BY_ONE,
           MAPS),
    Mutant("perception3-cy-and-cb-swapped", "world_service/perception.py",
           'cy = property(lambda self: self._part(1), doc="dir(cy), 0..7")\n'
           '    cb = property(lambda self: self._part(2), doc="dir(cb), 0..7")',
           'cy = property(lambda self: self._part(2), doc="dir(cy), 0..7")\n'
           '    cb = property(lambda self: self._part(1), doc="dir(cb), 0..7")', SWAPPED, PERCEPTION),
    # ------------------------------------------------------------ agent_worker/worker.py
    Mutant("worker3-policy-get-of-a-world-gives-world-0", "agent_worker/worker.py",
           "theta = theta[world:world + 1]", "theta = theta[0:1]", BY_POSITION, WORKER),
    Mutant("worker3-checkpoint-keeps-the-starting-lineage", "agent_worker/worker.py",
           '"lineage": self.lineage}],', '"lineage": self.config.lineage}],', CONSTANT, WORKER),
    Mutant("worker3-leave-sent-after-a-stop", "agent_worker/worker.py",
           'if not self.world_gone and not self.reason.startswith("stopped by the world"):',
           "if not self.world_gone:", SKIPPED, WORKER),
    # ------------------------------------------------------------ agent_worker/learners.py, params.py, step.py ...
    Mutant("learner3-alpha-zero-refused", "agent_worker/learners.py", "if not 0.0 <= alpha <= 1e6:",
           "if not 0.0 < alpha <= 1e6:", OFF_BY_ONE, LEARNERS),
    Mutant("learner3-non-finite-table-taken", "agent_worker/learners.py",
           "    if not np.isfinite(theta).all():\n        raise ValueError(\"parameters hold non-finite values\")\n",
           "", SKIPPED, LEARNERS),
    Mutant("params3-every-agent-of-a-colour-copies-the-first", "agent_worker/params.py",
           "source[wanted] = learned[np.arange(len(wanted)) % len(learned)]", "source[wanted] = learned[0]",
           BY_POSITION, PARAMS),
    Mutant("params3-directory-taken-as-output", "agent_worker/params.py",
           "    if target.is_dir():\n"
           '        raise OutputPathError(f"{option} {path}: is a directory; give a file name inside it")\n', "",
           SKIPPED, PARAMS),
    Mutant("step3-unknown-observation-taken", "agent_worker/step.py",
           '        if learner.observation not in ("reduced", "raw"):\n'
           '            raise ValueError(f"learner {learner.name!r} wants {learner.observation!r} observations; "\n'
           "                             \"expected 'reduced' or 'raw'\")\n", "", SKIPPED, STEP),
    Mutant("symmetry3-frame-turned-the-other-way", "agent_worker/symmetry.py",
           "cy_turned, cb_turned = (cy - 2 * oa) % 8, (cb - 2 * oa) % 8",
           "cy_turned, cb_turned = (cy + 2 * oa) % 8, (cb + 2 * oa) % 8", SWAPPED, STEP),
    Mutant("registry3-default-alpha-and-beta-swapped", "agent_worker/registry.py",
           "alpha: float = DEFAULT_ALPHA, beta: float = DEFAULT_BETA) -> Learner:",
           "alpha: float = DEFAULT_BETA, beta: float = DEFAULT_ALPHA) -> Learner:", SWAPPED, REGISTRY),
    Mutant("heuristic3-blue-near-its-cube-by-the-yellow-bit", "agent_worker/heuristic.py",
           "chosen_action(cb, cy, bool(nb))", "chosen_action(cb, cy, bool(ny))", SWAPPED, HEURISTIC),
    # ------------------------------------------------------------ orchestrator/training.py, zenoh_runtime.py
    Mutant("training3-clone-lineage-lost", "orchestrator/training.py",
           "        lineage[agent] = info\n        have.append(agent)", "        have.append(agent)", SKIPPED,
           TRAINING),
    Mutant("training3-checkpoint-a-try-late", "orchestrator/training.py",
           "position.tick - last_checkpoint >= config.checkpoint_every",
           "position.tick - last_checkpoint > config.checkpoint_every", OFF_BY_ONE, TRAINING),
    Mutant("zenoh-runtime3-workers-not-watched", "orchestrator/zenoh_runtime.py",
           "                self._workers[agent] = child\n", "", SKIPPED, ZENOH_RUNTIME),
    # ------------------------------------------------------------ orchestrator/journal.py, replay.py
    Mutant("journal3-each-line-overwrites-the-last", "orchestrator/journal.py",
           'with open(self.path, "a", encoding="utf-8") as out:', 'with open(self.path, "w", encoding="utf-8") as out:',
           CONSTANT, REPLAY),
    Mutant("replay3-rewind-drops-a-change-at-its-tick", "orchestrator/replay.py",
           "if c.tick < rewound]", "if c.tick <= rewound]", OFF_BY_ONE, REPLAY),
    Mutant("replay3-map-with-a-hand-agent-refused", "orchestrator/replay.py",
           "self._core().begin_try(start, agents_may_differ=True)", "self._core().begin_try(start)", SKIPPED,
           REPLAY),
    # ------------------------------------------------------------ orchestrator/curriculum.py, auto_curriculum.py
    Mutant("curriculum3-agents-beside-a-map-ignored", "orchestrator/curriculum.py",
           '        if "agents" in entry or "cubes" in entry:\n'
           "            raise CurriculumError(f\"{where}: 'agents' and 'cubes' go with 'random'; a map brings its "
           'own")\n', "", SKIPPED, CURRICULUM),
    Mutant("auto3-replays-kept-for-replay-again", "orchestrator/auto_curriculum.py",
           'if v >= s.low and st.origin != "replay"]', "if v >= s.low]", SKIPPED, AUTO_CURRICULUM),
    # ------------------------------------------------------------ orchestrator/experiments.py, stats.py
    Mutant("experiments3-auto-pairs-share-a-run-seed-across-cubes", "orchestrator/experiments.py",
           "derived_seed(seed, 5, cubes)", "derived_seed(seed, 5)", SKIPPED, EXPERIMENTS),
    Mutant("experiments3-group-grown-from-the-8x8-pairs", "orchestrator/experiments.py",
           "learned(seed, curriculum_only=True), s.group_ticks(agents)", "learned(seed), s.group_ticks(agents)",
           CONSTANT, EXPERIMENTS),
    Mutant("stats3-even-df-one-term-too-many", "orchestrator/stats.py", "for k in range(1, df // 2):",
           "for k in range(1, df // 2 + 1):", OFF_BY_ONE, STATS),
    Mutant("stats3-population-standard-deviation", "orchestrator/stats.py", "float(x.std(ddof=1))",
           "float(x.std())", CONSTANT, STATS),
    # ------------------------------------------------------------ orchestrator/sweep.py, experiment_run.py
    Mutant("sweep3-cheapest-units-shared-first", "orchestrator/sweep.py",
           "for unit in sorted(all_units, key=lambda u: -u.cost):",
           "for unit in sorted(all_units, key=lambda u: u.cost):", SWAPPED, SWEEP),
    Mutant("experiment-run3-with-auto-ignored", "orchestrator/experiment_run.py",
           '        if self.with_auto and self.name not in ("table2", "fig2"):\n'
           '            raise UsageError(f"--with-auto adds a grid to table2 and a curve to fig2, not to '
           '{self.name}")\n', "", SKIPPED, EXPERIMENT_RUN),
    # ------------------------------------------------------------ the command line: job_setup.py, commands/*.py
    Mutant("job-setup3-ticks-truncated", "orchestrator/job_setup.py",
           "        if job.ticks % try_ticks:\n"
           '            raise UsageError(f"--ticks {job.ticks} is not a whole number of tries of {try_ticks} '
           '(--try-ticks)")\n', "", SKIPPED, CLI),
    Mutant("cli3-seed-range-without-its-last", "orchestrator/commands/experiment.py",
           "list(range(int(low), int(high) + 1))", "list(range(int(low), int(high)))", OFF_BY_ONE, CLI),
    Mutant("cli3-beta-of-1-taken", "orchestrator/commands/experiment.py",
           "if not all(low <= v < high for v in values):", "if not all(low <= v <= high for v in values):",
           OFF_BY_ONE, CLI),
    Mutant("cli3-attach-params-and-copy-from-both-taken", "orchestrator/commands/services.py",
           "        if args.params:\n"
           '            raise UsageError("give at most one of --params and --copy-from")\n', "", SKIPPED, CLI),
    # ------------------------------------------------------------ protocol: messages, secret, arguments
    Mutant("messages3-action-4-taken", "protocol/messages.py", 'optional_int_field(d, "action", 0, 3))',
           'optional_int_field(d, "action", 0, 4))', OFF_BY_ONE, PROTOCOL),
    Mutant("messages3-last-signed-message-taken-again", "protocol/messages.py", "if number <= after:",
           "if number < after:", OFF_BY_ONE, PROTOCOL),
    Mutant("secret3-group-readable-secret-file-taken", "protocol/secret.py",
           "mode & (stat.S_IRWXG | stat.S_IRWXO)", "mode & stat.S_IRWXO", SKIPPED, SESSION),
    Mutant("arguments3-nan-taken", "protocol/arguments.py",
           "if not math.isfinite(value) or value < low or value > high",
           "if value < low or value > high", SKIPPED, CLI),
)

# ---------------------------------------------------------------------------------------- the fourth round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first three rounds, weighted to the modules they covered least; each mutant runs the area
# constant of its module (orchestrator/commands/replay.py: REPLAY; jobs.py's restart: SUPERVISION).

FOURTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ orchestrator/training.py, zenoh_runtime.py
    Mutant("training4-curve-window-counts-carried-over", "orchestrator/training.py",
           "                self._counted[:] = 0\n", "", SKIPPED, TRAINING),
    Mutant("training4-experiment-first-tick-at-its-end", "orchestrator/training.py",
           '        starts.append({**e.as_dict(), "first_tick": tick})\n        tick += e.total_ticks\n',
           '        tick += e.total_ticks\n        starts.append({**e.as_dict(), "first_tick": tick})\n',
           OFF_BY_ONE, TRAINING),
    Mutant("training4-resumed-curve-window-restarts", "orchestrator/training.py",
           'state["in_window"], state["elapsed"])', '0, state["elapsed"])', SKIPPED, TRAINING),
    Mutant("training4-hand-agent-lineage-empty", "orchestrator/training.py",
           'lineage.get(a, {"attached_by": "hand"})', "lineage.get(a, {})", CONSTANT, TRAINING),
    Mutant("zenoh-runtime4-world-plays-from-world-0", "orchestrator/zenoh_runtime.py",
           '"--world", str(world),', '"--world", "0",', CONSTANT, ZENOH_RUNTIME),
    Mutant("zenoh-runtime4-hand-agents-journaled-as-ours", "orchestrator/zenoh_runtime.py",
           'by="orchestrator" if ours else "hand"', 'by="orchestrator"', SKIPPED, ZENOH_RUNTIME),
    # ------------------------------------------------------------ orchestrator/supervision.py, jobs.py (a restart)
    Mutant("supervision4-unrecoverable-names-the-first-checkpoint", "orchestrator/supervision.py",
           "raise Unrecoverable(death, deaths, last[0]) from None",
           "raise Unrecoverable(death, deaths, resume) from None", CONSTANT, SUPERVISION),
    Mutant("jobs4-death-journaled-as-rewound-to-the-start", "orchestrator/jobs.py",
           'rewound_to = checkpoint.meta["ticks"] if checkpoint else 0', "rewound_to = 0", CONSTANT, SUPERVISION),
    # ------------------------------------------------------------ orchestrator/replay.py, commands/replay.py
    Mutant("replay4-orchestrators-agents-leaving-refused", "orchestrator/replay.py",
           'elif kind in ("left", "detached") and entry.get("by") == "hand":',
           'elif kind in ("left", "detached"):', SKIPPED, REPLAY),
    Mutant("replay4-other-parameters-exit-0", "orchestrator/commands/replay.py",
           "    return 0 if same else 1", "    return 0", CONSTANT, REPLAY),
    Mutant("replay4-journal-of-another-run-taken", "orchestrator/commands/replay.py",
           "    if runtime.left_over():\n"
           "        first = runtime.left_over()[0]\n"
           '        raise ReplayError(f"{run_dir}: the journal has agent {first.agent} coming in at tick '
           '{first.tick}, which the "\n'
           '                          "replayed run never reached: the journal does not belong to this run")\n',
           "", SKIPPED, REPLAY),
    # ------------------------------------------------------------ orchestrator/curriculum.py, auto_curriculum.py
    Mutant("curriculum4-error-names-the-line-before", "orchestrator/curriculum.py",
           "enumerate(text.splitlines(), start=1)", "enumerate(text.splitlines())", OFF_BY_ONE, CURRICULUM),
    Mutant("curriculum4-written-without-its-new-cubes", "orchestrator/curriculum.py",
           "if before is None or before.cube_colours != e.cube_colours:", "if before is None:", SKIPPED, CURRICULUM),
    Mutant("curriculum4-chosen-start-gets-full-tries", "orchestrator/curriculum.py",
           'Experiment(e.ticks, len(entry["tries"]), e.width',
           "Experiment(e.ticks, e.auto.tries_per_start, e.width", CONSTANT, CURRICULUM),
    Mutant("auto4-walk-depth-one-tick", "orchestrator/auto_curriculum.py",
           'source.depth + self.settings.walk, "walk")', 'source.depth + 1, "walk")', CONSTANT, AUTO_CURRICULUM),
    Mutant("auto4-4x3-grid-refused", "orchestrator/auto_curriculum.py",
           "if settings.width < 4 or settings.height < 3:",
           "if settings.width < 4 or settings.height < 4:", OFF_BY_ONE, AUTO_CURRICULUM),
    Mutant("auto4-success-of-the-last-try-only", "orchestrator/auto_curriculum.py",
           'entry["success"] = float(np.mean(entry["tries"]))', 'entry["success"] = success', SKIPPED, AUTO_CURRICULUM),
    # ------------------------------------------------------------ orchestrator/experiments.py, stats.py, evaluation.py
    Mutant("experiments4-random-and-heuristic-grids-swapped", "orchestrator/experiments.py",
           '"random": None, "heuristic": heuristic_tables(),',
           '"random": heuristic_tables(), "heuristic": None,', SWAPPED, EXPERIMENTS),
    Mutant("experiments4-curve-point-at-the-curriculum-end-kept", "orchestrator/experiments.py",
           "if tick > after]", "if tick >= after]", OFF_BY_ONE, EXPERIMENTS),
    Mutant("stats4-interval-not-clipped-at-the-floor", "orchestrator/stats.py",
           "low = mean - half if floor is None else max(floor, mean - half)", "low = mean - half", SKIPPED, STATS),
    Mutant("evaluation4-more-replicas-than-series", "orchestrator/evaluation.py",
           "min(population.series, tables.theta.shape[0])", "tables.theta.shape[0]", SKIPPED, EXPERIMENTS),
    # ------------------------------------------------------------ orchestrator/sweep.py, experiment_run.py
    Mutant("sweep4-differing-units-merged", "orchestrator/sweep.py",
           "            if key in joined.pieces and joined.pieces[key] != piece:\n"
           '                raise UsageError(f"merge: unit {list(key)} differs between the folders (other code or '
           'backend?)")\n',
           "", SKIPPED, SWEEP),
    Mutant("sweep4-merge-missing-one-unit-taken", "orchestrator/sweep.py",
           '    if missing:\n        raise UsageError(f"merge: {len(missing)} units',
           '    if len(missing) > 1:\n        raise UsageError(f"merge: {len(missing)} units', OFF_BY_ONE, SWEEP),
    Mutant("experiment-run4-finished-results-overwritten", "orchestrator/experiment_run.py",
           '    if (folder / "results.json").exists():\n'
           '        raise UsageError(f"--out {folder}: holds the results of an earlier run; choose another --out, or '
           'remove "\n'
           '                         "the folder to run it again")\n',
           "", SKIPPED, EXPERIMENT_RUN),
    Mutant("experiment-run4-share-folder-k-and-n-swapped", "orchestrator/experiment_run.py",
           'f"-share-{self.share.index}-of-{self.share.count}"',
           'f"-share-{self.share.count}-of-{self.share.index}"', SWAPPED, EXPERIMENT_RUN),
    # ------------------------------------------------------------ api.py, jobs.py, job_setup.py, commands/*.py, cli.py
    Mutant("api4-random-baseline-plays-the-heuristic", "orchestrator/api.py",
           'heuristic_tables() if config.baseline == "heuristic" else None',
           'heuristic_tables() if config.baseline == "random" else None', SWAPPED, API),
    Mutant("jobs4-run-without-out-taken", "orchestrator/jobs.py",
           "    if job.out is None:\n"
           '        raise UsageError("--out: a run over processes writes its parameters and checkpoints; give a '
           'params file")\n',
           "", SKIPPED, API),
    Mutant("job-setup4-short-run-window-of-1000", "orchestrator/job_setup.py",
           "window = min(DEFAULT_WINDOW, curriculum.total_ticks)", "window = DEFAULT_WINDOW", SKIPPED, CLI),
    Mutant("job-setup4-resume-into-its-own-out-refused", "orchestrator/job_setup.py",
           "if out is not None and (job.resume is None or Path(job.resume).resolve() != out.resolve()):",
           "if out is not None:", SKIPPED, CLI),
    Mutant("job-setup4-alpha-and-beta-swapped", "orchestrator/job_setup.py",
           '{"alpha": job.alpha, "beta": job.beta}', '{"alpha": job.beta, "beta": job.alpha}', SWAPPED, CLI),
    Mutant("cli4-share-0-taken", "orchestrator/commands/experiment.py",
           "if not 1 <= share.index <= share.count:", "if not 0 <= share.index <= share.count:", OFF_BY_ONE, CLI),
    Mutant("cli4-params-saved-elsewhere-exits-0", "orchestrator/commands/train.py",
           "return EXIT_RUNTIME if training.outputs_failed or training.params != out else 0",
           "return EXIT_RUNTIME if training.outputs_failed else 0", SKIPPED, CLI),
    Mutant("cli4-no-color-ignored", "orchestrator/commands/services.py",
           'return stream.isatty() and not environ.get("NO_COLOR")', "return stream.isatty()", SKIPPED, CLI),
    Mutant("cli4-machinery-failure-exits-2", "orchestrator/cli.py",
           "    except (WorkerError, RuntimeFailure) as error:  # a process of a run failed, or did not answer\n"
           '        print(f"igrl {args.command}: error: {error}", file=sys.stderr)\n'
           "        return EXIT_RUNTIME\n",
           "    except (WorkerError, RuntimeFailure) as error:  # a process of a run failed, or did not answer\n"
           '        print(f"igrl {args.command}: error: {error}", file=sys.stderr)\n'
           "        return EXIT_USAGE\n", OTHER_KIND, CLI),
    Mutant("cli4-step-plays-the-run-seed-as-a-world-seed", "orchestrator/commands/inspect.py",
           "    seed = world_seed(args.seed)", "    seed = args.seed", CONSTANT, CLI),
    # ------------------------------------------------------------ agent_worker: worker, command, params, qlearning ...
    Mutant("worker4-policy-origin-is-the-current-table", "agent_worker/worker.py",
           "theta = self.origin if origin else self.step.learner.get_params()",
           "theta = self.step.learner.get_params()", SKIPPED, WORKER),
    Mutant("worker4-one-world-set-from-several-tables", "agent_worker/worker.py",
           "        if world is not None and len(theta) != 1:\n"
           '            raise ValueError(f"one table for world {world}, got {len(theta)}")\n',
           "", SKIPPED, WORKER),
    Mutant("worker-command4-params-agent-and-replica-swapped", "agent_worker/command.py",
           "starting_params(args.params, args.colour, args.params_agent, args.params_replica)",
           "starting_params(args.params, args.colour, args.params_replica, args.params_agent)",
           SWAPPED, WORKER_COMMAND),
    Mutant("params4-output-keeps-mkstemps-0600", "agent_worker/params.py",
           "        os.fchmod(fd, 0o666 & ~umask)  # mkstemp makes 0600; an output is as readable as any other file\n",
           "", SKIPPED, PARAMS),
    Mutant("params4-other-version-loaded", "agent_worker/params.py",
           "            if version != VERSION:\n"
           '                raise fail(f"parameter file version {version}; this igrl reads version {VERSION}")\n',
           "", SKIPPED, PARAMS),
    Mutant("qlearning4-transition-kept-across-tries", "agent_worker/qlearning.py",
           "    def begin_try(self, tick: int) -> None:\n        self._pending = None\n",
           "    def begin_try(self, tick: int) -> None:\n        pass\n", SKIPPED, LEARNERS),
    Mutant("step4-reward-observed-again", "agent_worker/step.py",
           "            self.learner.observe(reward)\n            self.acted = False\n",
           "            self.learner.observe(reward)\n", SKIPPED, STEP),
    # ------------------------------------------------------------ world_service: service, control, command, maps ...
    Mutant("service4-efficiency-summed-over-worlds", "world_service/service.py",
           "1000.0 * sum(window) / len(window) / self.batch",
           "1000.0 * sum(window) / len(window)", SKIPPED, WORLD_SERVICE),
    Mutant("service4-gone-worker-counted-as-detached", "world_service/service.py",
           'self.remove(agent, "left", "its worker is gone")',
           'self.remove(agent, "detached", "its worker is gone")', CONSTANT, WORLD_SERVICE),
    Mutant("control4-view-off-by-default", "world_service/control.py",
           'world.view = m.bool_field(args, "on") if "on" in args else True',
           'world.view = m.bool_field(args, "on") if "on" in args else False', CONSTANT, WORLD_SERVICE),
    Mutant("control4-configure-tick-ignored", "world_service/control.py",
           "world.core.resize(width, height, cubes, tick)",
           "world.core.resize(width, height, cubes)", SKIPPED, WORLD_SERVICE),
    Mutant("world-command4-colour-rule-inverted", "world_service/command.py",
           "return Rules(not args.any_colour_fusion,", "return Rules(args.any_colour_fusion,", SWAPPED, WORLD_SERVICE),
    Mutant("maps4-error-column-0-based", "world_service/maps.py",
           'where = f"{source}:{number}:{x + 1}"', 'where = f"{source}:{number}:{x}"', OFF_BY_ONE, MAPS),
    Mutant("maps4-agent-letters-swapped", "world_service/maps.py",
           'cells[p.y][p.x] = "YB"[p.colour]', 'cells[p.y][p.x] = "BY"[p.colour]', SWAPPED, MAPS),
    Mutant("pettingzoo4-truncated-a-tick-late", "world_service/pettingzoo.py",
           "over = self.tick >= self.max_ticks", "over = self.tick > self.max_ticks", OFF_BY_ONE, PERCEPTION),
    # ------------------------------------------------------------ protocol: messages, keys, draws, secret
    Mutant("messages4-non-finite-float-field-taken", "protocol/messages.py",
           "    if type(value) is float:\n        if math.isfinite(value):\n            return value\n",
           "    if type(value) is float:\n        return value\n", SKIPPED, PROTOCOL),
    Mutant("messages4-mac-unchecked", "protocol/messages.py",
           "head[-8 - len(_MAC_TAIL):-8] != _MAC_TAIL \\\n"
           '            or not hmac.compare_digest(hmac.digest(key, head, "sha256")[:MAC_BYTES], mac):',
           "head[-8 - len(_MAC_TAIL):-8] != _MAC_TAIL:", SKIPPED, PROTOCOL),
    Mutant("messages4-junk-counted-as-type", "protocol/messages.py",
           'raise ProtocolError("garbage", "a message is a msgpack map; this does not start as one")',
           'raise ProtocolError("type", "a message is a msgpack map; this does not start as one")',
           OTHER_KIND, PROTOCOL),
    Mutant("keys4-run-id-prefix-taken", "protocol/keys.py",
           "not _RUN_ID.fullmatch(run)", "not _RUN_ID.match(run)", SKIPPED, PROTOCOL),
    Mutant("draws4-multipliers-swapped", "protocol/draws.py",
           "    x = x * _M1\n    x = x ^ (x >> _S27)\n    x = x * _M2\n",
           "    x = x * _M2\n    x = x ^ (x >> _S27)\n    x = x * _M1\n", SWAPPED, SEEDS),
    Mutant("secret4-any-character-taken", "protocol/secret.py",
           "if not 16 <= len(secret) <= 256 or not set(secret) <= _ALPHABET:",
           "if not 16 <= len(secret) <= 256:", SKIPPED, SESSION),
)

# ---------------------------------------------------------------------------------------- the fifth round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first four rounds, aimed at what they did not touch: TensorBoard scalars and pictures,
# progress, checks, configs, the command line's watch, step, perceive and replay, the replay of
# agents that leave, the restart's stand-by and rejoin, heuristic, symmetry, registry, params
# loading, PettingZoo, pictures, observations, TLS, session, keys, arguments, inbox, buffers.  Each
# mutant runs the area constant of its module; code that serves only a restart (stand_down,
# labels_from, stand_by, --stand-by) runs SUPERVISION, the journal's `acted` REPLAY,
# and tracking.py and the curve's picture the one new constant, TRACKING.

TRACKING = (OR + "test_tracking.py", RT + "test_tracking_over_processes.py")
"""orchestrator/tracking.py and the learning curve's picture: TensorBoard scalars, curve PNGs."""

FIFTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ orchestrator/tracking.py, figures.py, jobs.py
    Mutant("tracking5-resumed-run-writes-its-old-windows", "orchestrator/tracking.py",
           "        self.last = after\n", "        self.last = -1\n", CONSTANT, TRACKING),
    Mutant("tracking5-windows-written-again-every-try", "orchestrator/tracking.py",
           "                self.writer.add_scalar(tag, value, global_step=point.tick)\n"
           "        self.last = point.tick\n",
           "                self.writer.add_scalar(tag, value, global_step=point.tick)\n", SKIPPED, TRACKING),
    Mutant("tracking5-fusions-of-one-world", "orchestrator/tracking.py",
           "fusions = round(mean * curve.efficiency[i].n * curve.window / 1000)",
           "fusions = round(mean * curve.window / 1000)", SKIPPED, TRACKING),
    Mutant("jobs5-curve-picture-named-json-png", "orchestrator/jobs.py",
           'picture = path.with_suffix(".png")', 'picture = Path(f"{path}.png")', CONSTANT, TRACKING),
    Mutant("figures5-table2-figure-listed-not-written", "orchestrator/figures.py",
           '    path = folder / "table2.png"\n    fig.savefig(path, dpi=120, bbox_inches="tight")\n',
           '    path = folder / "table2.png"\n', SKIPPED, EXPERIMENT_RUN),
    # ------------------------------------------------------------ orchestrator/experiment_run.py (its scalars)
    Mutant("experiment-run5-tune-step-100-alpha", "orchestrator/experiment_run.py",
           '(round(1000 * r["alpha"]), r["mean"])', '(round(100 * r["alpha"]), r["mean"])', CONSTANT,
           EXPERIMENT_RUN),
    Mutant("experiment-run5-tensorboard-with-shard-taken", "orchestrator/experiment_run.py",
           "        if config.share is not None:\n"
           '            raise UsageError("--tensorboard with --shard: a share has no results yet; give '
           '--tensorboard to "\n                             "igrl experiment merge")\n', "", SKIPPED, EXPERIMENT_RUN),
    # ------------------------------------------------------------ orchestrator/progress.py, checks.py, configs.py
    Mutant("progress5-quiet-still-reports", "orchestrator/progress.py",
           "if not self.enabled or now - self.start < 2.0 or", "if now - self.start < 2.0 or", SKIPPED, CLI),
    Mutant("checks5-tall-grid-taken", "orchestrator/checks.py",
           "if width > MAX_GRID_SIDE or height > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:",
           "if width > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:", SKIPPED, CLI),
    Mutant("configs5-two-misses-detach", "orchestrator/configs.py", "    max_misses: int = 3\n",
           "    max_misses: int = 2\n", CONSTANT, API),
    Mutant("configs5-unknown-baseline-taken", "orchestrator/configs.py",
           "        if self.baseline is not None and self.baseline not in BASELINES:\n"
           "            raise ValueError(f\"baseline {self.baseline!r}: expected one of {', '.join(BASELINES)}\")\n",
           "", SKIPPED, API),
    # ------------------------------------------------------------ orchestrator/evaluation.py
    Mutant("evaluation5-series-from-world-1", "orchestrator/evaluation.py",
           "runtimes(population.seed, population.series, 0, population.rules)",
           "runtimes(population.seed, population.series, 1, population.rules)", OFF_BY_ONE, EXPERIMENTS),
    # ------------------------------------------------------------ orchestrator/commands: services, inspect, replay
    Mutant("cli5-watch-leaves-the-view-on", "orchestrator/commands/services.py",
           '            if args.grid:\n                _control(session, keys, "view", on=False)\n', "", SKIPPED,
           CLI),
    Mutant("cli5-step-seed-and-world-seed-swapped", "orchestrator/commands/inspect.py",
           '"seed": args.seed, "world_seed": seed,', '"seed": seed, "world_seed": args.seed,', SWAPPED, CLI),
    Mutant("cli5-perceive-colour-by-position", "orchestrator/commands/inspect.py",
           '"colour": COLOUR_NAMES[world.agent_colour[i]],', '"colour": COLOUR_NAMES[i % 2],', BY_POSITION, CLI),
    Mutant("replay5-nothing-to-compare-exits-1", "orchestrator/commands/replay.py",
           "are not there to compare\")\n        return 0\n", "are not there to compare\")\n        return 1\n",
           CONSTANT, REPLAY),
    # ------------------------------------------------------------ orchestrator/replay.py: agents that leave
    Mutant("replay5-silent-on-its-last-acted-tick", "orchestrator/replay.py",
           "(self.acted is None or self.acted < tick)", "(self.acted is None or self.acted <= tick)", OFF_BY_ONE,
           REPLAY),
    Mutant("replay5-let-go-a-tick-late", "orchestrator/replay.py", "if c.left_at <= tick]", "if c.left_at < tick]",
           OFF_BY_ONE, REPLAY),
    Mutant("replay5-leave-before-the-last-tick-of-the-try-lost", "orchestrator/replay.py",
           "(change.acted is None or change.acted < rewound - 1)", "(change.acted is None or change.acted < rewound)",
           OFF_BY_ONE, REPLAY),
    # ------------------------------------------------------------ orchestrator/zenoh_runtime.py, launch.py
    Mutant("zenoh-runtime5-labels-start-again-after-a-restart", "orchestrator/zenoh_runtime.py",
           "self.launched = labels_from", "self.launched = 0", CONSTANT, SUPERVISION),
    Mutant("zenoh-runtime5-removed-worker-still-watched", "orchestrator/zenoh_runtime.py",
           "child = self._workers.pop(agent, None)", "child = self._workers.get(agent)", SKIPPED, ZENOH_RUNTIME),
    Mutant("zenoh-runtime5-leave-journaled-without-its-last-acted-tick", "orchestrator/zenoh_runtime.py",
           '            if event.kind in ("left", "detached"):\n'
           '                more["acted"] = event.acted  # its last tick acted: where a replay takes it out\n', "",
           SKIPPED, REPLAY),
    Mutant("zenoh-runtime5-survivors-closed-on-stand-down", "orchestrator/zenoh_runtime.py",
           "        self.processes.children = [self.world]\n", "", SKIPPED, SUPERVISION),
    Mutant("launch5-failure-shows-the-start-of-the-log", "orchestrator/launch.py",
           'return "\\n".join(text[-lines:])', 'return "\\n".join(text[:lines])', BY_POSITION, ZENOH_RUNTIME),
    # ------------------------------------------------------------ agent_worker/worker.py, command.py: stand-by
    Mutant("worker5-order-of-another-run-taken", "agent_worker/worker.py",
           "                if new.run != config.run:\n"
           '                    raise ValueError(f"this worker plays run {config.run!r}, not {new.run!r}")\n', "",
           SKIPPED, SUPERVISION),
    Mutant("worker5-replica-past-the-last-taken", "agent_worker/worker.py",
           "if replica is not None and not 0 <= replica < tables.theta.shape[0]:",
           "if replica is not None and not 0 <= replica <= tables.theta.shape[0]:", OFF_BY_ONE, WORKER),
    Mutant("worker-command5-workers-never-stand-by", "agent_worker/command.py",
           '    if getattr(args, "stand_by", None):\n'
           "        config = dataclasses.replace(config, stand_by=args.stand_by)\n", "", SKIPPED, SUPERVISION),
    # ------------------------------------------------------------ agent_worker: heuristic, symmetry, registry, params
    Mutant("heuristic5-diagonal-cube-pushed-as-straight", "agent_worker/heuristic.py",
           "if mine_near and mine % 2 == 0 and other == mine:", "if mine_near and other == mine:", SKIPPED,
           HEURISTIC),
    Mutant("heuristic5-others-share-a-quarter", "agent_worker/heuristic.py",
           "np.log((1 - CHOSEN) / (N_ACTIONS - 1))", "np.log((1 - CHOSEN) / N_ACTIONS)", OFF_BY_ONE, HEURISTIC),
    Mutant("symmetry5-raw-1024-taken", "agent_worker/symmetry.py", "raw.max() >= N_RAW_OBSERVATIONS",
           "raw.max() > N_RAW_OBSERVATIONS", OFF_BY_ONE, STEP),
    Mutant("symmetry5-turned-back-the-wrong-way", "agent_worker/symmetry.py",
           "return (turned_action + turns) % N_ACTIONS", "return (turned_action - turns) % N_ACTIONS", SWAPPED,
           STEP),
    Mutant("registry5-bad-options-raise-type-error", "agent_worker/registry.py",
           "    try:\n        learner = make(n, seeds, agent_ids, params, **dict(spec.config))\n"
           "    except TypeError as error:\n"
           '        raise ValueError(f"learner {spec.name!r}: bad options {dict(spec.config)}: {error}") from None\n',
           "    learner = make(n, seeds, agent_ids, params, **dict(spec.config))\n", SKIPPED, REGISTRY),
    Mutant("params5-non-finite-file-loaded", "agent_worker/params.py",
           "if not np.issubdtype(theta.dtype, np.floating) or not np.isfinite(theta).all():",
           "if not np.issubdtype(theta.dtype, np.floating):", SKIPPED, PARAMS),
    # ------------------------------------------------------------ world_service: pettingzoo, picture, maps ...
    Mutant("pettingzoo5-every-reset-plays-world-0", "world_service/pettingzoo.py",
           "self.world_seed = world_seed(self.run_seed, self.episode)",
           "self.world_seed = world_seed(self.run_seed, 0)", CONSTANT, PERCEPTION),
    Mutant("picture5-tiles-not-interleaved", "world_service/picture.py", "tiles.transpose(0, 2, 1, 3, 4)",
           "tiles.transpose(0, 1, 2, 3, 4)", SWAPPED, PERCEPTION),
    Mutant("maps5-ragged-line-column-0-based", "world_service/maps.py", "{min(len(line), width) + 1}",
           "{min(len(line), width)}", OFF_BY_ONE, MAPS),
    Mutant("admission5-join-of-another-batch-welcomed", "world_service/admission.py",
           "        if request.batch not in (self.batch, m.ANY_BATCH):\n"
           "            worlds = f\"{self.batch} world{'s' if self.batch != 1 else ''}\"\n"
           '            return (f"this world plays {worlds} at once and an agent plays its part in all of them: '
           'join "\n'
           '                    f"with batch = {self.batch} (this join has {request.batch}; docs/protocol.md, '
           'section 5)")\n', "", SKIPPED, WORLD_SERVICE),
    Mutant("world-command5-cubes-filling-the-inner-cells-refused", "world_service/command.py",
           "if args.cubes > (args.width - 2) * (args.height - 2):",
           "if args.cubes >= (args.width - 2) * (args.height - 2):", OFF_BY_ONE, WORLD_SERVICE),
    # ------------------------------------------------------------ protocol: observations, tls, session, keys ...
    Mutant("observations5-near-bits-decoded-swapped", "protocol/observations.py", "(raw >> 1) & 1, raw & 1)",
           "raw & 1, (raw >> 1) & 1)", SWAPPED, PERCEPTION),
    Mutant("tls5-worker-with-the-worlds-certificate-taken", "protocol/tls.py",
           "    if not world and name == WORLD_NAME:\n"
           '        raise TlsError(f"--tls-cert {args.tls_cert}: CN={WORLD_NAME} is the world\'s certificate; another '
           'process "\n'
           '                       "holding it could send every agent ticks: give this one a certificate of its '
           'own")\n', "", SKIPPED, SESSION),
    Mutant("tls5-plain-endpoint-with-a-certificate-taken", "protocol/tls.py",
           "        if tls is not None and not secure:\n"
           '            raise TlsError(f"endpoint {endpoint}: with --tls-cert every endpoint is tls/HOST:PORT (give '
           '--listen "\n'
           '                           "and --connect so): another would take links from peers without a '
           'certificate")\n', "", SKIPPED, SESSION),
    Mutant("tls5-anyone-may-put-ticks", "protocol/tls.py",
           '{"rules": ["ticks-of-the-world"], "subjects": ["world"]}',
           '{"rules": ["ticks-of-the-world"], "subjects": ["anyone"]}', CONSTANT, SESSION),
    Mutant("session5-port-65535-refused", "protocol/session.py", "not 0 <= int(port) <= 65535",
           "not 0 <= int(port) < 65535", OFF_BY_ONE, SESSION),
    Mutant("keys5-64-character-run-id-refused", "protocol/keys.py", 'r"[A-Za-z0-9_-]{1,64}"',
           'r"[A-Za-z0-9_-]{1,63}"', OFF_BY_ONE, PROTOCOL),
    Mutant("arguments5-top-of-the-range-refused", "protocol/arguments.py",
           "if value < low or (high is not None and value > high):",
           "if value < low or (high is not None and value >= high):", OFF_BY_ONE, CLI),
    Mutant("inbox5-wake-ups-taken-as-messages", "protocol/inbox.py",
           "            if len(sample.payload):\n                return HOT, (str(sample.key_expr),",
           "            if True:\n                return HOT, (str(sample.key_expr),", SKIPPED, PROTOCOL),
    Mutant("buffers5-int-one-past-the-top-taken", "protocol/buffers.py",
           "<= value < 1 << (bits - 1):", "<= value <= 1 << (bits - 1):", OFF_BY_ONE, LEARNERS),
)

# ---------------------------------------------------------------------------------------- the sixth round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first five rounds, weighted toward the modules and functions they visited least: the
# rules' options and fits, the commands' shared map reading and evaluate, the kernels' backend,
# the learners' twin and buffers, the automatic curriculum's choices, the world's events, view and
# control limits, the stand-by and rejoin of a restart, the replay of agents that leave, the run's
# secret, key and auth files.  Each mutant runs the area constant of its module, as the rounds
# before: world_service/rules.py and the kernel's twin run ENGINE, orchestrator/commands/*.py and
# protocol/backend.py CLI, code that serves only a restart SUPERVISION.

SIXTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ world_service/service.py: events and view
    Mutant("service6-left-event-without-its-last-acted-tick", "world_service/service.py",
           'acted = agent.acted if kind in ("left", "detached") else None',
           'acted = agent.acted if kind == "detached" else None', SKIPPED, WORLD_SERVICE),
    Mutant("service6-view-names-the-tick-just-played", "world_service/service.py",
           "m.View(self.engine.tick, render_map", "m.View(tick, render_map", OFF_BY_ONE, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/admission.py, control.py, command.py
    Mutant("admission6-65-workers-expected-at-once", "world_service/admission.py",
           "if len(self.expected) >= MAX_EXPECTED:", "if len(self.expected) > MAX_EXPECTED:", OFF_BY_ONE,
           WORLD_SERVICE),
    Mutant("control6-try-longer-than-its-reply-can-carry", "world_service/control.py",
           "longest = min(LONGEST_TRY, m.MAX_TABLE_BYTES // 4 // world.batch)",
           "longest = min(LONGEST_TRY, m.MAX_TABLE_BYTES // 4)", SKIPPED, WORLD_SERVICE),
    Mutant("control6-try-map-that-does-not-fit-unchecked", "world_service/control.py",
           "    if start is not None:\n        try:\n"
           "            world.engine.check_map(start, agents_may_differ=True)  # as play_try will load it\n"
           "        except ValueError as error:\n"
           '            raise _refuse(f"control try map: {error}") from None\n', "", SKIPPED, WORLD_SERVICE),
    Mutant("world-command6-secret-file-ignored", "world_service/command.py",
           "    run_secret.use_file(args.secret_file)\n    tls.use_files(args, world=True)\n",
           "    tls.use_files(args, world=True)\n", SKIPPED, WORLD_SERVICE),
    # ------------------------------------------------------------ world_service/rules.py, _kernel_py.py (ENGINE)
    Mutant("rules6-a-grid-filled-with-agents-refused", "world_service/rules.py",
           "agents + cubes <= width * height", "agents + cubes < width * height", OFF_BY_ONE, ENGINE),
    Mutant("rules6-boolean-rule-value-taken", "world_service/rules.py",
           'if not isinstance(value, kind) or (f.type != "bool" and isinstance(value, bool)):',
           "if not isinstance(value, kind):", SKIPPED, ENGINE),
    Mutant("twin6-diagonal-cube-not-near", "world_service/_kernel_py.py",
           "(dx * dx + dy * dy <= 2)", "(dx * dx + dy * dy < 2)", OFF_BY_ONE,
           ("tests/world_service/test_kernel_twin.py",)),
    # ------------------------------------------------------------ world_service: maps, perception, pettingzoo, picture
    Mutant("maps6-two-row-map-taken", "world_service/maps.py",
           "    if width < 3 or height < 3:\n        raise MapError(", "    if width < 3:\n        raise MapError(",
           SKIPPED, MAPS),
    Mutant("perception6-absent-slot-decoded-as-parts", "world_service/perception.py",
           "return np.where(self.raw == ABSENT, ABSENT, parts(self.raw)[i])", "return parts(self.raw)[i]", SKIPPED,
           PERCEPTION),
    Mutant("pettingzoo6-options-disagreeing-with-the-map-taken", "world_service/pettingzoo.py",
           "        if asked is not None and asked != has:\n"
           '            raise ValueError(f"{name}={asked}, but the map has {name} {has}")\n', "        pass\n",
           SKIPPED, PERCEPTION),
    Mutant("picture6-eight-pixel-cells-refused", "world_service/picture.py",
           "if cell < MIN_CELL:", "if cell <= MIN_CELL:", OFF_BY_ONE, PERCEPTION),
    # ------------------------------------------------------------ agent_worker: heuristic, registry
    Mutant("heuristic6-north-west-cube-stepped-east", "agent_worker/heuristic.py",
           "6: S, 7: W}", "6: S, 7: E}", CONSTANT, HEURISTIC),
    Mutant("registry6-broken-entry-point-raises-its-own-error", "agent_worker/registry.py",
           "    try:\n        return found[0].load()\n"
           "    except Exception as error:  # a third party's import error, reported as a usage error\n"
           '        raise ValueError(f"learner {name!r} ({found[0].value}) cannot be loaded: {error}") from None\n',
           "    return found[0].load()\n", SKIPPED, REGISTRY),
    # ------------------------------------------------------------ qlearning.py, _tabular_py.py, protocol/buffers.py
    Mutant("qlearning6-pending-update-survives-set-params", "agent_worker/qlearning.py",
           "        super().set_params(params)\n        self._pending = None\n",
           "        super().set_params(params)\n", SKIPPED, LEARNERS),
    Mutant("twin6-frozen-table-scale-ignored", "agent_worker/_tabular_py.py",
           "pref = row * self._scale", "pref = row", CONSTANT, LEARNERS),
    Mutant("buffers6-read-only-buffer-taken-for-writing", "protocol/buffers.py",
           "    if writable and not array.flags.writeable:\n"
           '        raise ValueError("buffer source array is read-only")\n', "", SKIPPED, LEARNERS),
    # ------------------------------------------------------------ agent_worker/params.py, worker.py
    Mutant("params6-read-only-output-taken", "agent_worker/params.py",
           "    if target.exists() and not os.access(target, os.W_OK):\n"
           '        raise OutputPathError(f"{option} {path}: exists and is not writable; give another name, or make '
           'it "\n                              "writable")\n', "", SKIPPED, PARAMS),
    Mutant("worker6-checkpoint-a-tick-late", "agent_worker/worker.py",
           "self.ticks - self._checkpointed_at >= self.config.checkpoint_every",
           "self.ticks - self._checkpointed_at > self.config.checkpoint_every", OFF_BY_ONE, WORKER),
    # ------------------------------------------------------------ a restart: worker stand_by, rejoin_config, stand_down
    Mutant("worker6-rejoined-worker-stands-by-no-more", "agent_worker/worker.py",
           "listen=config.listen, stand_by=config.stand_by)", "listen=config.listen)", SKIPPED, SUPERVISION),
    Mutant("worker-command6-bad-rejoin-order-ends-the-worker", "agent_worker/command.py",
           'parser = _Refusing(prog="rejoin", add_help=False)',
           'parser = argparse.ArgumentParser(prog="rejoin", add_help=False)', SKIPPED, SUPERVISION),
    Mutant("zenoh-runtime6-idle-standing-by-workers-killed-on-stand-down", "orchestrator/zenoh_runtime.py",
           "spare = [c for c in (*self._workers.values(), *self._standing_by) if c.process.poll() is None]",
           "spare = [c for c in self._workers.values() if c.process.poll() is None]", SKIPPED, SUPERVISION),
    Mutant("zenoh-runtime6-standing-by-workers-never-told-to-rejoin", "orchestrator/zenoh_runtime.py",
           "        self._standing_by = list(standing_by)\n", "        self._standing_by = []\n", SKIPPED,
           SUPERVISION),
    # ------------------------------------------------------------ orchestrator/training.py, zenoh_runtime.py
    Mutant("training6-hand-agent-resumed-with-the-runs-learner", "orchestrator/training.py",
           'learner = LearnerSpec.from_dict(agent_info["learner"]) if "learner" in agent_info else config.learner',
           "learner = config.learner", SKIPPED, TRAINING),
    Mutant("zenoh-runtime6-new-worker-not-announced", "orchestrator/zenoh_runtime.py",
           '        self.control("expect", label=label)  # attached as soon as it is ready, not at the next try\n',
           "", SKIPPED, ZENOH_RUNTIME),
    # ------------------------------------------------------------ orchestrator/replay.py
    Mutant("replay6-leave-at-the-rewind-tick-always-kept", "orchestrator/replay.py",
           "if change.left_at is None or change.left_at < rewound:",
           "if change.left_at is None or change.left_at <= rewound:", OFF_BY_ONE, REPLAY),
    Mutant("replay6-leave-in-a-try-taken-out-at-the-next-try", "orchestrator/replay.py",
           "        self._let_go()\n        tick = self._core().tick\n        everyone",
           "        tick = self._core().tick\n        everyone", SKIPPED, REPLAY),
    # ------------------------------------------------------------ orchestrator/curriculum.py, auto_curriculum.py
    Mutant("curriculum6-continues-found-from-the-working-directory", "orchestrator/curriculum.py",
           "nearby = path.parent / name", "nearby = Path(name)", CONSTANT, CURRICULUM),
    Mutant("curriculum6-no-agents-taken", "orchestrator/curriculum.py",
           '_count(entry, "agents", where, 1)', '_count(entry, "agents", where, 0)', OFF_BY_ONE, CURRICULUM),
    Mutant("auto6-ends-of-intermediate-success-left-out", "orchestrator/auto_curriculum.py",
           "if s.low <= v <= s.high]", "if s.low < v < s.high]", OFF_BY_ONE, AUTO_CURRICULUM),
    Mutant("auto6-column-start-on-a-three-row-grid", "orchestrator/auto_curriculum.py",
           "across = u[0] < 0.5 or h < 4", "across = u[0] < 0.5 or h < 3", OFF_BY_ONE, AUTO_CURRICULUM),
    # ------------------------------------------------------------ orchestrator/stats.py, experiments.py
    Mutant("stats6-odd-df-series-from-one", "orchestrator/stats.py",
           "term = total = math.cos(theta)", "term = total = 1.0", CONSTANT, STATS),
    Mutant("experiments6-raw-curve-cut-short", "orchestrator/experiments.py",
           "try_ticks = math.gcd(total, scale.try_ticks)", "try_ticks = math.gcd(scale.then_ticks, scale.try_ticks)",
           CONSTANT, EXPERIMENTS),
    Mutant("experiments6-one-seed-n-counts-the-seeds", "orchestrator/experiments.py",
           '"ci95": ci, "n": interval.n,', '"ci95": ci, "n": len(values),', CONSTANT, EXPERIMENTS),
    # ------------------------------------------------------------ orchestrator/experiment_run.py, sweep.py, tracking.py
    Mutant("experiment-run6-merge-over-finished-results", "orchestrator/experiment_run.py",
           '    if (Path(out) / "results.json").exists():\n'
           '        raise UsageError(f"--out {out}: holds the results of an earlier run; choose another --out")\n',
           "", SKIPPED, EXPERIMENT_RUN),
    Mutant("sweep6-merge-of-another-experiments-folder", "orchestrator/sweep.py",
           "        if settings_json(f.settings) != settings_json(joined.settings):\n"
           '            raise UsageError(f"merge: {f.path} holds another experiment or other settings than '
           '{files[0].path}")\n', "", SKIPPED, SWEEP),
    Mutant("tracking6-agents-and-rate-swapped", "orchestrator/tracking.py",
           "self.add(Point(curve.ticks[i], mean, fusions, agents, rate))",
           "self.add(Point(curve.ticks[i], mean, fusions, rate, agents))", SWAPPED, TRACKING),
    # ------------------------------------------------------------ the command line: commands/*.py, job_setup ...
    Mutant("cli6-interrupted-run-exits-0", "orchestrator/commands/train.py",
           'f"continue with the same command and --resume {training.params}")\n        return EXIT_INTERRUPTED',
           'f"continue with the same command and --resume {training.params}")\n        return 0', CONSTANT, CLI),
    Mutant("cli6-watch-once-never-ends", "orchestrator/commands/services.py",
           "                    if args.once:\n                        break\n", "", SKIPPED, CLI),
    Mutant("cli6-evaluate-random-and-heuristic-together-taken", "orchestrator/commands/evaluate.py",
           "args.heuristic != 1:", "args.heuristic < 1:", SKIPPED, CLI),
    Mutant("cli6-long-thin-map-parsed-and-played", "orchestrator/commands/common.py",
           "if width > MAX_GRID_SIDE or height > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:",
           "if width > MAX_GRID_SIDE and height > MAX_GRID_SIDE or width * height > MAX_GRID_CELLS:", SKIPPED, CLI),
    Mutant("job-setup6-window-of-the-whole-run-refused", "orchestrator/job_setup.py",
           "elif window > curriculum.total_ticks:", "elif window >= curriculum.total_ticks:", OFF_BY_ONE, CLI),
    Mutant("checks6-memory-limit-read-in-mebibytes", "orchestrator/checks.py",
           "if need > limit_gb * 2**30:", "if need > limit_gb * 2**20:", CONSTANT, CLI),
    Mutant("progress6-resumed-work-counted-in-the-rate", "orchestrator/progress.py",
           "rate = (done - self.done_before) / (now - self.start)", "rate = done / (now - self.start)", SKIPPED,
           CLI),
    Mutant("backend6-false-forces-the-twins", "protocol/backend.py",
           '("", "0", "false", "no")', '("", "0", "no")', CONSTANT, CLI),
    # ------------------------------------------------------------ orchestrator/configs.py, jobs.py (API)
    Mutant("configs6-evaluation-seed-0-by-default", "orchestrator/configs.py",
           "DEFAULT_EVALUATION_SEED = 1000", "DEFAULT_EVALUATION_SEED = 0", CONSTANT, API),
    Mutant("jobs6-run-folder-without-the-params-suffix", "orchestrator/jobs.py",
           'else Path(f"{job.out}.run")', 'else Path(job.out).with_suffix(".run")', CONSTANT, API),
    # ------------------------------------------------------------ protocol: secret, tls, session
    Mutant("secret6-run-secret-file-written-readable-by-all", "protocol/secret.py",
           '    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")  # mode 0600\n'
           '    with os.fdopen(fd, "w", encoding="ascii") as out:\n',
           '    temporary = path.with_name(f".{path.name}.new")\n'
           '    with open(temporary, "w", encoding="ascii") as out:\n', SKIPPED, SESSION),
    Mutant("tls6-group-readable-key-taken", "protocol/tls.py",
           "found.key.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO)", "found.key.stat().st_mode & stat.S_IRWXO",
           SKIPPED, SESSION),
    Mutant("session6-auth-dictionary-left-behind", "protocol/session.py",
           "    finally:\n        if dictionary is not None:\n            dictionary.unlink()\n", "", SKIPPED, SESSION),
    # ------------------------------------------------------------ protocol: messages, inbox
    Mutant("messages6-rejoin-of-64-arguments-refused", "protocol/messages.py",
           "len(args) > 64", "len(args) >= 64", OFF_BY_ONE, PROTOCOL),
    Mutant("messages6-tables-held-to-the-message-limit", "protocol/messages.py",
           "limit = max((t.MAX_BYTES for t in accepted), default=MAX_MESSAGE_BYTES)",
           "limit = min((t.MAX_BYTES for t in accepted), default=MAX_MESSAGE_BYTES)", SWAPPED, PROTOCOL),
    Mutant("inbox6-deadlines-unseen-while-blocked", "protocol/inbox.py",
           "time.monotonic() - since >= self.period", "since - time.monotonic() >= self.period", SWAPPED, PROTOCOL),
)

# ---------------------------------------------------------------------------------------- the seventh round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first six rounds, weighed toward the modules and functions they visited least: the
# kernels' numpy twins (fusion, push, respawn, perception; the learner's epochs and tries), the
# engine's resize and map check, the in-process runtime and the runtime factory, figures,
# evaluation, the experiments' budgets, sweeps' resume and settings, api, jobs, journal, launch,
# supervision, `igrl train`'s options and signals, the parser, and in protocol/ keys, observations,
# draws, arguments, messages' strings and MAC numbers, session, TLS, secret and provenance.  Each
# mutant runs the area constant of its module, as the rounds before: a kernel's twin its twin's
# test file (as rounds 1 and 6), protocol/provenance.py CLI (igrl --version),
# orchestrator/inprocess.py and runtime.py TRAINING, jobs.py API, code that serves only a restart
# SUPERVISION.

SEVENTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ world_service/_kernel_py.py (the kernel's twin)
    Mutant("twin7-cubes-of-one-colour-fuse", "world_service/_kernel_py.py",
           "        ok &= self._cube_colour[c1] != self._cube_colour[c2]\n", "", SKIPPED,
           (WS + "test_kernel_twin.py",)),
    Mutant("twin7-cube-back-a-tick-late", "world_service/_kernel_py.py",
           "(self._left_tick + self._delay <= tick)", "(self._left_tick + self._delay < tick)", OFF_BY_ONE,
           (WS + "test_kernel_twin.py",)),
    Mutant("twin7-cube-pushed-onto-the-border", "world_service/_kernel_py.py",
           "~inner[np.minimum(end[w] + s[w], inner.size - 1)]", "~inner[np.minimum(end[w], inner.size - 1)]",
           OFF_BY_ONE, (WS + "test_kernel_twin.py",)),
    Mutant("twin7-nearest-agent-of-any-colour", "world_service/_kernel_py.py",
           "placed[:, None, :] & (colour[None, :] != colour[:, None])[None]", "placed[:, None, :]", SKIPPED,
           (WS + "test_kernel_twin.py",)),
    # ------------------------------------------------------------ agent_worker/_tabular_py.py (the learner's twin)
    Mutant("twin7-trace-sum-kept-across-tries", "agent_worker/_tabular_py.py",
           "            self._e[:] = 0.0\n", "", SKIPPED, (AW + "test_tabular_twin.py",)),
    Mutant("twin7-renewed-epoch-keeps-its-old-weight", "agent_worker/_tabular_py.py",
           "        self._w[agents] = 1.0\n", "", SKIPPED, (AW + "test_tabular_twin.py",)),
    # ------------------------------------------------------------ world_service: engine, lockstep, maps, pettingzoo
    Mutant("engine7-resized-world-forgets-its-rules", "world_service/engine.py",
           "world = CubeWorld(width, height, self.seeds, self.agent_colour, cube_colours, self.rules)",
           "world = CubeWorld(width, height, self.seeds, self.agent_colour, cube_colours)", SKIPPED, ENGINE),
    Mutant("engine7-map-of-another-height-taken", "world_service/engine.py",
           "if (world_map.width, world_map.height) != (self.width, self.height):",
           "if world_map.width != self.width:", SKIPPED, ENGINE),
    Mutant("lockstep7-late-agent-steps-north", "world_service/lockstep.py",
           "return np.full(self.world.shape, NO_ACTION, dtype=np.int64)",
           "return np.zeros(self.world.shape, dtype=np.int64)", CONSTANT, LOCKSTEP),
    Mutant("maps7-blank-lines-counted-as-rows", "world_service/maps.py",
           "    for y, (number, line) in enumerate(rows):\n",
           "    for number, line in rows:\n        y = number - 1\n", BY_POSITION, MAPS),
    Mutant("pettingzoo7-yellow-cube-coded-as-a-blue-agent", "world_service/pettingzoo.py",
           "STATE_EMPTY, STATE_AGENT, STATE_CUBE = 0, 1, 3", "STATE_EMPTY, STATE_AGENT, STATE_CUBE = 0, 1, 2",
           CONSTANT, PERCEPTION),
    Mutant("pettingzoo7-max-ticks-0-taken", "world_service/pettingzoo.py",
           "if max_ticks < 1:", "if max_ticks < 0:", OFF_BY_ONE, PERCEPTION),
    # ------------------------------------------------------------ protocol: observations, keys, draws, arguments
    Mutant("observations7-cy-and-cb-encoded-swapped", "protocol/observations.py",
           "return (((oa * 8 + cy) * 8 + cb) * 2 + ny) * 2 + nb", "return (((oa * 8 + cb) * 8 + cy) * 2 + ny) * 2 + nb",
           SWAPPED, PERCEPTION),
    Mutant("keys7-orchestrator-token-on-the-worlds-key", "protocol/keys.py",
           'return f"{self.root}/orchestrator/alive"', 'return f"{self.root}/world/alive"', CONSTANT, PROTOCOL),
    Mutant("draws7-move-and-fusion-streams-swapped", "protocol/draws.py",
           "    MOVE_ORDER = 2  # counters: tick, agent id\n    FUSION_ORDER = 3  #",
           "    MOVE_ORDER = 3  # counters: tick, agent id\n    FUSION_ORDER = 2  #", SWAPPED, SEEDS),
    Mutant("arguments7-open-top-taken", "protocol/arguments.py",
           " or (high_open and value == high):", ":", SKIPPED, CLI),
    # ------------------------------------------------------------ protocol: messages
    Mutant("messages7-string-of-the-longest-length-refused", "protocol/messages.py",
           "if type(value) is not str or len(value) > longest:", "if type(value) is not str or len(value) >= longest:",
           OFF_BY_ONE, PROTOCOL),
    Mutant("messages7-mac-number-little-endian", "protocol/messages.py",
           'number.to_bytes(8, "big")', 'number.to_bytes(8, "little")', SWAPPED, PROTOCOL),
    # ------------------------------------------------------------ protocol: session, tls, secret, provenance
    Mutant("session7-endpoint-without-a-host-taken", "protocol/session.py",
           "not host or not port.isdigit()", "not port.isdigit()", SKIPPED, SESSION),
    Mutant("tls7-world-with-another-certificate-taken", "protocol/tls.py",
           "    if world and name != WORLD_NAME:\n"
           '        raise TlsError(f"--tls-cert {args.tls_cert}: the world\'s certificate names CN={WORLD_NAME}, this '
           'one "\n'
           '                       f"CN={name}; agents take ticks only from CN={WORLD_NAME} (docs/runtime.md)")\n',
           "", SKIPPED, SESSION),
    Mutant("tls7-common-name-read-from-the-issuer", "protocol/tls.py",
           "tbs[5 if tbs[0][0] == 0xA0 else 4]", "tbs[3 if tbs[0][0] == 0xA0 else 2]", BY_POSITION, SESSION),
    Mutant("secret7-bad-igrl-secret-taken", "protocol/secret.py",
           "return check(value, VARIABLE) if value else None", "return value or None", SKIPPED, SESSION),
    Mutant("provenance7-dirty-checkout-said-clean", "protocol/provenance.py",
           'return head + ("-dirty" if dirty else "")', "return head", SKIPPED, CLI),
    # ------------------------------------------------------------ agent_worker: worker, learners, symmetry, step ...
    Mutant("worker7-params-agent-past-the-last-taken", "agent_worker/worker.py",
           "if not 0 <= agent < tables.theta.shape[1]:", "if not 0 <= agent <= tables.theta.shape[1]:", OFF_BY_ONE,
           WORKER),
    Mutant("worker7-standing-by-gives-up-with-its-orchestrator-there", "agent_worker/worker.py",
           'if not orchestrator["present"] and time.monotonic() - orchestrator["since"] > ORPHANED_AFTER:',
           'if time.monotonic() - orchestrator["since"] > ORPHANED_AFTER:', SKIPPED, SUPERVISION),
    Mutant("learner7-config-alpha-and-beta-swapped", "agent_worker/learners.py",
           'return {"alpha": self.alpha, "beta": self.beta}', 'return {"alpha": self.beta, "beta": self.alpha}',
           SWAPPED, LEARNERS),
    Mutant("learner7-tables-read-without-the-epochs-learning", "agent_worker/learners.py",
           "        if self.beta > 0.0:\n            rows = np.flatnonzero(self._written)\n"
           "            table[rows] += self._learned(rows)\n", "", SKIPPED, LEARNERS),
    Mutant("symmetry7-negative-raw-taken", "agent_worker/symmetry.py", "raw.min() < 0 or ", "", SKIPPED, STEP),
    Mutant("step7-reduction-tables-swapped", "agent_worker/step.py",
           "self._act_raw(raw, tick, REDUCED_OF_RAW, TURNS_OF_RAW)",
           "self._act_raw(raw, tick, TURNS_OF_RAW, REDUCED_OF_RAW)", SWAPPED, STEP),
    Mutant("params7-agent-colour-2-taken", "agent_worker/params.py",
           "        if self.colours.size and not np.isin(self.colours, (0, 1)).all():\n"
           '            raise ValueError(f"agent colours are 0 (yellow) or 1 (blue), got '
           '{sorted(set(self.colours.tolist()))}")\n', "", SKIPPED, PARAMS),
    # ------------------------------------------------------------ orchestrator/inprocess.py, runtime.py (TRAINING)
    Mutant("inprocess7-params-read-before-the-last-reward", "orchestrator/inprocess.py",
           "        step = self.steps[agent]\n        step.finish(self._core().owed(agent))\n"
           "        return step.learner.get_params()\n",
           "        return self.steps[agent].learner.get_params()\n", SKIPPED, TRAINING),
    Mutant("inprocess7-draws-keyed-by-position-not-id", "orchestrator/inprocess.py",
           "make_learner(learner, self.batch, self.seeds, agent, params)",
           "make_learner(learner, self.batch, self.seeds, len(self.steps), params)", BY_POSITION, TRAINING),
    Mutant("runtime7-in-process-worlds-from-world-0", "orchestrator/runtime.py",
           "InProcessRuntime(world_seeds(seed, batch, first_world), rules)",
           "InProcessRuntime(world_seeds(seed, batch), rules)", SKIPPED, TRAINING),
    # ------------------------------------------------------------ orchestrator: zenoh_runtime, launch, supervision
    Mutant("zenoh-runtime7-learner-options-not-passed-to-workers", "orchestrator/zenoh_runtime.py",
           '                "--learner-config", json.dumps(dict(learner.config)),\n', "", SKIPPED, ZENOH_RUNTIME),
    Mutant("launch7-lingering-child-never-killed", "orchestrator/launch.py",
           "        for child in self.wait(running, grace):\n            kill(child)\n",
           "        self.wait(running, grace)\n", SKIPPED, ZENOH_RUNTIME),
    Mutant("supervision7-restart-ignores-the-runtime-that-died", "orchestrator/supervision.py",
           "runtime = start(previous)  # it ends `previous`", "runtime = start(None)  # it ends `previous`", SKIPPED,
           SUPERVISION),
    # ------------------------------------------------------------ orchestrator/evaluation.py, experiments.py
    Mutant("evaluation7-population-without-cubes-refused", "orchestrator/evaluation.py",
           "self.cubes < 0 or self.series < 1", "self.cubes < 1 or self.series < 1", OFF_BY_ONE, EXPERIMENTS),
    Mutant("evaluation7-width-and-height-swapped", "orchestrator/evaluation.py",
           "runtime.configure(population.width, population.height, alternating_colours(population.cubes))",
           "runtime.configure(population.height, population.width, alternating_colours(population.cubes))", SWAPPED,
           EXPERIMENTS),
    Mutant("experiments7-grown-from-budget-counts-the-8x8-learning", "orchestrator/experiments.py",
           '"grown_from_ticks": paper_curriculum(replace(s, then_ticks=0)).total_ticks,',
           '"grown_from_ticks": paper_curriculum(s).total_ticks,', CONSTANT, EXPERIMENTS),
    Mutant("experiments7-fig4-cloned-from-the-curriculum-alone", "orchestrator/experiments.py",
           'start = learned(seed) if label == "cloned" else None',
           'start = learned(seed, curriculum_only=True) if label == "cloned" else None', CONSTANT, EXPERIMENTS),
    # ------------------------------------------------------------ orchestrator/sweep.py, figures.py
    Mutant("sweep7-resumed-run-plays-its-finished-units-again", "orchestrator/sweep.py",
           "    todo = [u for u in mine if u.key not in found.pieces]\n", "    todo = list(mine)\n", SKIPPED, SWEEP),
    Mutant("sweep7-settings-read-with-alphas-and-betas-swapped", "orchestrator/sweep.py",
           'tuple(data["alphas"]),\n                        tuple(data["betas"])',
           'tuple(data["betas"]),\n                        tuple(data["alphas"])', SWAPPED, SWEEP),
    Mutant("figures7-every-curve-figure-one-name", "orchestrator/figures.py",
           "    path = folder / f\"{result['experiment']}.png\"", '    path = folder / "curves.png"', CONSTANT,
           EXPERIMENT_RUN),
    Mutant("figures7-table2-figure-without-the-auto-grid", "orchestrator/figures.py",
           '("auto", "learned-in-group", "fixed-2a2c", "heuristic", "random")',
           '("learned-in-group", "fixed-2a2c", "heuristic", "random")', SKIPPED, EXPERIMENT_RUN),
    # ------------------------------------------------------------ orchestrator/api.py, jobs.py (API)
    Mutant("api7-evaluate-series-and-seed-swapped", "orchestrator/api.py",
           "config.agents, config.cubes, config.series, config.seed, config.rules)",
           "config.agents, config.cubes, config.seed, config.series, config.rules)", SWAPPED, API),
    Mutant("api7-save-params-output-unchecked", "orchestrator/api.py",
           '    try:\n        check_output(str(path), "save_params")\n    except OutputPathError as error:\n'
           "        raise UsageError(str(error)) from None\n", "", SKIPPED, API),
    Mutant("jobs7-busy-default-port-taken-anyway", "orchestrator/jobs.py",
           "where = zenoh.listen or (DEFAULT_ENDPOINT if _port_free(DEFAULT_ENDPOINT) else free_loopback_endpoint())",
           "where = zenoh.listen or DEFAULT_ENDPOINT", SKIPPED, API),
    Mutant("jobs7-igrl-secret-ignored-by-a-run", "orchestrator/jobs.py",
           "secret = run_secret.from_environment() or run_secret.new_secret()", "secret = run_secret.new_secret()",
           SKIPPED, API),
    # ------------------------------------------------------------ the command line: commands/train.py, cli.py
    Mutant("cli7-replica-with-batch-taken", "orchestrator/commands/train.py",
           "        if batch is not None or world is not None:\n"
           '            raise UsageError("give at most one of --batch and --replica, and not --world with it '
           '(--replica B plays "\n'
           '                             "world B of the run alone, as --world B --batch 1)")\n', "", SKIPPED, CLI),
    Mutant("cli7-hint-despite-quiet", "orchestrator/commands/train.py",
           "final.mean < NEAR_ZERO and not args.quiet:", "final.mean < NEAR_ZERO:", SKIPPED, CLI),
    Mutant("cli7-second-signal-does-not-stop-at-once", "orchestrator/commands/train.py",
           "        if stop.is_set():\n            raise KeyboardInterrupt\n        stop.set()\n",
           "        stop.set()\n", SKIPPED, CLI),
    Mutant("cli7-unknown-argument-blamed-on-igrl", "orchestrator/cli.py",
           "(subparsers.get(command) or self).error(", "self.error(", SKIPPED, CLI),
)

# ---------------------------------------------------------------------------------------- the eighth round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first seven rounds, weighed toward the local link, the newest code: its framing and the
# socket's directory (protocol/local_link.py), LinkInbox, the world's `_link`, the link's part in
# attaching, dropping and the welcome, status's `linked`, the worker's opening of the link, its
# grace when the link closes and its last line, and `--no-local-link` through igrl world, igrl run,
# the api and the runtime; and elsewhere toward what the rounds before visited least: the shared
# command-line helpers and exit statuses, igrl evaluate and igrl perceive, progress, the in-process
# runtime's try, tick, clock and skipped ids, a child's log, the rules' vocabulary, observations,
# pictures, Q-learning's bootstrap and bounds, the registry, the heuristic's walk, the step's and
# the reduction's tables, world seeds, configs, argument types, replay's --out and the supervisor's
# checkpoints.  Each mutant runs the area constant of its module, as the rounds before:
# protocol/local_link.py and inbox.py PROTOCOL, world_service/service.py, control.py and command.py
# WORLD_SERVICE, agent_worker/worker.py WORKER, orchestrator/jobs.py and configs.py API.

EIGHTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ protocol/local_link.py, inbox.py (the local link)
    Mutant("link8-frame-length-big-endian", "protocol/local_link.py",
           'HEADER = struct.Struct("<I")', 'HEADER = struct.Struct(">I")', CONSTANT, PROTOCOL),
    Mutant("link8-frame-of-the-largest-size-refused", "protocol/local_link.py",
           "            if size > MAX_MESSAGE_BYTES:\n                self.junk",
           "            if size >= MAX_MESSAGE_BYTES:\n                self.junk", OFF_BY_ONE, PROTOCOL),
    Mutant("link8-socket-directory-open-to-every-user", "protocol/local_link.py",
           'directory = tempfile.mkdtemp(prefix="igrl-link-")  # mode 0700',
           'directory = tempfile.mkdtemp(prefix="igrl-link-"); os.chmod(directory, 0o755)', CONSTANT, PROTOCOL),
    Mutant("inbox8-oversized-frame-not-counted", "protocol/inbox.py",
           "            self._queue.put((REJECTED, (link.key, link.junk)))\n", "", SKIPPED, PROTOCOL),
    Mutant("inbox8-every-frame-of-an-unbound-link-handed-over", "protocol/inbox.py",
           "            elif not link.greeted:", "            elif True:", SKIPPED, PROTOCOL),
    # ------------------------------------------------------------ world_service/service.py, control.py, command.py
    Mutant("service8-link-with-a-wrong-token-counted-as-agent", "world_service/service.py",
           'raise m.ProtocolError("token", f"wrong token for agent {request.agent}")',
           'raise m.ProtocolError("agent", f"wrong token for agent {request.agent}")', OTHER_KIND, WORLD_SERVICE),
    Mutant("service8-link-token-unchecked", "world_service/service.py",
           "if not secrets.compare_digest(request.token, agent.token):", "if not request.token:", SKIPPED,
           WORLD_SERVICE),
    Mutant("service8-refused-link-left-open", "world_service/service.py",
           "            link.undeclare()\n            return\n", "            return\n", SKIPPED, WORLD_SERVICE),
    Mutant("service8-detached-agents-link-closed-before-its-stop", "world_service/service.py",
           "if agent.link is not None and not agent.attached:", "if agent.link is not None and agent.attached:",
           SWAPPED, WORLD_SERVICE),
    Mutant("service8-no-local-link-ignored", "world_service/service.py",
           "local_link.listen() if config.local_link and local_link.AVAILABLE",
           "local_link.listen() if local_link.AVAILABLE", SKIPPED, WORLD_SERVICE),
    Mutant("service8-linked-agents-ticks-published-on-zenoh", "world_service/service.py",
           "agent.publisher = agent.link or \\", "agent.publisher = \\", SKIPPED, WORLD_SERVICE),
    Mutant("service8-welcome-names-no-link", "world_service/service.py",
           "agent.tick_key, self.link_path))", "agent.tick_key))", SKIPPED, WORLD_SERVICE),
    Mutant("control8-status-says-every-attached-agent-linked", "world_service/control.py",
           '"linked": a.link is not None}', '"linked": a.publisher is not None}', CONSTANT, WORLD_SERVICE),
    Mutant("world-command8-local-link-only-with-no-local-link", "world_service/command.py",
           "local_link=not args.no_local_link)", "local_link=args.no_local_link)", SWAPPED, WORLD_SERVICE),
    # ------------------------------------------------------------ agent_worker/worker.py (the link's side of a worker)
    Mutant("worker8-closed-link-without-grace-hides-the-worlds-loss", "agent_worker/worker.py",
           "LINK_CLOSED_GRACE = 2.0", "LINK_CLOSED_GRACE = 0.0", CONSTANT, WORKER),
    Mutant("worker8-refused-link-played-over", "agent_worker/worker.py",
           "if not isinstance(reply, m.Done):", "if reply is None:", SKIPPED, WORKER),
    Mutant("worker8-last-line-names-the-other-transport", "agent_worker/worker.py",
           "'over the local link' if worker.linked else 'over zenoh'",
           "'over zenoh' if worker.linked else 'over the local link'", SWAPPED, WORKER),
    # ------------------------------------------------------------ --no-local-link: commands/train.py, zenoh_runtime.py,
    Mutant("cli8-run-no-local-link-ignored", "orchestrator/commands/train.py",
           "args.max_restarts, not args.no_local_link)", "args.max_restarts)", SKIPPED, CLI),
    Mutant("zenoh-runtime8-world-offers-the-link-regardless", "orchestrator/zenoh_runtime.py",
           '        if not local_link:\n            world_args.append("--no-local-link")\n', "", SKIPPED,
           ZENOH_RUNTIME),
    Mutant("jobs8-local-link-setting-not-passed-on", "orchestrator/jobs.py",
           "local_link=zenoh.local_link, secret=secret,", "secret=secret,", SKIPPED, API),
    # ------------------------------------------------------------ the command line: commands/common.py, evaluate.py, in
    Mutant("cli8-size-sets-the-width-alone", "orchestrator/commands/common.py",
           "args.width = args.height = args.size", "args.width = args.size", SKIPPED, CLI),
    Mutant("cli8-usage-error-exits-1", "orchestrator/commands/common.py",
           "EXIT_USAGE = 2", "EXIT_USAGE = 1", CONSTANT, CLI),
    Mutant("cli8-evaluate-random-and-heuristic-swapped", "orchestrator/commands/evaluate.py",
           'baseline = "random" if args.random else "heuristic" if args.heuristic else None',
           'baseline = "heuristic" if args.random else "random" if args.heuristic else None', SWAPPED, CLI),
    Mutant("cli8-evaluate-json-series-and-ticks-swapped", "orchestrator/commands/evaluate.py",
           '"series": args.series, "ticks": args.ticks,', '"series": args.ticks, "ticks": args.series,', SWAPPED,
           CLI),
    Mutant("cli8-perceive-reduced-and-turns-swapped", "orchestrator/commands/inspect.py",
           "reduced, turns = reduce(p.raw[0])", "turns, reduced = reduce(p.raw[0])", SWAPPED, CLI),
    Mutant("cli8-interrupt-exits-1", "orchestrator/cli.py",
           "        return EXIT_INTERRUPTED\n    return status or 0",
           "        return EXIT_RUNTIME\n    return status or 0", CONSTANT, CLI),
    Mutant("progress8-time-left-counts-the-work-done", "orchestrator/progress.py",
           "(self.total - done) / rate", "self.total / rate", SKIPPED, CLI),
    Mutant("arguments8-lowest-integer-refused", "protocol/arguments.py",
           "if value < low or (high", "if value <= low or (high", OFF_BY_ONE, CLI),
    Mutant("arguments8-json-array-taken-as-an-object", "protocol/arguments.py",
           "if not isinstance(value, dict):", "if value is None:", SKIPPED, CLI),
    Mutant("replay8-out-unchecked-before-the-replay", "orchestrator/commands/replay.py",
           '    check_output(str(out), "--out")\n', "", SKIPPED, REPLAY),
    # ------------------------------------------------------------ orchestrator/inprocess.py (TRAINING), launch.py, supe
    Mutant("inprocess8-skipped-id-keeps-its-cell", "orchestrator/inprocess.py",
           "        agent = core.add_agent(colour)  # the slot is used and freed, as the world service does it\n"
           "        core.remove_agent(agent)\n",
           "        agent = core.add_agent(colour)  # the slot is used and freed, as the world service does it\n",
           SKIPPED, TRAINING),
    Mutant("inprocess8-first-configure-ignores-the-tick", "orchestrator/inprocess.py",
           "            if tick is not None:\n                self.core.world.tick = tick\n", "", SKIPPED, TRAINING),
    Mutant("inprocess8-agents-stepped-by-position", "orchestrator/inprocess.py",
           "        for agent, step in self.steps.items():\n            actions[:, agent]",
           "        for agent, step in enumerate(self.steps.values()):\n            actions[:, agent]", BY_POSITION,
           TRAINING),
    Mutant("inprocess8-more-ticks-of-a-try-placed-anew", "orchestrator/inprocess.py",
           "        if place:\n            self.begin_try(start)\n", "        self.begin_try(start)\n", SKIPPED,
           TRAINING),
    Mutant("launch8-restarted-child-overwrites-its-log", "orchestrator/launch.py",
           'with open(log, "ab") as out:', 'with open(log, "wb") as out:', CONSTANT, ZENOH_RUNTIME),
    Mutant("supervision8-checkpoints-not-passed-on", "orchestrator/supervision.py",
           "        if chained is not None:\n            chained(tables)\n", "", SKIPPED, SUPERVISION),
    # ------------------------------------------------------------ orchestrator/configs.py (API)
    Mutant("configs8-params-and-baseline-together-taken", "orchestrator/configs.py",
           "if (self.params is None) == (self.baseline is None):", "if self.params is None and self.baseline is None:",
           SKIPPED, API),
    Mutant("configs8-default-batch-16", "orchestrator/configs.py",
           "DEFAULT_BATCH = 32", "DEFAULT_BATCH = 16", CONSTANT, API),
    # ------------------------------------------------------------ world_service: rules, picture; protocol: observations
    Mutant("rules8-inner-cells-filled-with-cubes-refused", "world_service/rules.py",
           "cubes <= (width - 2) * (height - 2)", "cubes < (width - 2) * (height - 2)", OFF_BY_ONE, ENGINE),
    Mutant("rules8-alternating-roster-starts-blue", "world_service/rules.py",
           "return tuple(i % 2 for i in range(n))", "return tuple((i + 1) % 2 for i in range(n))", OFF_BY_ONE,
           ENGINE),
    Mutant("picture8-agents-drawn-transposed", "world_service/picture.py",
           "codes[p.y, p.x] = AGENT + p.colour", "codes[p.x, p.y] = AGENT + p.colour", SWAPPED, PERCEPTION),
    Mutant("observations8-yellow-cube-sector-masked-to-two-bits", "protocol/observations.py",
           "(raw >> 5) & 7", "(raw >> 5) & 3", CONSTANT, PERCEPTION),
    Mutant("seeds8-world-seed-of-world-0-for-every-world", "protocol/seeds.py",
           "return int(world_seeds(run_seed, 1, world)[0])", "return int(world_seeds(run_seed, world + 1)[0])",
           BY_POSITION, SEEDS),
    # ------------------------------------------------------------ agent_worker: qlearning, registry, heuristic, step, s
    Mutant("qlearning8-gamma-1-taken", "agent_worker/qlearning.py",
           "if not 0.0 <= gamma < 1.0:", "if not 0.0 <= gamma <= 1.0:", OFF_BY_ONE, LEARNERS),
    Mutant("qlearning8-bootstrap-from-the-first-worlds-table", "agent_worker/qlearning.py",
           "np.take(self._table, self._row0 + observations, axis=0)", "np.take(self._table, observations, axis=0)",
           BY_POSITION, LEARNERS),
    Mutant("registry8-olpomdp-beta-ignored", "agent_worker/registry.py",
           "return Olpomdp(_zeros(n, params), seeds, agent_ids, alpha, beta)",
           "return Olpomdp(_zeros(n, params), seeds, agent_ids, alpha)", SKIPPED, REGISTRY),
    Mutant("heuristic8-north-east-cube-walked-north", "agent_worker/heuristic.py",
           "TOWARD = {0: N, 1: E,", "TOWARD = {0: N, 1: N,", CONSTANT, HEURISTIC),
    Mutant("step8-rewards-never-observed", "agent_worker/step.py",
           "        self.acted = True\n        return actions", "        return actions", SKIPPED, STEP),
    Mutant("symmetry8-near-bits-swapped-in-the-reduction", "agent_worker/symmetry.py",
           "reduced = ((cy_turned * 8 + cb_turned) * 2 + ny) * 2 + nb",
           "reduced = ((cy_turned * 8 + cb_turned) * 2 + nb) * 2 + ny", SWAPPED, STEP),
    Mutant("worker-command8-no-default-world-endpoint", "agent_worker/command.py",
           "tuple(args.connect or [DEFAULT_ENDPOINT])", "tuple(args.connect or [])", CONSTANT, WORKER_COMMAND),
)

# ---------------------------------------------------------------------------------------- the ninth round
# Written later again from the product code and docs/ alone (no test file read), repeating no edit
# of the first eight rounds, weighed toward the newest code: the local link's bare frames
# (protocol/link_frames.py), the world's bare path (`_linked_message`, `Agent.send_tick`), the
# worker's (`_tick`, `_arrays`), the link's reading of frames and its send timeout, LinkInbox's
# poll; and elsewhere toward what the rounds before visited least: the messages' field checks,
# keys, seeds, buffers, the backend, the engine's cells and snapshots, maps, pictures, PettingZoo,
# perception, the rules' actions, params files, Q-learning, the journal, the runtime factory,
# stats, evaluation, tracking, the command line's exit on a closed pipe, progress, launch, checks,
# the shared options, evaluate, step, replay's default --out, api, configs, figures and sweeps.
# Each mutant runs the area constant of its module, as the rounds before; protocol/link_frames.py,
# which no round covered, runs PROTOCOL and its own test file (LINK_FRAMES).

LINK_FRAMES = PROTOCOL + ("tests/protocol/test_link_frames.py",)
"""protocol/link_frames.py: the protocol's tests and the bare frames' own."""

NINTH_ROUND: tuple[Mutant, ...] = (
    # ------------------------------------------------------------ protocol/link_frames.py (the bare frames)
    Mutant("frames9-negative-tick-taken", "protocol/link_frames.py",
           "if new_try > 1 or has_obs > 1 or tick < 0 or", "if new_try > 1 or has_obs > 1 or", SKIPPED, LINK_FRAMES),
    Mutant("frames9-new-try-and-has-obs-flags-swapped", "protocol/link_frames.py",
           "_TICKS_HEADER.pack(TICKS, new_try, obs is not None, tick)",
           "_TICKS_HEADER.pack(TICKS, obs is not None, new_try, tick)", SWAPPED, LINK_FRAMES),
    Mutant("frames9-action-4-taken", "protocol/messages.py",  # the check the bare frames share with `actions`
           "if actions.max() > 3:", "if actions.max() > 4:", OFF_BY_ONE, LINK_FRAMES),
    # ------------------------------------------------------------ protocol/local_link.py, inbox.py (LinkInbox)
    Mutant("link9-send-timeout-set-as-a-receive-timeout", "protocol/local_link.py",
           "socket.SOL_SOCKET, socket.SO_SNDTIMEO,", "socket.SOL_SOCKET, socket.SO_RCVTIMEO,", CONSTANT, PROTOCOL),
    Mutant("link9-one-frame-handed-over-per-read", "protocol/local_link.py",
           "            start += HEADER.size + size\n",
           "            start += HEADER.size + size\n            break\n", EARLY_RETURN, PROTOCOL),
    Mutant("inbox9-link-inbox-never-reaches-its-due-time", "protocol/inbox.py",
           "            if timeout is not None and timeout <= 0:\n                return None\n", "", SKIPPED,
           PROTOCOL),
    Mutant("inbox9-link-closed-by-the-other-end-not-reported", "protocol/inbox.py",
           "            if link.key is not None:\n                self._queue.put((CLOSED, link.key))\n", "",
           SKIPPED, PROTOCOL),
    Mutant("inbox9-frame-before-the-answer-counted-as-field", "protocol/inbox.py",
           'early = ProtocolError("agent", "a frame on a local link', 'early = ProtocolError("field", "a frame on '
           'a local link', OTHER_KIND, PROTOCOL),
    # ------------------------------------------------------------ world_service: service.py, admission.py (bare path)
    Mutant("service9-bare-action-of-another-tick-taken", "world_service/service.py",
           "self._awaited(agent.id, frame_tick, tick, answers)", "self._awaited(agent.id, tick, tick, answers)",
           SKIPPED, WORLD_SERVICE),
    Mutant("service9-bare-actions-read-as-of-one-world", "world_service/service.py",
           "link_frames.read_actions(payload, self.batch)", "link_frames.read_actions(payload, 1)", CONSTANT,
           WORLD_SERVICE),
    Mutant("admission9-linked-agent-never-told-a-try-begins", "world_service/admission.py",
           "link_frames.ticks_frame(tick, obs, reward, new_try)", "link_frames.ticks_frame(tick, obs, reward, False)",
           CONSTANT, WORLD_SERVICE),
    # ------------------------------------------------------------ agent_worker/worker.py (bare path, _arrays)
    Mutant("worker9-bare-frame-over-zenoh-taken", "agent_worker/worker.py",
           "if linked and link_frames.is_bare(payload):", "if link_frames.is_bare(payload):", SKIPPED, WORKER),
    Mutant("worker9-batched-ticks-never-begin-a-try", "agent_worker/worker.py",
           "return message.tick, raw, reward, message.new_try", "return message.tick, raw, reward, False", CONSTANT,
           WORKER),
    # ------------------------------------------------------------ protocol: messages (field checks), keys, seeds ...
    Mutant("messages9-join-of-colour-2-taken", "protocol/messages.py",
           'return cls(int_field(d, "colour", 0, 1), str_field(d, "learner")',
           'return cls(int_field(d, "colour", 0, 2), str_field(d, "learner")', OFF_BY_ONE, PROTOCOL),
    Mutant("messages9-list-shorter-than-its-shortest-taken", "protocol/messages.py",
           "not shortest <= len(value) <= longest", "not len(value) <= longest", SKIPPED, PROTOCOL),
    Mutant("messages9-ticks-with-too-few-observations-taken", "protocol/messages.py",
           "if len(reward) != 8 * batch or (obs is not None and len(obs) != 2 * batch):",
           "if len(reward) != 8 * batch:", SKIPPED, PROTOCOL),
    Mutant("keys9-agent-chunk-not-a-number-parsed", "protocol/keys.py",
           "return int(chunk) if chunk.isdigit() and len(chunk) <= 9 else None",
           "return int(chunk) if len(chunk) <= 9 else None", SKIPPED, PROTOCOL),
    Mutant("seeds9-derived-seed-unchecked", "protocol/seeds.py",
           "key(np.uint64(check_seed(run_seed)), Stream.DERIVED", "key(np.uint64(run_seed), Stream.DERIVED", SKIPPED,
           SEEDS),
    Mutant("buffers9-strided-array-taken", "protocol/buffers.py",
           '    if not array.flags.c_contiguous:\n        raise ValueError("ndarray is not C-contiguous")\n', "",
           SKIPPED, LEARNERS),
    Mutant("backend9-upper-case-false-forces-the-twins", "protocol/backend.py",
           ".strip().lower() not in", ".strip() not in", SKIPPED, CLI),
    # ------------------------------------------------------------ world_service: engine, maps, picture, pettingzoo ...
    Mutant("engine9-cell-of-x-and-y-swapped", "world_service/engine.py",
           "return (y + 1) * self.pw + (x + 1)", "return (x + 1) * self.pw + (y + 1)", SWAPPED, ENGINE),
    Mutant("engine9-snapshot-lists-what-is-off-the-grid", "world_service/engine.py",
           "                if c != NOT_ON_GRID\n", "", SKIPPED, ENGINE),
    Mutant("maps9-unknown-character-taken-as-empty", "world_service/maps.py",
           "            elif char != EMPTY_CHAR:\n"
           '                raise MapError(f"{where}: unknown character {char!r}; expected one of . Y B y b")\n', "",
           SKIPPED, MAPS),
    Mutant("maps9-line-of-spaces-counted-as-a-row", "world_service/maps.py",
           "        if line:\n            rows.append((number, line))",
           "        if raw:\n            rows.append((number, line))", SKIPPED, MAPS),
    Mutant("picture9-cubes-drawn-as-agents", "world_service/picture.py",
           "codes[p.y, p.x] = CUBE + p.colour", "codes[p.y, p.x] = AGENT + p.colour", CONSTANT, PERCEPTION),
    Mutant("pettingzoo9-parts-stacked-by-part-not-by-agent", "world_service/pettingzoo.py",
           "np.stack(parts(raw), axis=1)", "np.stack(parts(raw), axis=0)", SWAPPED, PERCEPTION),
    Mutant("pettingzoo9-end-of-an-episode-a-termination", "world_service/pettingzoo.py",
           "        terminations = dict.fromkeys(self.agents, False)\n"
           "        truncations = dict.fromkeys(self.agents, over)\n",
           "        terminations = dict.fromkeys(self.agents, over)\n"
           "        truncations = dict.fromkeys(self.agents, False)\n", SWAPPED, PERCEPTION),
    Mutant("perception9-direction4-east-and-west-swapped", "world_service/perception.py",
           "return 1 if dx > 0 else 3", "return 3 if dx > 0 else 1", SWAPPED, PERCEPTION),
    Mutant("rules9-lower-case-action-refused", "world_service/rules.py",
           "text = name.strip().upper()", "text = name.strip()", SKIPPED, ENGINE),
    # ------------------------------------------------------------ agent_worker: params.py, qlearning.py
    Mutant("params9-colours-of-another-roster-taken", "agent_worker/params.py",
           "        if self.colours.shape != (self.theta.shape[1],):\n"
           '            raise ValueError(f"{self.theta.shape[1]} agents but {self.colours.size} colours")\n', "",
           SKIPPED, PARAMS),
    Mutant("params9-tables-over-raw-observations-refused", "agent_worker/params.py",
           "self.theta.shape[2] not in TABLE_ROWS", "self.theta.shape[2] != N_REDUCED_OBSERVATIONS", CONSTANT,
           PARAMS),
    Mutant("qlearning9-update-forgets-the-old-value", "agent_worker/qlearning.py",
           "q + self.alpha * (self._rewards + self.gamma * bootstrap - q)",
           "q + self.alpha * (self._rewards + self.gamma * bootstrap)", SKIPPED, LEARNERS),
    Mutant("qlearning9-softmax-times-the-temperature", "agent_worker/qlearning.py",
           "scale=1.0 / temperature)", "scale=temperature)", CONSTANT, LEARNERS),
    # ------------------------------------------------------------ orchestrator: journal, runtime, stats, evaluation
    Mutant("journal9-run-without-a-journal-fails-to-read", "orchestrator/journal.py",
           "        if not self.path.is_file():\n            return []\n", "", SKIPPED, REPLAY),
    Mutant("runtime9-batch-and-first-world-swapped", "orchestrator/runtime.py",
           "world_seeds(seed, batch, first_world)", "world_seeds(seed, first_world, batch)", SWAPPED, TRAINING),
    Mutant("stats9-large-df-expansion-a-power-short", "orchestrator/stats.py",
           "sum(gk / df ** (k + 1) for k, gk in enumerate(g))", "sum(gk / df ** k for k, gk in enumerate(g))",
           OFF_BY_ONE, STATS),
    Mutant("evaluation9-every-agent-plays-the-first-agents-table", "orchestrator/evaluation.py",
           "None if theta is None else theta[:, i])", "None if theta is None else theta[:, 0])", BY_POSITION,
           EXPERIMENTS),
    Mutant("tracking9-resumed-runs-first-rate-counted-from-tick-0", "orchestrator/tracking.py",
           "self.clock = (max(after, 0), time.monotonic())", "self.clock = (0, time.monotonic())", CONSTANT,
           TRACKING),
    # ------------------------------------------------------------ the command line: cli, progress, checks, commands
    Mutant("cli9-closed-pipe-exits-1", "orchestrator/cli.py",
           "        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())\n        return 0\n",
           "        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())\n        return EXIT_RUNTIME\n",
           CONSTANT, CLI),
    Mutant("progress9-terminal-and-log-periods-swapped", "orchestrator/progress.py",
           "(1.0 if self.tty else 10.0)", "(10.0 if self.tty else 1.0)", SWAPPED, CLI),
    Mutant("checks9-not-utf8-column-0-based", "orchestrator/checks.py",
           "column = failure.start - (data.rfind(b\"\\n\", 0, failure.start) + 1) + 1",
           "column = failure.start - (data.rfind(b\"\\n\", 0, failure.start) + 1)", OFF_BY_ONE, CLI),
    Mutant("cli9-no-cubes-refused", "orchestrator/commands/common.py",
           'group.add_argument("--cubes", type=int_in(0), default=2,',
           'group.add_argument("--cubes", type=int_in(1), default=2,', OFF_BY_ONE, CLI),
    Mutant("cli9-evaluate-quiet-ignored", "orchestrator/commands/evaluate.py",
           'meter = Progress("evaluate", args.ticks, not args.quiet)', 'meter = Progress("evaluate", args.ticks)',
           SKIPPED, CLI),
    Mutant("cli9-step-rules-ignored", "orchestrator/commands/inspect.py",
           "CubeWorld.from_map(read_map(args.map), [seed], rules_from(args))",
           "CubeWorld.from_map(read_map(args.map), [seed])", SKIPPED, CLI),
    Mutant("replay9-default-out-in-the-working-directory", "orchestrator/commands/replay.py",
           'else run_dir / "replay.npz"', 'else Path("replay.npz")', CONSTANT, REPLAY),
    # ------------------------------------------------------------ orchestrator: launch, api, configs, figures, sweep
    Mutant("launch9-children-in-the-orchestrators-session", "orchestrator/launch.py",
           "env=env, start_new_session=True)", "env=env, start_new_session=False)", CONSTANT, ZENOH_RUNTIME),
    Mutant("api9-learned-in-counts-the-new-worlds", "orchestrator/api.py",
           "sum(int(s) in learned for s in", "sum(int(s) not in learned for s in", SWAPPED, API),
    Mutant("configs9-run-without-the-local-link-by-default", "orchestrator/configs.py",
           "    local_link: bool = True\n", "    local_link: bool = False\n", CONSTANT, API),
    Mutant("figures9-tune-figure-written-as-table2", "orchestrator/figures.py",
           '    path = folder / "tune.png"\n', '    path = folder / "table2.png"\n', CONSTANT, EXPERIMENT_RUN),
    Mutant("sweep9-merged-units-file-loses-its-header", "orchestrator/sweep.py",
           'self.start()\n        with open(self.path, "a") as f:',
           'self.start()\n        with open(self.path, "w") as f:', CONSTANT, SWEEP),
)

ROUNDS: dict[str, tuple[Mutant, ...]] = {"1": FIRST_ROUND, "2": SECOND_ROUND, "3": THIRD_ROUND,
                                        "4": FOURTH_ROUND, "5": FIFTH_ROUND, "6": SIXTH_ROUND, "7": SEVENTH_ROUND,
                                        "8": EIGHTH_ROUND, "9": NINTH_ROUND}
MUTANTS: tuple[Mutant, ...] = (FIRST_ROUND + SECOND_ROUND + THIRD_ROUND + FOURTH_ROUND + FIFTH_ROUND + SIXTH_ROUND
                               + SEVENTH_ROUND + EIGHTH_ROUND + NINTH_ROUND)
