# The two commands of a fresh machine: `make run` (the built-in scenario) and
# `make test` (the whole suite). Both install what they need first (`make setup`).
.PHONY: setup run test lint bench colcon clean

setup:
	@bash tools/setup.sh

run: setup
	@.venv/bin/kdf run

# Both cores (pytest-xdist); test/conftest.py groups the tests (one ROS graph test at a time).
test: setup
	@.venv/bin/python -m pytest -n 2 --dist loadgroup

lint: setup
	@.venv/bin/ruff check src test

bench: setup
	@.venv/bin/kdf bench

# For ROS users: the workspace built with colcon into install/ (source install/setup.bash).
colcon: setup
	@bash tools/colcon.sh

clean:
	rm -rf build install log .venv .pytest_cache
