# Quick start: `make train` (set up + main job), `make test` (set up + test suite).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup train test lint bench clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

setup: $(STAMP)

# Main job. Until the TD3 training issue lands this plays a batch of scripted
# episodes on paper_s1 (pursuit commander vs the `spread` attackers) and prints
# their summary.
train: setup
	$(BIN)/swarm-marl play paper_s1 --episodes 16

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: setup
	$(BIN)/swarm-marl bench --worst-case

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
