#!/bin/sh
# The README's discovery-server route: with dds.discovery_server set, every node of `heli sim`
# discovers through `fastdds discovery` and the two-step test flies; without the server running,
# the nodes find no peer (no multicast fallback) and the run fails to start.
#   discovery_server_test.sh HELI WORKDIR
set -eu
heli=$1
work=$2
rm -rf "$work" && mkdir -p "$work" && cd "$work"
printf "dds: {domain: 89, discovery_server: '127.0.0.1:11811'}\n" > config.yaml

if timeout 120 "$heli" sim --config config.yaml --record run-alone > alone.log 2>&1; then
  echo "FAIL: the run flew without a discovery server"; exit 1
fi
# Whichever node started first gives up first (each waits 30 s), and names what it never found:
# the plant, the estimator, the controller or the recorder.
grep -qE "peers not ready within 30 s.*not ready: estimator \(never seen\), controller \(never seen\)|\[estimator\] error: no plant and controller within 30 s|\[controller\] error: not ready within 30 s \(estimate writers 0|\[recorder\] error: not every topic had a writer within 30 s: heli/measurement \(no writer discovered\)" alone.log ||
  { echo "FAIL: no 'peers not ready' naming the unseen peers without the server"; tail -20 alone.log; exit 1; }

fastdds discovery -i 0 -l 127.0.0.1 -p 11811 > server.log 2>&1 &
server=$!
# `fastdds discovery` is a wrapper that runs the server as its child: stop both, or the server
# outlives the test (and a later run of it would find a server where it expects none).
trap 'pkill -P $server 2>/dev/null; kill $server 2>/dev/null || true' EXIT
sleep 1
timeout 120 "$heli" sim --config config.yaml --record run > sim.log 2>&1 || { echo "FAIL: heli sim exit $?"; tail -30 sim.log; exit 1; }
rows=$(($(wc -l < run/plant_truth.csv) - 1))
[ "$rows" -eq 1201 ] || { echo "FAIL: plant_truth.csv has $rows rows, not 1201"; exit 1; }
grep -q "failsafe samples 0" sim.log || { echo "FAIL: samples flown in failsafe"; exit 1; }
echo "PASS: no peers without the server; 1201 samples through it"
