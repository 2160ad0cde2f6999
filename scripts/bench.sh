#!/usr/bin/env bash
# heli's speed figures in one table, from one Release build and one run on this machine:
#   ./scripts/bench.sh [--build-dir DIR]      (default ./build; the firmware in DIR/firmware)
# Each figure is one section below: a function that builds what it needs and prints its table
# rows. Add a figure by adding a section and its name to SECTIONS. These are measurements, not
# tests: nothing here fails on a slow machine (a benchmark that does not run does fail).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build"
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build="$(realpath -m "$2")"; shift 2 ;;
    -h|--help) sed -n 2,6p "$0"; exit 0 ;;
    *) echo "bench.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done
log="$build/bench.log"
mkdir -p "$build"
: > "$log"
run() { "$@" >> "$log" 2>&1 || { echo "bench.sh: '$*' failed, see $log" >&2; tail -20 "$log" >&2; exit 1; }; }

# "RATE WITHOUT MEDIAN P99 MAX" of bench/bare_chain's last summary in the log:
#   bare chain: N samples in S s (R samples/s[, W without their command]); round trip median M us, p99 P us, max X us
bare_chain_figures() {
  grep '^bare chain:' "$log" | tail -1 | awk '{
    for (i = 1; i <= NF; ++i) {
      if ($i ~ /^samples\/s/) { rate = $(i - 1); gsub(/[(]/, "", rate) }
      if ($(i + 1) == "without") without = $i
      if ($i == "median") median = $(i + 1)
      if ($i == "p99") p99 = $(i + 1)
      if ($i == "max") max = $(i + 1)
    }
    print rate + 0, without + 0, median + 0, p99 + 0, max + 0 }'
}

# "RATE MEDIAN P99" of heli sim's last lockstep flight in the log (the plant's summary):
#   finished: flew N samples in S s (R samples/s); measurement->command latency median M us, p99 P us
flight_figures() {
  local line
  line="$(grep '\[plant\] info: finished: flew' "$log" | tail -1)" || true
  [[ "$line" =~ \(([0-9]+)\ samples/s\).*median\ ([0-9]+)\ us,\ p99\ ([0-9]+)\ us ]] ||
    { echo "bench.sh: no rate and latency of heli sim's flight in $log" >&2; exit 1; }
  echo "${BASH_REMATCH[1]} ${BASH_REMATCH[2]} ${BASH_REMATCH[3]}"
}

# The median of each column of the lines of numbers on stdin (an odd count of lines).
column_medians() {
  awk '{ for (i = 1; i <= NF; ++i) v[i, NR] = $i; columns = NF }
       END {
         for (i = 1; i <= columns; ++i) {
           for (a = 1; a <= NR; ++a) s[a] = v[i, a]
           for (a = 2; a <= NR; ++a) for (b = a; b > 1 && s[b - 1] > s[b]; --b) { t = s[b]; s[b] = s[b - 1]; s[b - 1] = t }
           printf "%s%s", s[int((NR + 1) / 2)], i < columns ? " " : "\n"
         }
       }'
}

# Runs bench/bare_chain ARGS... while a recorder (heli monitor --record, as heli sim starts it)
# records its domain DOMAIN (the first argument): what heli's recorder adds to the bare hops.
bare_chain_recorded() {
  local dir="$build/bench_bare_recorded" heli="$build/app/heli" domain="$1"
  rm -rf "$dir"
  "$heli" monitor --record "$dir" --domain "$domain" --quiet >> "$log" 2>&1 &
  local recorder=$!
  sleep 2  # its readers matched, as heli sim waits for them
  local chain=0 recorded=0
  "$build/bench/bare_chain" "$@" >> "$log" 2>&1 || chain=$?
  kill -INT "$recorder"  # also when the chain failed: no recorder is left behind
  wait "$recorder" || recorded=$?
  [ "$chain" -eq 0 ] && [ "$recorded" -eq 0 ] ||
    { echo "bench.sh: the recorded bare chain (exit $chain) or its recorder (exit $recorded) failed, see $log" >&2; exit 1; }
}

# --- QP solve per set: bench/bench_mpc (Google Benchmark), each solve timed in file order -------
section_qp() {
  run cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=Release
  run cmake --build "$build" -j"$(nproc)" --target bench_mpc
  local json="$build/bench_qp.json"
  run "$build/bench/bench_mpc" --benchmark_filter='BM_QpSolve_' --benchmark_out="$json" \
      --benchmark_out_format=json
  for set in ClosedLoop Random; do
    awk -v name="BM_QpSolve_$set" -v set="$set" '
      /"name":/ { inside = index($0, "\"" name "\"") > 0 }
      inside && /"median_us":/ { gsub(/[,"]/, ""); median = $2 }
      inside && /"p99_us":/ { gsub(/[,"]/, ""); p99 = $2 }
      END { printf "| QP solve, %s set (host, double) | %.2f | %.2f | | us |\n",
                   set == "Random" ? "random" : "closed-loop", median, p99 }' "$json"
  done
}

# --- One MPC step on the Cortex-M4: QEMU mps2-an386 instruction counts (firmware/qemu) ---------
section_m4() {
  run cmake -S "$root/firmware" -B "$build/firmware" \
      -DCMAKE_TOOLCHAIN_FILE="$root/firmware/cmake/arm-none-eabi.cmake"
  run cmake --build "$build/firmware" -j"$(nproc)" --target heli_qemu_bench
  local out="$build/bench_m4.txt"
  run cmake --build "$build/firmware" --target qemu_bench
  sed -n '/^heli_qemu_bench/,/RESULT/p' "$log" > "$out"
  grep -q "RESULT: PASS" "$out" || { echo "bench.sh: the QEMU bench failed, see $log" >&2; exit 1; }
  awk '
    /^(closed_loop|random): / {
      split($0, f, /[ =]/)
      for (i = 1; i in f; ++i) { if (f[i] == "median") m = f[i + 1]; if (f[i] == "worst") w = f[i + 1] }
      printf "| MPC step on the Cortex-M4 (float), %s set | %d | | %d | instructions |\n",
             $1 == "random:" ? "random" : "closed-loop", m, w
    }
    /^stack used: / { printf "| Cortex-M4 stack used by the bench (of %d) | %d | | | bytes |\n", $5, $3 }' "$out"
}

# --- Real time: the loop's latency, plain and with DDS Security on, and its bare baseline ---------
# Two real-time flights of one step on the same build; the plant measures each
# measurement -> command round trip (3 hops, each encrypted and signed when secured). Then the
# bare 3-hop chain (bench/bare_chain) at the same 20 Hz and with the loop's best-effort delivery.
# Each lasts realtime_seconds: the p99 of a 20 s run (400 samples) is its 4th slowest, and it
# moved by 300 us between two runs of the same build on this machine class.
realtime_seconds=60
section_realtime() {
  run cmake --build "$build" -j"$(nproc)" --target heli bare_chain
  local work="$build/bench_security" heli="$build/app/heli"
  rm -rf "$work" && mkdir -p "$work"
  run "$heli" keys init "$work/keys"
  printf 'duration: %d\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.1, psi: 0}\n' "$realtime_seconds" > "$work/step.yaml"
  printf 'dds: {domain: 150}\n' > "$work/plain.yaml"
  printf 'dds: {domain: 151, security: {dir: %s}}\n' "$work/keys" > "$work/secured.yaml"
  for kind in plain secured; do
    # A machine too busy for the loop's 200 ms timeouts flies part of the run in failsafe (exit
    # 16): a slow machine, which the row says, not a failed benchmark.
    local code=0
    "$heli" sim --realtime --config "$work/$kind.yaml" --scenario "$work/step.yaml" --record "$work/$kind" >> "$log" 2>&1 ||
      code=$?
    [ "$code" -eq 0 ] || [ "$code" -eq 16 ] || { echo "bench.sh: the $kind real-time flight exited $code, see $log" >&2; exit 1; }
    grep 'measurement -> command at the plant' "$log" | tail -1 | awk -v kind="$kind" -v code="$code" '{
      for (i = 1; i <= NF; ++i) { if ($i == "median") m = $(i + 1); if ($i == "p99") p = $(i + 1); if ($i == "max") x = $(i + 1) }
      printf "| measurement -> command in real time, %s (3 hops)%s | %d | %d | %d | us |\n",
             kind == "plain" ? "unsecured" : "DDS Security (AES-GCM, signed)",
             code == 16 ? " (part flown in failsafe: the machine was too busy)" : "", m, p, x }'
  done
  for recorded in no yes; do
    local samples=$((realtime_seconds * 20 + 1))
    if [ "$recorded" = yes ]; then bare_chain_recorded 153 "$samples" best_effort 0.05; else run "$build/bench/bare_chain" 152 "$samples" best_effort 0.05; fi
    bare_chain_figures | awk -v recorded="$recorded" '{
      printf "| measurement -> command in real time, bare 3-hop Fast DDS chain at 20 Hz%s%s | %d | %d | %d | us |\n",
             recorded == "yes" ? ", recorded by heli monitor" : "", ($2 > 0 ? " (" $2 " samples without their command)" : ""), $3, $4, $5 }'
  done
}

# --- Lockstep: heli sim (recorder on) against its baseline, the bare 3-hop chain, in one run -----
# The bare chain (bench/bare_chain) passes heli's samples through 3 processes with heli's QoS and
# transport and does nothing else: what heli's nodes add is the difference. A default flight
# takes a quarter of a second, where one stall of this machine moves its rate by several per
# cent: each figure is the median of lockstep_rounds rounds of one flight of each of the three.
lockstep_rounds=5
section_lockstep() {
  run cmake --build "$build" -j"$(nproc)" --target heli bare_chain
  local work="$build/bench_lockstep" heli="$build/app/heli"
  rm -rf "$work" && mkdir -p "$work"
  printf 'dds: {domain: 174}\n' > "$work/lockstep.yaml"
  local flights="" bare="" chain_recorded=""
  for _ in $(seq "$lockstep_rounds"); do
    run "$heli" sim --config "$work/lockstep.yaml" --no-plot --record "$work/run" --overwrite
    flights+="$(flight_figures)"$'\n'
    run "$build/bench/bare_chain" 175 1201 reliable
    bare+="$(bare_chain_figures)"$'\n'
    bare_chain_recorded 180 1201 reliable
    chain_recorded+="$(bare_chain_figures)"$'\n'
  done
  printf '%s' "$flights" | column_medians |
    awk '{ printf "| lockstep, heli sim with its recorder | %d | | | samples/s |\n", $1
           printf "| lockstep round trip, heli sim (measurement -> command) | %d | %d | | us |\n", $2, $3 }'
  printf '%s' "$bare" | column_medians |
    awk '{ printf "| lockstep, bare 3-hop Fast DDS chain | %d | | | samples/s |\n", $1
           printf "| lockstep round trip, bare chain | %d | %d | %d | us |\n", $3, $4, $5 }'
  printf '%s' "$chain_recorded" | column_medians |
    awk '{ printf "| lockstep, bare 3-hop Fast DDS chain, recorded by heli monitor | %d | | | samples/s |\n", $1 }'
}

# --- One Bullet physics step of the plant: clear of the pitch stops and on a stop -------------
# bench/bench_plant (Google Benchmark). A lockstep sample is 50 such steps at the default 1 ms.
section_plant() {
  run cmake --build "$build" -j"$(nproc)" --target bench_plant
  local json="$build/bench_plant.json"
  run "$build/bench/bench_plant" --benchmark_out="$json" --benchmark_out_format=json
  awk '
    /"name":/ { clear = index($0, "ClearOfTheStops") > 0; stop = index($0, "OnTheUpperStop") > 0 }
    /"cpu_time":/ { gsub(/[,"]/, ""); t = $2 / 1000
      if (clear) printf "| Bullet step clear of the pitch stops (the multibody stepped directly) | %.2f | | | us |\n", t
      if (stop) printf "| Bullet step on a pitch stop (Bullet world and joint limit) | %.2f | | | us |\n", t }' "$json"
}

# --- Heap allocations per sample of each node, in a lockstep flight (bench/alloc_count) ---------
# Two flights of the two-step test, 5 s and 60 s, each process counted by an LD_PRELOAD counter:
# the difference over the 1100 samples between them is what a sample costs, start-up excluded.
section_allocations() {
  run cmake --build "$build" -j"$(nproc)" --target heli alloc_count
  local work="$build/bench_allocations" heli="$build/app/heli"
  rm -rf "$work" && mkdir -p "$work"
  printf 'dds: {domain: 178}\n' > "$work/config.yaml"
  for duration in 5 60; do
    printf 'duration: %d\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.2, psi: 0}\n' "$duration" \
      > "$work/$duration.yaml"
    HELI_ALLOC_LOG="$work/$duration.txt" LD_PRELOAD="$build/bench/alloc_count.so" \
      run "$heli" sim --config "$work/config.yaml" --scenario "$work/$duration.yaml" --no-plot --record "$work/run$duration"
  done
  # "PID COUNT EXE SUBCOMMAND ...": one line per process. The loop's nodes and the recorder; the
  # launcher's count grows with the samples too, but from reading the recording after the flight.
  awk '
    { node = $4 == "monitor" ? "recorder" : $4 }
    FILENAME ~ /\/5\.txt$/ { short[node] = $2; next }
    { long[node] = $2 }
    END {
      split("plant|estimator|controller|recorder", order, "|")
      for (i = 1; i <= 4; ++i) {
        node = order[i]
        if (!(node in short) || !(node in long)) { printf "bench.sh: no allocation count of the %s\n", node > "/dev/stderr"; exit 1 }
        printf "| heap allocations per lockstep sample, %s | %.1f | | | allocations |\n", node, (long[node] - short[node]) / 1100
      }
    }' "$work/5.txt" "$work/60.txt"
}

# --- Peak memory of each node: a lockstep flight longer than every writer's history -------------
# Loop writers allocate their 8 192 samples (topics::kLoopWriterDepth) at start-up; 1 000 s is
# 20 001 samples, so what else grows with a flight shows too. heli sim prints each node's VmHWM.
section_memory() {
  run cmake --build "$build" -j"$(nproc)" --target heli
  local work="$build/bench_memory" heli="$build/app/heli"
  rm -rf "$work" && mkdir -p "$work"
  printf 'dds: {domain: 179}\n' > "$work/config.yaml"
  printf 'duration: 1000\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 2, theta: 0.2, psi: 0}\n  - {t: 500, theta: 0, psi: 0.3}\n' \
    > "$work/long.yaml"
  run "$heli" sim --config "$work/config.yaml" --scenario "$work/long.yaml" --no-plot --record "$work/run"
  grep '^peak memory' "$log" | tail -1 | sed 's/^[^:]*: //' | tr ',' '\n' |
    awk '{ printf "| peak memory (RSS) over 20 001 lockstep samples, %s | | | %.1f | MiB |\n", $1, $2 }'
}

SECTIONS="qp m4 realtime lockstep plant allocations memory"

cpu="$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ *//')"
commit="$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)"
echo "heli $commit, $(date -u '+%Y-%m-%d %H:%M UTC'), $cpu ($(nproc) cores), $(uname -sr)"
echo
echo "| figure | median | p99 | max / worst | unit |"
echo "|---|---|---|---|---|"
for s in $SECTIONS; do "section_$s"; done
