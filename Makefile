# PyPI route (no system ROS; Python 3.11): `make test`, `make demo`.
# ROS users with a colcon workspace: see docs/ros_build.md.
SHELL := /bin/bash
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
# models/<scenario>/ from scratch, with the sizes and schedules of the shipped models (their
# model cards record them). Long: about 4 h 40 min on 2 cores (docs/models.md); measured end to
# end per scenario: SCENARIOS=panda_orientation 39-44 min (twice), panda_dual 1 h 53 min,
# panda_dual_orientation 2 h 6.5 min.
SCENARIOS := panda_orientation panda_dual panda_dual_orientation
GEN_panda_orientation := --scenes 2000
GEN_panda_dual := --size 50000 --scenes 2000
GEN_panda_dual_orientation := --size 50000 --scenes 2000
TRAIN_panda_orientation := --validity-steps 6000 --distance-steps 16000 --distance-loss l1
TRAIN_panda_dual := --cvae-steps 40000 --cvae-latent 13 --cvae-beta 0.03 --validity-steps 12000 --distance-steps 8000 --distance-loss l1
TRAIN_panda_dual_orientation := --cvae-steps 40000 --cvae-latent 9 --validity-steps 12000 --distance-steps 8000 --distance-loss l1
# the dual arms' second validity head (validity_geometry.pt: the scene as explicit geometry), on the same CVAE and labels
GEOMETRY_HEAD := --only validity --validity-newton-steps 3 --validity-sphere-input --validity-hidden 128 128 128 --validity-steps 8000 --validity-patience 40
models: setup
	for s in $(SCENARIOS); do \
	  case $$s in \
	    panda_orientation) gen="$(GEN_panda_orientation)"; train="$(TRAIN_panda_orientation)";; \
	    panda_dual) gen="$(GEN_panda_dual)"; train="$(TRAIN_panda_dual)";; \
	    panda_dual_orientation) gen="$(GEN_panda_dual_orientation)"; train="$(TRAIN_panda_dual_orientation)";; \
	  esac; \
	  start=$$SECONDS; \
	  .venv/bin/lpo-planner generate --scenario $$s --out data $$gen && \
	  echo "$$s: data in $$((SECONDS - start)) s" && \
	  .venv/bin/lpo-planner train --scenario $$s --data data --out models/$$s $$train || exit 1; \
	  if [ $$s != panda_orientation ]; then \
	    .venv/bin/lpo-planner train --scenario $$s --data data --out models/$$s $(GEOMETRY_HEAD) || exit 1; \
	  fi; \
	  echo "$$s: data and models in $$((SECONDS - start)) s"; \
	done
