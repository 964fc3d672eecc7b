#!/usr/bin/env bash
# The main job: set up on a fresh machine, then run the dissertation's experiments through the
# ROS 2 node graph (lockstep) and write bags, figures and summaries under runs/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-42}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
stamp=$(date +%Y%m%d_%H%M%S)
.venv/bin/rig experiment chapter2 --mode lockstep --output "runs/chapter2_${stamp}"
