#!/usr/bin/env bash
# The demo (make demo): plans with the shipped models on a generated scene and prints the result.
# Run scripts/setup.sh first (make demo does).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
exec .venv/bin/python -m lpo_planner.cli demo "$@"
