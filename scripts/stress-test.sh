#!/usr/bin/env bash
# Runs the whole suite N times (default 5) with `ctest -j2` beside two CPU-heavy processes that
# it starts and stops itself: the suite must pass on a busy machine, every run of it. Stops at the
# first failing run and says which one; the hogs are killed on any exit (trap).
#   scripts/stress-test.sh [N] [extra ctest arguments, e.g. -R EndToEnd]
# It builds first (scripts/build.sh), like scripts/test.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
shift || true
[[ $runs =~ ^[1-9][0-9]*$ ]] || { echo "usage: $0 [N >= 1] [ctest arguments]" >&2; exit 2; }

./scripts/build.sh

hogs=()
stop_hogs() {
  for p in "${hogs[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${hogs[@]}"; do wait "$p" 2>/dev/null || true; done
  hogs=()
}
trap stop_hogs EXIT INT TERM
for _ in 1 2; do
  bash -c 'while :; do :; done' &
  hogs+=($!)
done
echo "stress-test: two CPU hogs (pids ${hogs[*]}), $runs run(s) of the suite with ctest -j2"

for run in $(seq "$runs"); do
  started=$(date +%s)
  if ! ctest --test-dir build -j2 --output-on-failure "$@"; then
    echo "stress-test: run $run of $runs FAILED" >&2
    exit 1
  fi
  echo "stress-test: run $run of $runs passed in $(($(date +%s) - started)) s"
done
echo "stress-test: all $runs runs passed beside two CPU hogs"
