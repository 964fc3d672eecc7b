#!/usr/bin/env bash
# The main job: set up on a fresh machine, then run the dissertation's experiments through the
# ROS 2 node graph (lockstep: reproducible, as fast as the graph allows) and write bags,
# figures, HTML reports and summaries under runs/main_<time>/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup_venv.sh
# A private DDS domain (unless one is given) and localhost-only discovery: a run never mixes
# with another graph on this machine or the network.
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((RANDOM % 100 + 1))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
out="runs/main_$(date +%Y%m%d_%H%M%S)"
rig=(.venv/bin/python -m rig_common.cli)
echo "main job -> ${out} (ROS_DOMAIN_ID=${ROS_DOMAIN_ID})"

# Chapter 2: planar 2-link WAM, task-space adaptive control (Figs. 2.8-2.12).
"${rig[@]}" experiment chapter2 --output "${out}/chapter2_planar"

# Chapter 2 in six degrees of freedom: the quaternion controller on the 7-DOF WAM.
"${rig[@]}" experiment chapter2_spatial --output "${out}/chapter2_spatial"

# Chapter 3: OCTARM, RISE feedback without and with the neural network (Tables 3.1-3.3).
"${rig[@]}" experiment chapter3 -p nn_rise_controller:network.enabled:=false \
  --output "${out}/chapter3_no_network"
"${rig[@]}" experiment chapter3 -p nn_rise_controller:network.enabled:=true \
  --output "${out}/chapter3_network"
.venv/bin/python -m octarm_control.chapter3_compare "${out}/chapter3_no_network" \
  "${out}/chapter3_network" --output "${out}/chapter3_comparison"

# Chapter 4: whole-arm grasp of the cylinder with the 3-link WAM, RISE and RISE + network.
"${rig[@]}" experiment chapter4 --output "${out}/chapter4_rise"
"${rig[@]}" experiment chapter4 -p rise_joint_controller:network.enabled:=true \
  --output "${out}/chapter4_rise_network"
# The same grasp with planner and joint controller in one node and the plan every 4th cycle:
# the layout that runs in real time on a 2-core machine (docs/performance.md).
"${rig[@]}" experiment chapter4_one_node --output "${out}/chapter4_one_node"

echo "main job done: ${out}"
