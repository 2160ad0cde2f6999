#!/usr/bin/env bash
# The MCAP recording and replay checked with third-party readers (tests/js/check_mcap.mjs on
# @mcap/core and @foxglove/omgidl-serialization). One mode per ctest:
#   mcap_tests.sh setup  SRC_JS_DIR JS_DIR                     copy tests/js, npm install (fixture)
#   mcap_tests.sh sim    HELI JS_DIR WORK DOMAIN               heli sim --record; MCAP against the CSVs
#   mcap_tests.sh replay HELI JS_DIR WORK DOMAIN               heli replay into a recorder; against the CSVs
#   mcap_tests.sh live   HELI JS_DIR WORK DOMAIN KILL|INT      a recorder of a real-time loop, killed
#                                                              (SIGKILL: every complete chunk readable,
#                                                              every sample up to 1 s before the kill)
#                                                              or interrupted (SIGINT: a complete file)
#   mcap_tests.sh killed-recorder HELI JS_DIR WORK DOMAIN      heli sim --fault recorder:kill@6: exit 17,
#                                                              CSVs and MCAP hold t <= 5 s without a gap
set -euo pipefail

mode=$1
shift

if [[ $mode == setup ]]; then
  src=$1 js=$2
  rm -rf "$js"
  mkdir -p "$js"
  cp "$src/package.json" "$src/check_mcap.mjs" "$js/"
  cd "$js"
  npm install --no-audit --no-fund
  exit 0
fi

heli=$1 js=$2 work=$3 domain=$4
rm -rf "$work"
mkdir -p "$work"
printf 'dds: {domain: %s}\n' "$domain" >"$work/config.yaml"
check() { node "$js/check_mcap.mjs" "$@"; }

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  sleep 0.5
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

case $mode in
  sim)
    "$heli" sim --config "$work/config.yaml" --record "$work/run" >"$work/sim.log" 2>&1 || {
      cat "$work/sim.log"
      exit 1
    }
    check "$work/run/run.mcap" "$work/run" --attachment scenario.yaml
    "$heli" check "$work/run" || exit 1
    # The run's time as log time (--log-time sim): log_time = stamp.
    "$heli" sim --config "$work/config.yaml" --record "$work/sim_time" --log-time sim >"$work/sim_time.log" 2>&1 || {
      cat "$work/sim_time.log"
      exit 1
    }
    check "$work/sim_time/run.mcap" "$work/sim_time" --attachment scenario.yaml
    # Cut in the middle of a record, as a killed writer might leave it: the stream reader still
    # reads every complete chunk, and what it reads matches the CSVs.
    size=$(stat -c %s "$work/run/run.mcap")
    head -c $((size * 2 / 3)) "$work/run/run.mcap" >"$work/cut.mcap"
    check "$work/cut.mcap" "$work/run" --stream --min-chunks 1
    ;;

  replay)
    "$heli" sim --config "$work/config.yaml" --record "$work/run" >"$work/sim.log" 2>&1 || {
      cat "$work/sim.log"
      exit 1
    }
    "$heli" check "$work/run" || exit 1
    # A recorder of the replay, then the recording as fast as possible (replay waits until the
    # recorder's readers have matched), then the recorder stopped (what was acknowledged is in it).
    "$heli" monitor --config "$work/config.yaml" --record "$work/replayed.mcap" --quiet 2>"$work/recorder.log" &
    recorder=$!
    pids+=("$recorder")
    "$heli" replay "$work/run/run.mcap" --config "$work/config.yaml" --rate 0 2>"$work/replay.log" || {
      echo "replay: exit code $?"
      cat "$work/replay.log"
      exit 1
    }
    cat "$work/replay.log"
    # It reports what the readers acknowledged: every message of the file.
    total=$(grep -o "delivered [0-9]* of [0-9]*" "$work/replay.log")
    [[ $(echo "$total" | awk '{print $2}') == $(echo "$total" | awk '{print $4}') ]] || { echo "not all delivered: $total"; exit 1; }
    kill -INT "$recorder"
    wait "$recorder"
    cat "$work/recorder.log"
    # What was replayed is what was recorded: the replay's recording against the first run's CSVs.
    check "$work/replayed.mcap" "$work/run"
    # Bad input: exit code 2 with a message.
    set +e
    "$heli" replay "$work/missing.mcap" --config "$work/config.yaml" 2>"$work/missing.log"
    rc=$?
    set -e
    [[ $rc == 2 ]] || { echo "replay of a missing file: exit code $rc, expected 2"; exit 1; }
    grep -q "cannot open" "$work/missing.log" || { cat "$work/missing.log"; exit 1; }
    echo "not an mcap" >"$work/bad.mcap"
    set +e
    "$heli" replay "$work/bad.mcap" --config "$work/config.yaml" 2>"$work/bad.log"
    rc=$?
    set -e
    [[ $rc == 2 ]] || { echo "replay of an invalid file: exit code $rc, expected 2"; exit 1; }
    grep -q "not an MCAP file" "$work/bad.log" || { cat "$work/bad.log"; exit 1; }
    # Nobody listening (domain 112 of this test alone): nothing is published, and the exit code
    # and the message say so.
    printf 'dds: {domain: 112}\n' >"$work/nobody.yaml"
    set +e
    "$heli" replay "$work/run/run.mcap" --config "$work/nobody.yaml" --reader-timeout 2 2>"$work/nobody.log"
    rc=$?
    set -e
    [[ $rc == 3 ]] || { cat "$work/nobody.log"; echo "replay with no reader: exit code $rc, expected 3"; exit 1; }
    grep -q "0 reader(s) matched within 2 s" "$work/nobody.log" || { cat "$work/nobody.log"; exit 1; }
    # A truncated file replays what is complete (to a monitor: replay needs a reader).
    "$heli" monitor --config "$work/config.yaml" --quiet 2>"$work/monitor.log" &
    pids+=($!)
    head -c 300000 "$work/run/run.mcap" >"$work/truncated.mcap"
    "$heli" replay "$work/truncated.mcap" --config "$work/config.yaml" --rate 0 2>"$work/truncated.log" || {
      echo "replay of a truncated file: exit code $?"
      cat "$work/truncated.log"
      exit 1
    }
    grep -q "truncated" "$work/truncated.log" || { cat "$work/truncated.log"; exit 1; }
    cat "$work/truncated.log"
    ;;

  live)
    signal=$5
    cfg=(--config "$work/config.yaml")
    "$heli" estimator "${cfg[@]}" 2>"$work/estimator.log" &
    pids+=($!)
    "$heli" controller "${cfg[@]}" 2>"$work/controller.log" &
    pids+=($!)
    "$heli" monitor "${cfg[@]}" --record "$work/live.mcap" --quiet 2>"$work/recorder.log" &
    recorder=$!
    pids+=("$recorder")
    "$heli" plant "${cfg[@]}" --realtime --duration 10 2>"$work/plant.log" &
    pids+=($!)
    # ~3 s of the loop at 20 Hz (after the start-up handshake), then the recorder goes.
    for _ in $(seq 100); do
      grep -q "running" "$work/plant.log" 2>/dev/null && break
      sleep 0.1
    done
    sleep 3
    kill "-$signal" "$recorder"
    set +e
    wait "$recorder"
    rc=$?
    set -e
    cat "$work/recorder.log"
    echo "recorder exit code $rc after SIG$signal; $(stat -c %s "$work/live.mcap") bytes"
    if [[ $signal == KILL ]]; then
      check "$work/live.mcap" --stream --min-chunks 4 --min-messages 100 --covers 2
    else
      [[ $rc == 0 ]] || { echo "recorder exit code $rc after SIGINT"; exit 1; }
      check "$work/live.mcap" --min-chunks 4 --min-messages 100
    fi
    ;;

  killed-recorder)
    # A real-time run whose recorder is killed (SIGKILL) at t = 6 s: the launcher fails the run with
    # 17 and names the missing samples; what the recorder wrote holds every sample up to t = 5 s.
    printf 'duration: 9\nsetpoints:\n  - {t: 0, theta: 0, psi: 0}\n  - {t: 1, theta: 0.1, psi: 0.1}\n' >"$work/scenario.yaml"
    set +e
    "$heli" sim --realtime --config "$work/config.yaml" --scenario "$work/scenario.yaml" --record "$work/run" \
      --fault recorder:kill@6 >"$work/sim.log" 2>&1
    rc=$?
    set -e
    [[ $rc == 17 ]] || { cat "$work/sim.log"; echo "heli sim: exit code $rc, expected 17 (incomplete recording)"; exit 1; }
    grep -q "the recording of heli/measurement misses" "$work/sim.log" || { cat "$work/sim.log"; exit 1; }
    for topic in measurement state_estimate actuator_command controller_status plant_truth; do
      awk -F, -v need=100 'NR == 1 { for (i = 1; i <= NF; ++i) if ($i == "k") c = i; next }
        { if ($c != NR - 2) bad = 1; last = $c }
        END { if (bad || last < need) { print FILENAME ": not k = 0.." need " without a gap (last k " last ")"; exit 1 } }' \
        "$work/run/$topic.csv"
    done
    check "$work/run/run.mcap" --stream --covers 5
    ;;

  *)
    echo "unknown mode $mode" >&2
    exit 2
    ;;
esac
