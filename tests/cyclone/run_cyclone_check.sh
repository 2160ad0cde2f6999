#!/usr/bin/env bash
# heli with another vendor's DDS on the wire: a real-time sim on DOMAIN, a Cyclone DDS reader
# (default QoS) that decodes heli/plant_truth, and a Cyclone writer (default QoS: volatile,
# infinite liveliness lease) whose set-point the controller tracks. With "ros2", heli runs with
# dds.ros2_names: true and the peer uses ROS 2's names (rt/heli/..., heli::msg::dds_::Type_).
#
#   run_cyclone_check.sh HELI PEER WORK DOMAIN [ros2]
set -uo pipefail
heli=$1 peer=$2 work=$3 domain=$4 naming=${5:-}
rm -rf "$work" && mkdir -p "$work"
ros2_names=false
[ "$naming" = ros2 ] && ros2_names=true
printf 'dds: {domain: %s, ros2_names: %s}\n' "$domain" "$ros2_names" > "$work/config.yaml"
printf 'duration: 30\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n' > "$work/scenario.yaml"

"$heli" sim --realtime --config "$work/config.yaml" --scenario "$work/scenario.yaml" --record "$work/run" \
  > "$work/sim.log" 2>&1 &
sim_pid=$!
trap 'kill -INT $sim_pid 2>/dev/null; wait $sim_pid 2>/dev/null' EXIT

status=0
"$peer" truth "$domain" 50 $naming || { echo "FAIL: the Cyclone reader did not decode heli/plant_truth"; status=1; }
# Two readers: the controller's and the recorder's (a volatile writer's sample reaches only
# the readers matched when it is written).
"$peer" setpoint "$domain" 0.1 -0.1 5 2 $naming || { echo "FAIL: the Cyclone set-point writer did not match both readers"; status=1; }
wait $sim_pid; sim_status=$?
trap - EXIT
[ $sim_status -eq 0 ] || { echo "FAIL: heli sim exited $sim_status"; tail -30 "$work/sim.log"; exit 1; }

# The set-point the controller took, and the plant at the end (the step is written once the peer matched: ~12 s in when discovery is slow, leaving 18 s).
awk -F, '$2 == 0.1 && $3 == -0.1 { found = 1 } END { exit !found }' "$work/run/setpoint.csv" ||
  { echo "FAIL: the Cyclone set-point is not in the recording:"; cat "$work/run/setpoint.csv"; status=1; }
last=$(tail -1 "$work/run/plant_truth.csv")
theta=$(echo "$last" | cut -d, -f3) psi=$(echo "$last" | cut -d, -f4)
echo "at the end: theta $theta rad, psi $psi rad (set-point 0.1, -0.1)"
awk -v t="$theta" -v p="$psi" 'BEGIN { exit !((t - 0.1) ^ 2 < 0.02 ^ 2 && (p + 0.1) ^ 2 < 0.02 ^ 2) }' \
  || { echo "FAIL: heli did not track the Cyclone set-point"; status=1; }
exit $status
