# Two commands do all set-up on a fresh machine: `make run` (the main job) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test bench clean

# The install compiles the rules kernel (setup.py), so a change to its C sources reinstalls.
$(STAMP): pyproject.toml setup.py world_service/_kernel.c protocol/draws.h
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The main job: incremental learning of 2 agents and 2 cubes (the paper curriculum, then
# learning goes on in the 8x8 world), then its measure in the Table 2 setting beside random agents.
RUN := runs/main
run: $(STAMP)
	$(BIN)/igrl train --curriculum paper --then-ticks 40000 --batch 32 --seed 1 \
		--out $(RUN)/2a2c.npz --curve-out $(RUN)/2a2c-training.json
	$(BIN)/igrl evaluate --params $(RUN)/2a2c.npz --width 10 --height 10 --agents 2 --cubes 2 --seed 1000
	$(BIN)/igrl evaluate --random --width 10 --height 10 --agents 2 --cubes 2 --seed 1000

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/bench_engine.py

clean:
	rm -rf $(VENV) runs build world_service/*.so
