# The two commands of the README. Each sets itself up first (scripts/setup.sh).
VENV := .venv
BIN := $(VENV)/bin
# Two pytest-xdist workers, a test file each at a time (a file's module fixtures, its nodes
# included, start once); tests/conftest.py gives each worker its own ROS domain.
# `make test PYTEST_ARGS=` runs them one after the other.
PYTEST_ARGS ?= -n 2 --dist loadfile

.PHONY: demo test setup lint typecheck pytest bench bench-setup

setup:
	@bash scripts/setup.sh

demo: setup
	$(BIN)/c4il demo $(ARGS)

test: setup lint typecheck pytest

lint:
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests

typecheck:
	$(BIN)/mypy

pytest:
	$(BIN)/pytest $(PYTEST_ARGS)

bench: setup
	$(BIN)/c4il bench

# A set-up from a fresh clone, timed cold and warm (minutes: it installs every wheel again).
bench-setup:
	@bash scripts/bench_setup.sh
