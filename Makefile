# v2f: `make run` trains and explains on Ant; `make test` runs the fast tests (every
# module, a few minutes); `make test-all` runs every test, the slow ones too (CI's).
# Every target installs what it needs first, so a fresh clone works as is.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The CPU build of torch lies on local disk; installing it first and then
# constraining it keeps pip from resolving a multi-GB CUDA build.
TORCH := torch==2.13.0

.PHONY: install test test-all lint bench run clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH)
	echo "$(TORCH)" > $(VENV)/constraints.txt
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -e ".[dev,fast,sweep]"
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest -m "not slow"

test-all: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check v2f_cli tests bench
	$(BIN)/ruff format --check v2f_cli tests bench
	$(BIN)/mypy

bench: install
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -e ".[dev,fast,bench]"
	$(BIN)/python -m bench.run_all

# `make run`: PPO_CCS and three single-objective baselines on Ant, PPO on Rfor and on
# Rsurv (the paper's) and on the env's own reward (the fair one: PPO_CCS's selected
# policy trains mostly under it), then the paper's Table I with a column for each and
# the explanation of the PPO_CCS run, in ./runs.
# The default 512 steps per copy per update (8 minibatches of 512): at 400k steps the
# warm start gets 64 updates; at 1024 steps per copy (24 updates, the warm start then on
# half the budget) its members stood.
# A tiny version: make run RUN_ENV=toy RUN_BASELINES="target1 target2 env" RUN_STEPS=2048 \
#   RUN_NUM_STEPS=64 RUN_ENVS=4
RUN_ENV ?= ant
RUN_BASELINES ?= forward survive env
RUN_STEPS ?= 400000
RUN_NUM_STEPS ?= 512
RUN_ENVS ?= 8
RUN_TRAIN = --steps $(RUN_STEPS) --num-steps $(RUN_NUM_STEPS) --envs $(RUN_ENVS)
LATEST_CCS = $(BIN)/v2f runs list --format json | $(BIN)/python -c "import json, sys; \
	print([r['id'] for r in json.load(sys.stdin) if r['algo'] == 'ppo-ccs' \
	and r['env'] == '$(RUN_ENV)' and r['status'] == 'finished'][-1])"

run: install
	$(BIN)/v2f train $(RUN_ENV) $(RUN_TRAIN)
	for objective in $(RUN_BASELINES); do \
		$(BIN)/v2f train $(RUN_ENV) --algo ppo --objective $$objective $(RUN_TRAIN) || exit 1; \
	done
	$(BIN)/v2f compare --env $(RUN_ENV)
	$(BIN)/v2f explain "$$($(LATEST_CCS))"

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
