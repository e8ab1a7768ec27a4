# Two entry points for newcomers: `make demo` and `make test` (see README).
# Tests: `make test` is lint + the default tier (every test not marked `slow`, a few minutes); `make test-slow` is
# the slow tier alone (end-to-end quick tables, notebooks, solve_ivp references, subprocess smoke tests);
# `make test-all` is lint + both tiers in one run. CI (.ci/run) runs `make test` then `make test-slow`. pytest's
# exit code 5 (no tests collected) is a failure like any other non-zero code: make stops on it.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install demo test test-slow test-all lint format bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# CPU build of torch first, so the extras below find it satisfied (a bare `torch` pulls a CUDA build).
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/road-env reproduce

test: lint
	$(BIN)/python -m pytest -m "not slow"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

test-all: lint
	$(BIN)/python -m pytest

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff format . && $(BIN)/ruff check --fix .

bench: $(STAMP)
	$(BIN)/road-env bench

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
