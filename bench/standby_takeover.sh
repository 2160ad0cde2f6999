#!/usr/bin/env bash
# Hot-standby takeovers, measured: one real-time run of `heli sim --standby` in which the primary
# controller is killed (then restarted after 1 s) or frozen (for 0.3 s) N times at pseudo-random
# times.
# Prints each takeover (the primary's last command that reached the plant to the standby's first
# taken one, in rig time) with their median and maximum, and the failsafe samples (must be 0).
# Usage: bench/standby_takeover.sh [HELI] [N]   (default build/app/heli, 20)
set -euo pipefail
heli=${1:-build/app/heli}
n=${2:-20}
dir=$(mktemp -d /tmp/heli-takeover-XXXXXX)
faults=()
t=2
seed=7
for ((i = 0; i < n; ++i)); do
  seed=$(( (seed * 1103515245 + 12345) % 2147483648 ))
  jitter=$(( seed % 1000 ))                       # ms
  at=$(printf '%d.%03d' "$t" "$jitter")
  if (( i % 2 == 0 )); then
    faults+=(--fault "controller:kill@$at" --fault "controller:restart@$(printf '%d.%03d' "$((t + 1))" "$jitter")")
  else  # frozen for 0.3 s: shorter than the launcher's heartbeat lease, which would end the run
    faults+=(--fault "controller:stop@$at" --fault "controller:cont@$(printf '%d.%03d' "$t" "$((jitter))" | awk '{printf "%.3f", $1 + 0.3}')")
  fi
  t=$((t + 3))
done
duration=$((t + 2))
printf 'duration: %d\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 1, theta: 0.2, psi: 0.1}\n' "$duration" > "$dir/scenario.yaml"
printf 'dds: {domain: 97}\n' > "$dir/config.yaml"
"$heli" sim --realtime --standby --config "$dir/config.yaml" --scenario "$dir/scenario.yaml" --record "$dir/run" \
  "${faults[@]}" > "$dir/sim.out" 2> "$dir/sim.err" || echo "heli sim exited $? (see $dir/sim.err)"
awk -F, '
  NR == 1 { for (i = 1; i <= NF; ++i) col[$i] = i; next }
  {
    by = $col["controller"]; t = $col["stamp"]; arrived = $col["command_latency"] >= 0
    failsafe += $col["failsafe"]
    if (by == 1 && arrived) last = t
    if (by == 2 && prev == 1 && last != "") printf "%.0f\n", (t - last) * 1000
    prev = by
  }
  END { printf "failsafe %d\n", failsafe > "/dev/stderr" }' "$dir/run/plant_truth.csv" 2> "$dir/failsafe.txt" | sort -n > "$dir/takeovers.txt"
count=$(wc -l < "$dir/takeovers.txt")
if [ "$count" -eq 0 ]; then echo "no takeover (see $dir)"; exit 1; fi
echo "takeovers (ms of rig time): $(tr '\n' ' ' < "$dir/takeovers.txt")"
echo "$count takeovers: median $(sed -n "$(( (count + 1) / 2 ))p" "$dir/takeovers.txt") ms, max $(tail -1 "$dir/takeovers.txt") ms; $(cat "$dir/failsafe.txt") samples"
echo "run: $dir"
