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

# mypy runs beside pytest, not before it: it needs one core for about 30 s, and the suite leaves
# a core idle part of the time (it waits on nodes). Its verdict prints when it ends; either
# failing fails the test command.
test: setup lint
	@$(BIN)/mypy > $(VENV)/mypy.log 2>&1 & types=$$!; \
	$(BIN)/pytest $(PYTEST_ARGS); tests=$$?; \
	wait $$types; typed=$$?; echo "mypy:"; cat $(VENV)/mypy.log; \
	[ $$tests -eq 0 ] && [ $$typed -eq 0 ]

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
