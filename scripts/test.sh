#!/usr/bin/env bash
# The tests: set up on a fresh machine, lint, then run the whole suite (about 12-16 minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
.venv/bin/ruff check .
# DDS isolation (unique ROS_DOMAIN_ID, localhost discovery) is set by test/conftest.py.
.venv/bin/python -m pytest -q "$@"
