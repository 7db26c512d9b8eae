# The two commands of the README. Each sets itself up first (scripts/setup.sh).
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test setup lint typecheck pytest bench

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
