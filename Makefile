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

# Main job: train the TD3 commander on the short `quick` curriculum (easy, then
# paper_s1) with the small network started from the heuristic commander's data;
# writes runs/quick-td3_prior-seed0-<time>/.
train: setup
	$(BIN)/swarm-marl train quick --agent td3_prior

test: setup
	$(BIN)/python -m pytest

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: setup
	$(BIN)/swarm-marl bench --worst-case

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
