# Quick start: `make train` (set up + main job), `make test` (set up + test suite).
# `make help` lists every target.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.docs-installed

.PHONY: help setup train test test-fast lint bench docs docs-serve clean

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

# The suite runs on TEST_WORKERS processes (pytest-xdist; the Ray tests share one).
TEST_WORKERS ?= 2
PYTEST_PARALLEL := -n $(TEST_WORKERS) --dist loadgroup

test: setup
	$(BIN)/python -m pytest $(PYTEST_PARALLEL) --durations=15

# The suite without the tests marked `slow` (training runs, self-play, Ray, third-party
# trainers, the scenario-wide checkers): under 3 minutes on 2 cores once the kernels are
# compiled. `make test` and CI run everything.
test-fast: setup
	$(BIN)/python -m pytest $(PYTEST_PARALLEL) -m "not slow"

lint: setup
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: setup
	$(BIN)/swarm-marl bench --worst-case

$(DOCS_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[docs]"
	touch $(DOCS_STAMP)

# The documentation site (mkdocs.yml, sources in docs/): built into site/; any broken
# link or missing API reference fails the build.
docs: $(DOCS_STAMP)
	PYTHONWARNINGS=ignore::DeprecationWarning $(BIN)/mkdocs build --strict  # the API pages import the old paths too

docs-serve: $(DOCS_STAMP)
	$(BIN)/mkdocs serve

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache site

help:
	@echo "make train       set up .venv and train the TD3 commander (quick curriculum)"
	@echo "make test        set up .venv and run the whole test suite (what CI runs)"
	@echo "make test-fast   the test suite without the slow tests"
	@echo "make lint        ruff check + ruff format --check"
	@echo "make docs        build the documentation site into site/ (mkdocs --strict)"
	@echo "make docs-serve  serve the documentation site with live reload"
	@echo "make bench       benchmark the engine and views"
	@echo "make clean       remove .venv, caches and site/"
