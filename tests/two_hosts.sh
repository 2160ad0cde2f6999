#!/bin/bash
# Two hosts: network namespaces A and B joined by a veth pair (10.77.0.1 <-> 10.77.0.2), the plant
# alone on A, estimator, controller, set-points and recorder on B, each node started by hand with
# `ip netns exec`, as README "Across hosts" shows. Needs root.
#   two_hosts.sh HELI WORK multicast   lockstep, multicast discovery (a multicast route on each side)
#   two_hosts.sh HELI WORK server      lockstep, no multicast route: first shown to fail without a
#                                      discovery server, then flown through `fastdds discovery` on A
#   two_hosts.sh HELI WORK lossy [DROP DELAY]  real time, faults.drop_percent DROP (10) and
#                                      faults.delay_ms DELAY (5) on every node; prints the tracking
#                                      error and failsafe samples (bench/lossy_link.sh)
# Checks: every node exits 0, no sample flown in failsafe, every set-point of the two-step test
# reached (|error| at the end of its step below 0.01 rad, 0.05 on the lossy link).
set -u
HELI=$1 WORK=$2 MODE=$3 DROP=${4:-10} DELAY=${5:-5}
A=heli-a-$$ B=heli-b-$$
rm -rf "$WORK" && mkdir -p "$WORK" && cd "$WORK" || exit 1
fail() { echo "FAIL: $*"; exit 1; }
pids=()
cleanup() {
  # Their children too: `fastdds discovery` is a wrapper that runs the server as its child.
  for p in "${pids[@]}"; do pkill -P "$p" 2>/dev/null; kill "$p" 2>/dev/null; done
  wait 2>/dev/null
  ip netns del "$A" 2>/dev/null; ip netns del "$B" 2>/dev/null
}
trap cleanup EXIT

ip netns add "$A" && ip netns add "$B" || fail "cannot create network namespaces (root needed)"
ip link add veth-a netns "$A" type veth peer name veth-b netns "$B" || fail "cannot create the veth pair"
ip -n "$A" addr add 10.77.0.1/24 dev veth-a && ip -n "$B" addr add 10.77.0.2/24 dev veth-b
for ns in "$A" "$B"; do ip -n "$ns" link set lo up; done
ip -n "$A" link set veth-a up && ip -n "$B" link set veth-b up
on() { local ns=$1; shift; ip netns exec "$ns" "$@"; }
# In the background: `ip netns exec` execs the command, so $! is the node's own pid (a function
# in the background is a subshell, whose kill left the node running after the test).
on_bg() { local ns=$1; shift; exec ip netns exec "$ns" "$@"; }

# Host A's and host B's config (README "Across hosts").
config() {  # FILE ADDRESS EXTRA
  printf 'dds:\n  domain: 7\n  interfaces: [%s]\n%s\n' "$2" "$3" > "$1"
}
case $MODE in
  multicast)
    for ns in "$A" "$B"; do ip -n "$ns" route add 224.0.0.0/4 dev "veth-${ns:5:1}"; done
    extra='  loop_delivery: reliable\n'
    ;;
  server)
    extra='  loop_delivery: reliable\n'
    ;;
  lossy)
    for ns in "$A" "$B"; do ip -n "$ns" route add 224.0.0.0/4 dev "veth-${ns:5:1}"; done
    # 10 % per hop leaves a quarter of the samples without a command (measurement, estimate and
    # command each lost 1 in 10): 4 in a row, the default 0.2 s timeout, come several times a
    # minute. The plant flies the MPC's plan through them, so the timeout can be 0.5 s
    # (10 samples in a row without one: 0.27^10, about once in 400 minutes of flight).
    extra="faults: {drop_percent: $DROP, delay_ms: $DELAY}\ntimeouts: {command: 0.5, estimate: 0.5}\n"
    ;;
  *) fail "mode $MODE" ;;
esac
config a.yaml 10.77.0.1 "$(printf "$extra")"
config b.yaml 10.77.0.2 "$(printf "$extra")"
plant_mode=--lockstep
[ "$MODE" = lossy ] && plant_mode=--realtime

start_b_loop() {  # the estimator and the MPC on host B
  on_bg "$B" "$HELI" estimator --config b.yaml > estimator.log 2>&1 & pids+=($!); est=$!
  on_bg "$B" "$HELI" controller --config b.yaml --wait-setpoints > controller.log 2>&1 & pids+=($!); ctl=$!
}

if [ "$MODE" = server ]; then
  # Without the server nothing crosses: no multicast route, no peers. The plant gives up (exit 1).
  start_b_loop
  on "$A" "$HELI" plant --config a.yaml --lockstep --wait-for estimator,controller > plant-alone.log 2>&1
  code=$?
  kill "$est" "$ctl" 2>/dev/null; wait "$est" "$ctl" 2>/dev/null
  [ $code = 1 ] || fail "without a discovery server the plant should not find its peers (exit $code)"
  grep -q "peers not ready" plant-alone.log || fail "plant-alone.log does not say its peers were not ready"
  echo "without the discovery server: the plant found no peers (exit 1), as expected"
  on_bg "$A" fastdds discovery -i 0 -p 11900 > server.log 2>&1 & pids+=($!)
  for f in a.yaml b.yaml; do printf "  discovery_server: '10.77.0.1:11900'\n" >> $f; done
fi

start_b_loop
on_bg "$B" "$HELI" scenario --config b.yaml > scenario.log 2>&1 & pids+=($!); scen=$!
on "$B" "$HELI" monitor --config b.yaml --record run --until-finished --quiet \
  --wait-for-topics measurement,state_estimate,actuator_command,controller_status,plant_truth > recorder.log 2>&1 & pids+=($!); rec=$!
on "$A" "$HELI" plant --config a.yaml $plant_mode --wait-for estimator,controller,setpoints,recorder > plant.log 2>&1
plant_code=$?
for p in "$est" "$ctl" "$rec"; do wait "$p"; c=$?; [ $c = 0 ] || { tail -5 *.log; fail "a node on B exited $c"; }; done
kill "$scen"
[ $plant_code = 0 ] || { tail -20 plant.log; fail "plant exited $plant_code"; }

truth=run/plant_truth.csv measured=run/measurement.csv
[ -s "$truth" ] && [ -s "$measured" ] || fail "no recording"
col() { head -1 "$1" | tr ',' '\n' | grep -nx "$2" | cut -d: -f1; }
failsafe=$(awk -F, -v c="$(col $truth failsafe)" 'NR > 1 && $c != 0 { n++ } END { print n + 0 }' "$truth")
samples=$(($(wc -l < "$truth") - 1))
# |theta - 0.2| at 16.95 s, |theta| at 31.95 s, |psi - 0.3| at 46.95 s, |psi| at 60 s; and the
# largest |error| over the last 5 s of each step.
errors=$(awk -F, -v s="$(col $measured stamp)" -v th="$(col $measured theta)" -v ps="$(col $measured psi)" '
  function abs(x) { return x < 0 ? -x : x }
  NR > 1 {
    t = $s; e1 = abs($th - (t >= 2 && t < 17 ? 0.2 : 0)); e2 = abs($ps - (t >= 32 && t < 47 ? 0.3 : 0))
    if (t <= 16.95) end1 = abs($th - 0.2); if (t <= 31.95) end2 = abs($th)
    if (t <= 46.95) end3 = abs($ps - 0.3); end4 = abs($ps)
    if ((t > 12 && t < 17) || (t > 27 && t < 32) || (t > 42 && t < 47) || t > 55) worst = e1 > worst ? e1 : worst
    if ((t > 12 && t < 17) || (t > 27 && t < 32) || (t > 42 && t < 47) || t > 55) worst = e2 > worst ? e2 : worst
  }
  END { printf "%.4f %.4f %.4f %.4f %.4f\n", end1, end2, end3, end4, worst }' "$measured")
planned=$(grep -o '[0-9]* samples flown on a command.s plan' plant.log | cut -d' ' -f1)
echo "mode $MODE drop ${DROP} % delay ${DELAY} ms: samples $samples, failsafe samples $failsafe, planned samples ${planned:-0}," \
     "errors at the step ends $(echo $errors | cut -d' ' -f1-4) rad, worst settled error $(echo $errors | cut -d' ' -f5) rad"
[ "${CHECK:-1}" = 1 ] || exit 0
[ "$failsafe" = 0 ] || fail "$failsafe samples flown in failsafe"
# Reached: within 0.01 rad at the end of each step; on the lossy link 0.05 rad. A plan flown open
# loop carries the MPC's reaction to the estimate it was made from, and at rest that estimate's
# velocity is mostly the encoder's quantization (one count, 0.0015 rad, in 0.05 s): two lost
# commands in a row once flew Vm_p from 27.1 to 29.3 % with pitch at rest, a drift to 0.041 rad
# that the paper's gentle tuning takes seconds to remove (seen at 31.95 s: 0.017, 0.034, 0.041 rad).
tol=0.01
[ "$MODE" = lossy ] && tol=0.05
for e in $(echo $errors | cut -d' ' -f1-4); do
  awk -v e="$e" -v tol="$tol" 'BEGIN { exit !(e < tol) }' || fail "a set-point was not reached: errors $errors (tolerance $tol rad)"
done
echo PASS
