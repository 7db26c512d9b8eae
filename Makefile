# The two commands of the README. Each sets itself up first (scripts/setup.sh).
VENV := .venv
BIN := $(VENV)/bin
# Three pytest-xdist workers, a test file each at a time (a file's module fixtures, its nodes
# included, start once); tests/conftest.py gives each worker its own ROS domain. Three on 2 cores:
# much of the suite waits on nodes and processes, and three took 681 s against 788 for two, side
# by side (2026-12-24). xdist hands out the files with the most tests first, which mixes graph
# tests with pure ones.
# `make test PYTEST_ARGS=` runs them one after the other.
PYTEST_ARGS ?= -n 3 --dist loadfile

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
