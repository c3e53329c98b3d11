# PyPI route (no system ROS; Python 3.11): `make test`, `make demo`.
# ROS users with a colcon workspace: see docs/ros_build.md.
VENV_PYTHON := .venv/bin/python
# Extra pytest arguments, e.g. make test PYTEST_ARGS="-k conversions -x"
PYTEST_ARGS ?=

.PHONY: setup test demo models

# Create / update .venv (fast when nothing changed).
setup:
	bash scripts/setup.sh

test: setup
	$(VENV_PYTHON) -m pytest -q test $(PYTEST_ARGS)

demo: setup
	bash scripts/demo.sh

# Regenerate every scenario's data set (into data/, not committed) and train its models into
# models/<scenario>/ from scratch. Long: tens of minutes per scenario on 2 cores (README).
SCENARIOS := panda_orientation panda_dual panda_dual_orientation
models: setup
	for s in $(SCENARIOS); do \
	  .venv/bin/lpo-planner generate --scenario $$s --out data && \
	  .venv/bin/lpo-planner train --scenario $$s --data data --out models/$$s || exit 1; \
	done
