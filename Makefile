# Two commands do all set-up on a fresh machine: `make run` (the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test equality bench clean

# The install compiles the kernels (setup.py), so a change to their C sources reinstalls; the
# pettingzoo, figures and tracking extras too, so that their tests run.
$(STAMP): pyproject.toml Makefile setup.py world_service/_kernel.c agent_worker/_tabular.c protocol/draws.h protocol/buffers.h
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e '.[test,pettingzoo,figures,tracking]'
	@$(BIN)/igrl --version  # ends in "kernels: pure-python" where no C compiler could build them
	touch $(STAMP)

# The main job, as a real multi-process run over zenoh on loopback (a world service of 32
# worlds and one worker process per agent, playing it in all 32): the paper curriculum for 2
# agents and 2 cubes, more learning on 8x8, then the group grows on 10x10 by cloning (4 agents,
# then 8) and goes on learning; then the learned policies, fixed, in the Table 2 setting beside
# random agents (intervals over the 32 learned worlds).
RUN := runs/main
run: $(STAMP)
	$(BIN)/igrl run --curriculum paper-grow --seed 1 --batch 32 --out $(RUN)/params.npz --curve-out $(RUN)/curve.json
	$(BIN)/igrl evaluate --params $(RUN)/params.npz --agents 2 --cubes 2 --seed 1000
	$(BIN)/igrl evaluate --params $(RUN)/params.npz --agents 8 --cubes 4 --seed 1000
	$(BIN)/igrl evaluate --random --agents 8 --cubes 4 --seed 1000

# The whole suite on this venv's Python and backend (the compiled kernels where they were built), in
# two sets: the fast tests, which hold every rule, spread over every core by pytest-xdist (whole files
# per process, so a module's shared set-up runs once), then the slow real-process ones, one at a
# time (each already keeps both cores busy) (docs/testing.md);
# then the tests that hold the rules and the learners against the reference model and against
# each other again on the numpy twins, then the twin-against-kernel tests on every other
# supported Python found here (each in a venv of its own); it says which it ran.
TWIN_TESTS := tests/world_service tests/agent_worker tests/orchestrator/test_reproducibility.py
# The twin-against-kernel tests drive both backends by name, so the twins' run leaves them out.
KERNEL_VS_TWIN := tests/world_service/test_kernel_twin.py tests/agent_worker/test_tabular_twin.py
EQUALITY_TESTS := $(KERNEL_VS_TWIN) tests/world_service/test_engine_vs_reference.py
OTHER_PYTHONS ?= 3.12 3.13
# An interpreter of version V: pythonV where it runs (not a pyenv shim without that version
# selected), else pyenv's own copy.
find_python = for c in python$(1) $$(ls -d $${PYENV_ROOT:-$$HOME/.pyenv}/versions/$(1).*/bin/python$(1) 2>/dev/null); do \
	  $$c -c '' 2>/dev/null && { echo $$c; break; }; done
# Two test processes a core for the fast set: its real-process tests wait on their processes and
# deadlines as much as they compute (on 2 cores: 183 s with 4, 227 s with 2, 426 s with 1).
TEST_PROCESSES ?= $(shell echo $$(( 2 * $$(nproc 2>/dev/null || echo 1) )))
test: $(STAMP)
	@echo "== the fast tests (pytest -m 'not slow': every rule at least once)"
	$(BIN)/python -m pytest -q -n $(TEST_PROCESSES) --dist loadfile -m "not slow"
	@echo "== the slow real-process tests (pytest -m slow)"
	$(BIN)/python -m pytest -q -m slow
	@echo "== the rules and learners tests again, on the numpy twins (IGRL_PURE_PYTHON=1)"
	IGRL_PURE_PYTHON=1 $(BIN)/python -m pytest -q -n auto $(TWIN_TESTS) $(addprefix --ignore=,$(KERNEL_VS_TWIN))
	@for v in $(OTHER_PYTHONS); do \
	  py=$$($(call find_python,$$v)); \
	  if [ -n "$$py" ]; then \
	    echo "== backend-equality tests on Python $$v ($$py)"; \
	    $(MAKE) --no-print-directory equality PY=$$py V=$$v || exit 1; \
	  else echo "== no Python $$v on this machine: the backend-equality tests did not run on it"; fi; \
	done

# The backend-equality tests on interpreter $(PY) (version $(V)), in a venv of its own.
equality:
	test -x .venv-$(V)/bin/python || $(PY) -m venv .venv-$(V)
	.venv-$(V)/bin/python -m pip install --quiet -e '.[test]'
	.venv-$(V)/bin/python -m pytest -q -n auto -p no:cacheprovider $(EQUALITY_TESTS)

bench: $(STAMP)
	$(BIN)/python bench/bench_engine.py
	$(BIN)/python bench/bench_lockstep.py
	$(BIN)/python bench/bench_batched.py
	$(BIN)/python bench/bench_link_floor.py
	$(BIN)/python bench/bench_backends.py
	$(BIN)/python bench/bench_flood.py
	$(BIN)/python bench/bench_sweep.py

clean:
	rm -rf $(VENV) .venv-3.* runs build world_service/*.so agent_worker/*.so
