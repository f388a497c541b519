# v2f: `make run` trains and explains on Ant; `make test` runs the test suite.
# Every target installs what it needs first, so a fresh clone works as is.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The CPU build of torch lies on local disk; installing it first and then
# constraining it keeps pip from resolving a multi-GB CUDA build.
TORCH := torch==2.13.0

.PHONY: install test lint bench run clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q $(TORCH)
	echo "$(TORCH)" > $(VENV)/constraints.txt
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -e ".[dev]"
	touch $(STAMP)

test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check v2f_cli tests bench
	$(BIN)/ruff format --check v2f_cli tests bench

bench: install
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -e ".[dev,bench]"
	$(BIN)/python -m bench.run_all

run: install
	$(BIN)/v2f train ant --steps 20000

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
