#!/usr/bin/env bash
# End-to-end check of `heli bridge` with the real Foxglove client: serves DOMAIN on PORT, checks
# that a second bridge on the same port fails clearly and which browser origins are admitted,
# then connects check_bridge.mjs (from DIR, where npm installed its dependencies), flies a short
# real-time simulation for it, and stops everything. Exit status: the check's, or 1 if the bridge
# did not stop cleanly on SIGINT.
#
#   run_bridge_check.sh HELI DIR PORT DOMAIN
set -uo pipefail
heli=$1 dir=$2 port=$3 domain=$4
work=$dir/run-$domain
rm -rf "$work" && mkdir -p "$work"
printf 'dds: {domain: %s}\n' "$domain" > "$work/config.yaml"
printf 'duration: 12\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.1, psi: 0}\n' > "$work/scenario.yaml"

sim_pid="" bridge_pid=""
cleanup() {
  for pid in $bridge_pid $sim_pid; do kill -INT "$pid" 2>/dev/null; done
  for pid in $bridge_pid $sim_pid; do wait "$pid" 2>/dev/null; done
}
trap cleanup EXIT

"$heli" bridge --port "$port" --domain "$domain" > "$work/bridge.log" 2>&1 &
bridge_pid=$!

# Wait until the bridge listens.
for _ in $(seq 100); do
  (exec 3<>"/dev/tcp/127.0.0.1/$port") 2>/dev/null && break
  kill -0 "$bridge_pid" 2>/dev/null || break
  sleep 0.1
done

status=0
# A second bridge on the same port: a clear error, not a hang.
if "$heli" bridge --port "$port" --domain "$domain" > "$work/second.log" 2>&1; then
  echo "FAIL: a second bridge on port $port started"; status=1
elif ! grep -q "cannot listen on 127.0.0.1:$port: Address already in use" "$work/second.log"; then
  echo "FAIL: the second bridge's error does not say the port is in use:"; cat "$work/second.log"; status=1
fi

# Browser pages: local origins are admitted, any other is refused (HTTP 403) unless allowed.
origin() { (cd "$dir" && node check_origin.mjs "ws://127.0.0.1:$1" "$2" "$3") || status=1; }
origin "$port" "http://localhost:3000" accept
origin "$port" "http://127.0.0.1" accept
origin "$port" "file://" accept
origin "$port" "https://app.foxglove.dev" refuse
origin "$port" "http://localhost.evil.example" refuse
grep -q "refused .*Origin 'https://app.foxglove.dev' is not local" "$work/bridge.log" \
  || { echo "FAIL: the bridge did not log the refused origin"; status=1; }
"$heli" bridge --port $((port + 1)) --domain "$domain" --allow-origin https://app.foxglove.dev > "$work/allow.log" 2>&1 &
allow_pid=$!
for _ in $(seq 100); do (exec 3<>"/dev/tcp/127.0.0.1/$((port + 1))") 2>/dev/null && break; sleep 0.1; done
origin $((port + 1)) "https://app.foxglove.dev" accept
origin $((port + 1)) "https://other.example" refuse
kill -INT $allow_pid; wait $allow_pid

# The client first, then the flight: on a busy machine node takes seconds to start, and a flight
# started beside the checks above was over before the client subscribed.
connected() { grep -c "client .* connected" "$work/bridge.log"; }
before=$(connected)
(cd "$dir" && node check_bridge.mjs "ws://127.0.0.1:$port" 3) &
check_pid=$!
for _ in $(seq 300); do [ "$(connected)" -gt "$before" ] && break; kill -0 $check_pid 2>/dev/null || break; sleep 0.1; done
"$heli" sim --realtime --config "$work/config.yaml" --scenario "$work/scenario.yaml" --record "$work/run" \
  > "$work/sim.log" 2>&1 &
sim_pid=$!
wait $check_pid
check=$?
[ $check -eq 0 ] || status=$check

kill -INT "$bridge_pid"
wait "$bridge_pid"; bridge_status=$?
bridge_pid=""
if [ $bridge_status -ne 0 ]; then
  echo "FAIL: heli bridge exited $bridge_status on SIGINT"; [ $status -ne 0 ] || status=1
fi
kill -INT "$sim_pid" 2>/dev/null; wait "$sim_pid" 2>/dev/null; sim_pid=""
echo "--- bridge log"; cat "$work/bridge.log"
[ $status -eq 0 ] || { echo "--- sim log"; tail -20 "$work/sim.log"; }
exit $status
