#!/usr/bin/env bash
# A deliberately detuned controller under test: hydrobench's own PID with its gain raised
# near the ultimate gain (Ku ~ 2966 V/m, docs/control.md), so it rings. Used as
#   hydrobench hil config/hil/position_servo.yaml -o report --controller-cmd \
#     "config/hil/detuned_controller.sh {python} {scenario} {mode}"
exec "$1" -m hydrobench.nodes.controller --ros-args -r __node:=controller_under_test \
  -p scenario:="$2" -p clock_mode:="$3" -p use_sim_time:=$([ "$3" = lockstep ] && echo true || echo false) \
  -p kp:=2600.0
