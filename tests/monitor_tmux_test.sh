#!/usr/bin/env bash
# The live terminal view under tmux: every loop topic shows a non-zero rate while a real-time
# simulation runs, rows fold to the terminal's width (120), every column has its legend line, the
# set-point row shows the set-point in force (not the schedule's last entry), the node lines
# move on, and `q` quits.
set -euo pipefail
heli="$1"
dir=$(mktemp -d /tmp/heli-tmux-XXXX)
session="heli-monitor-$$"
printf 'dds: {domain: 88}\n' > "$dir/config.yaml"
printf 'duration: 15\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.1, psi: 0}\n' > "$dir/scenario.yaml"
"$heli" sim --realtime --config "$dir/config.yaml" --scenario "$dir/scenario.yaml" --record "$dir/run" > "$dir/sim.log" 2>&1 &
sim=$!
cleanup() { kill "$sim" 2> /dev/null || true; wait "$sim" 2> /dev/null || true; tmux kill-session -t "$session" 2> /dev/null || true; }
trap cleanup EXIT
tmux new-session -d -s "$session" -x 120 -y 60 "$heli monitor --config $dir/config.yaml 2> $dir/monitor.err"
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
for legend in "pub: matched writers" "late: gaps longer than the writer's deadline" "latest: the newest sample"; do
  echo "$screen" | grep -q "$legend" || { echo "FAIL: no legend '$legend'"; status=1; }
done
echo "$screen" | grep -q "^ *xi_3=" || echo "$screen" | grep -qE "^ {20,}[a-z_0-9]+=" || { echo "FAIL: no folded row"; status=1; }
# The schedule's last entry is theta 0.1 from t = 2 s, in force once the run passed 2 s; before
# that, 0 is in force and 0.1 is next.
for _ in $(seq 1 100); do
  screen=$(tmux capture-pane -p -t "$session")
  echo "$screen" | grep -q "in force theta=0.1000 psi=0.0000 rad (the controller's)" && break
  echo "$screen" | grep -q "in force theta=0.0000 psi=0.0000 rad (the controller's); 2 received, next at t=2.00 s: theta=0.1000" ||
    echo "$screen" | grep -q "in force theta=0.1000" || { echo "$screen"; echo "FAIL: the set-point row is not the set-point in force"; status=1; break; }
  sleep 0.2
done
echo "$screen" | grep -q "in force theta=0.1000 psi=0.0000 rad (the controller's)" || { echo "FAIL: 0.1 never in force"; status=1; }
k1=$(echo "$screen" | grep -o "node controller: running.*now k=[0-9]*" | grep -o "k=[0-9]*$")
sleep 2
k2=$(tmux capture-pane -p -t "$session" | grep -o "node controller: running.*now k=[0-9]*" | grep -o "k=[0-9]*$")
[ -n "$k1" ] && [ "$k1" != "$k2" ] || { echo "FAIL: the controller's node line does not move on ($k1, $k2)"; status=1; }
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
