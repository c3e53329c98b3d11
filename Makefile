# PyPI route (no system ROS; Python 3.11): `make test`, `make demo`.
# ROS users with a colcon workspace: see docs/ros_build.md.
VENV_PYTHON := .venv/bin/python
# Extra pytest arguments, e.g. make test PYTEST_ARGS="-k conversions -x"
PYTEST_ARGS ?=

.PHONY: setup test demo

# Create / update .venv (fast when nothing changed).
setup:
	bash scripts/setup.sh

test: setup
	$(VENV_PYTHON) -m pytest -q test $(PYTEST_ARGS)

demo: setup
	bash scripts/demo.sh
