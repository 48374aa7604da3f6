# Targets mirror the steps of .ci/run.
SRC = sb3_iq tests benchmarks scripts

.PHONY: install format lint type test test-slow test-all check

install:
	pip install torch==2.13.0
	pip install -e ".[tests]"

format:
	ruff check --fix $(SRC)
	black $(SRC)

lint:
	ruff check $(SRC)
	black --check $(SRC)

type:
	mypy sb3_iq

test:
	python -m pytest -n 2 tests

# The tests marked slow (SIGKILL and resume, a fresh venv install); CI runs them after `test`.
test-slow:
	python -m pytest -n 2 -m slow tests

# Everything, the slow tests included.
test-all:
	python -m pytest -n 2 -m "" tests

check: lint type test test-slow
