#!/bin/bash
# Loss against tracking: the two-step test in real time between two network namespaces (the
# plant alone on one), with faults.drop_percent = 0, 5, 10, 20, 30 and faults.delay_ms = 5 on
# every node; prints failsafe samples, samples flown on a command's plan and the tracking errors.
#   bench/lossy_link.sh build/app/heli [WORK]     (root: it creates network namespaces)
HELI=$(realpath "$1") WORK=${2:-/tmp/heli-lossy-bench}
here=$(dirname "$0")
for drop in 0 5 10 20 30; do
  CHECK=0 "$here/../tests/two_hosts.sh" "$HELI" "$WORK/$drop" lossy "$drop" 5 | grep '^mode\|FAIL'
done
