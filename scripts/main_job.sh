#!/usr/bin/env bash
# The main job: set up on a fresh machine, then run the dissertation's experiments through the
# ROS 2 node graph (lockstep: reproducible; the controllers in the bridge's loop) and write bags,
# figures, HTML reports and summaries under runs/main_<time>/. Chapter 2 planar also runs for
# 10 s with one process per node, and the job checks that it is the in-loop run's beginning.
# Two experiments run at a time (one process each in the loop; 2 cores), each on its own DDS
# domain; each prints its wall time.
set -euo pipefail
cd "$(dirname "$0")/.."
t_start=$SECONDS
bash scripts/setup_venv.sh
echo "[main job] set-up: $((SECONDS - t_start)) s"
# Private DDS domains (from this base unless one is given) and localhost-only discovery: a run
# never mixes with another graph on this machine or the network.
base=${ROS_DOMAIN_ID:-$((RANDOM % 90 + 1))}
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
out="runs/main_$(date +%Y%m%d_%H%M%S)"
mkdir -p "${out}"
rig=(.venv/bin/python -m rig_common.cli)
echo "main job -> ${out} (ROS_DOMAIN_ID ${base}..$((base + 1)))"

# run NAME DOMAIN_OFFSET ARGS...: one `rig` command, its output to ${out}/NAME.txt (progress
# lines as they come), then its wall time.
run() {
  local name=$1 offset=$2
  shift 2
  local t0=$SECONDS
  if ROS_DOMAIN_ID=$((base + offset)) "${rig[@]}" "$@" > "${out}/${name}.txt" 2>&1; then
    echo "[main job] ${name}: $((SECONDS - t0)) s"
  else
    echo "[main job] ${name}: FAILED after $((SECONDS - t0)) s (${out}/${name}.txt)"
    return 1
  fi
}
# show NAME...: what each finished step printed (its report).
show() {
  for name in "$@"; do
    echo "---- ${name}"
    grep -v "^  *[0-9.]* s wall: " "${out}/${name}.txt" || true
  done
}

# Chapter 2: planar 2-link WAM, task-space adaptive control (Figs. 2.8-2.12), in the loop.
# Chapter 2 in six degrees of freedom: the quaternion controller on the 7-DOF WAM.
run chapter2_planar 0 experiment chapter2 --output "${out}/chapter2_planar" &
run chapter2_spatial 1 experiment chapter2_spatial --output "${out}/chapter2_spatial" &
wait -n && wait -n
show chapter2_planar chapter2_spatial

# Chapter 2 planar with one process per node: every sample over DDS, a few times slower; its
# first 10 s must be the in-loop run's first 10 s, message for message. Beside it, the chapter 4
# grasp with planner and joint controller in one node and the plan every 4th cycle (the layout
# of docs/performance.md for the slowest machines).
run chapter2_planar_per_process 0 launch chapter2 --hosting per-process --duration 10 \
  --output "${out}/chapter2_planar_per_process" &
run chapter4_one_node 1 experiment chapter4_one_node --output "${out}/chapter4_one_node" &
wait -n && wait -n
.venv/bin/python -m rig_common.analysis.same_run --prefix "${out}/chapter2_planar" \
  "${out}/chapter2_planar_per_process" | tail -1

# Chapter 3: OCTARM, RISE feedback without and with the neural network (Tables 3.1-3.3), on the
# hysteretic plant.
run chapter3_no_network 0 experiment chapter3 -p nn_rise_controller:network.enabled:=false \
  --output "${out}/chapter3_no_network" &
run chapter3_network 1 experiment chapter3 -p nn_rise_controller:network.enabled:=true \
  --output "${out}/chapter3_network" &
wait -n && wait -n
# The same comparison headless on 5 encoder-noise seeds (docs/chapter3.md): its mean and spread.
.venv/bin/python -m octarm_control.chapter3_study seeds --output "${out}/chapter3_comparison" \
  > "${out}/chapter3_seeds.txt" 2>&1
.venv/bin/python -m octarm_control.chapter3_compare "${out}/chapter3_no_network" \
  "${out}/chapter3_network" --output "${out}/chapter3_comparison" \
  --seeds "${out}/chapter3_comparison/seeds_hysteretic.json"
show chapter3_no_network chapter3_network

# Chapter 4: whole-arm grasp of the cylinder with the 3-link WAM, RISE and RISE + network.
run chapter4_rise 0 experiment chapter4 --output "${out}/chapter4_rise" &
run chapter4_rise_network 1 experiment chapter4 -p rise_joint_controller:network.enabled:=true \
  --output "${out}/chapter4_rise_network" &
wait -n && wait -n
show chapter4_rise chapter4_rise_network chapter4_one_node

echo "main job done in $((SECONDS - t_start)) s: ${out}"
