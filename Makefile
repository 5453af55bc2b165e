# Two commands do all set-up on a fresh machine: `make run` (the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

# The install compiles the kernels (setup.py), so a change to their C sources reinstalls; the
# pettingzoo and figures extras too, so that their tests run.
$(STAMP): pyproject.toml Makefile setup.py world_service/_kernel.c agent_worker/_tabular.c protocol/draws.h protocol/buffers.h
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e '.[test,pettingzoo,figures]'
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

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/bench_engine.py
	$(BIN)/python bench/bench_lockstep.py
	$(BIN)/python bench/bench_batched.py

clean:
	rm -rf $(VENV) runs build world_service/*.so
