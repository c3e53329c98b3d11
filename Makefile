# PyPI route (no system ROS; Python 3.11): `make test`, `make demo`.
# ROS users with a colcon workspace: see docs/ros_build.md.
SHELL := /bin/bash
VENV_PYTHON := .venv/bin/python
# Extra pytest arguments, e.g. make test PYTEST_ARGS="-k conversions -x"
PYTEST_ARGS ?=

.PHONY: setup test demo models lint format bench-tiers

# Create / update .venv (fast when nothing changed).
setup:
	bash scripts/setup.sh

test: setup
	$(VENV_PYTHON) -m pytest -q test $(PYTEST_ARGS)

demo: setup
	bash scripts/demo.sh

# The tier benchmark of BENCHMARKS.md: every row on every tier, two processes, then the tables
# into benchmarks/ (hours on 2 cores; resumable: rerun after a stop).
bench-tiers: setup
	bash scripts/bench_tiers.sh

# ruff (ruff.toml): `lint` checks as test/test_lint.py does; `format` rewrites the tree to pass it.
lint: setup
	.venv/bin/ruff check . && .venv/bin/ruff format --check .

format: setup
	.venv/bin/ruff format . && .venv/bin/ruff check --fix .

# Regenerate every scenario's data set (into data/, not committed) and train its models into
# models/<scenario>/ from scratch, by the recipes in config/training/<scenario>.yaml (the shipped
# models' settings). Long: about 4 h 40 min on 2 cores for the Panda scenarios, plus about 35 min
# for ur5_orientation (docs/models.md). Train from a clean tree:
# `train` refuses to write into models/ with uncommitted changes.
SCENARIOS := panda_orientation panda_dual panda_dual_orientation ur5_orientation
models: setup
	for s in $(SCENARIOS); do \
	  .venv/bin/lpo-planner generate --scenario $$s --out data && \
	  .venv/bin/lpo-planner train --scenario $$s --data data --out models/$$s || exit 1; \
	done
