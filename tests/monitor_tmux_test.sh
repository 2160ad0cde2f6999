#!/usr/bin/env bash
# The live terminal view under tmux: every loop topic shows a non-zero rate while a real-time
# simulation runs, and `q` quits.
set -euo pipefail
heli="$1"
dir=$(mktemp -d /tmp/heli-tmux-XXXX)
session="heli-monitor-$$"
printf 'dds: {domain: 81}\n' > "$dir/config.yaml"
printf 'duration: 15\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.1, psi: 0}\n' > "$dir/scenario.yaml"
"$heli" sim --realtime --config "$dir/config.yaml" --scenario "$dir/scenario.yaml" --record "$dir/run" > "$dir/sim.log" 2>&1 &
sim=$!
cleanup() { kill "$sim" 2> /dev/null || true; wait "$sim" 2> /dev/null || true; tmux kill-session -t "$session" 2> /dev/null || true; }
trap cleanup EXIT
tmux new-session -d -s "$session" -x 220 -y 50 "$heli monitor --config $dir/config.yaml 2> $dir/monitor.err"
sleep 6
screen=$(tmux capture-pane -p -t "$session")
echo "$screen"
status=0
for topic in measurement state_estimate actuator_command controller_status plant_truth; do
  rate=$(echo "$screen" | awk -v t="heli/$topic" '$1 == t {print $4}')
  if [ -z "$rate" ] || ! awk -v r="$rate" 'BEGIN {exit !(r > 0)}'; then
    echo "FAIL: heli/$topic has no rate on screen (got '$rate')"
    status=1
  fi
done
echo "$screen" | grep -q "controller: solve" || { echo "FAIL: no controller statistics"; status=1; }
tmux send-keys -t "$session" q
for _ in $(seq 1 30); do
  tmux has-session -t "$session" 2> /dev/null || break
  sleep 0.1
done
if tmux has-session -t "$session" 2> /dev/null; then
  echo "FAIL: q did not quit the monitor"
  status=1
fi
exit $status
