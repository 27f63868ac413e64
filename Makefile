# The two commands of a fresh machine: `make run` (the built-in scenario) and
# `make test` (the whole suite). Both install what they need first (`make setup`).
.PHONY: setup run test lint bench clean

setup:
	@bash tools/setup.sh

run: setup
	@.venv/bin/kdf run

test: setup
	@.venv/bin/python -m pytest

lint: setup
	@.venv/bin/ruff check src test

bench: setup
	@.venv/bin/kdf bench

clean:
	rm -rf build .venv .pytest_cache
