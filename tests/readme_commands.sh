#!/usr/bin/env bash
# Every command block of README.md (```sh fences) and firmware/README.md (indented blocks) runs as
# written, in a scratch folder that holds `build` (this build tree) and the sources (symlinks to
# the repository's folders), with build/app on PATH (the README writes both `build/app/heli` and
# `heli`), or is on the list below of commands left out, each with the test that runs it.
# A command in the READMEs that this list does not know fails the test: a new command must be
# run here or say why not.
#   readme_commands.sh REPO BUILD_DIR
set -uo pipefail
repo=$1
build=$2
scratch=$(mktemp -d /tmp/heli-readme-XXXX)
ln -s "$build" "$scratch/build"
for entry in "$repo"/*; do
  [ "$(basename "$entry")" = build ] || ln -s "$entry" "$scratch/$(basename "$entry")"
done
export PATH="$scratch/build/app:$PATH"

# Left out, and why (the text as written, comment removed).
skip_reason() {
  case $1 in
    "./scripts/sim.sh" | "./scripts/test.sh") echo "installs packages and builds: the suite itself is what they run" ;;
    "cmake --build build-fw -j2" | "ctest --test-dir build-fw" | "ctest --test-dir build-fw --output-on-failure" | \
      "cmake --build build-fw --target qemu_bench" | "cmake --build build-fw --target qemu_selftest")
      echo "the firmware build, its checks and QEMU runs: test firmware_cross_build" ;;
    "ctest --test-dir build -R firmware_cross_build -V") echo "is test firmware_cross_build" ;;
    "./scripts/bench.sh") echo "builds Release into build and times it: test bench_script" ;;
    "scripts/bench_horizons_m4.sh") echo "the whole grid (36 QEMU points, 6 images): test bench_horizons_m4 runs it on a 2 x 2 grid" ;;
    "heli setpoint --config secure.yaml --theta 0.1 --psi 0")
      echo "needs the secured run flying: test Security.WithSecurityOnAnOutsiderCannotDiscoverReadOrSetTheSetpoint" ;;
    "A\$ "* | "B\$ "*)
      echo "host A and host B of 'Across hosts': tests/two_hosts.sh runs them between two network namespaces (two_hosts_*)" ;;
    *) return 1 ;;
  esac
}

# The commands: fenced sh blocks of README.md, indented blocks of firmware/README.md.
extract() {
  awk '/^```sh/ {on = 1; next} /^```/ {on = 0} on' "$repo/README.md"
  awk '/^    [a-z.]/ && prev ~ /^$|^    / {print substr($0, 5)} {prev = $0}' "$repo/firmware/README.md" | grep -E '^(cmake|ctest) '
}

status=0
ran=0
# The run folder the placeholder heli-runs/<date-time> stands for: the README's `heli sim` writes
# one, but commands on a run may come before it in the text.
(cd "$scratch" && build/app/heli sim --record heli-runs/readme-run) > "$scratch/first-run.log" 2>&1 ||
  { echo "FAIL: build/app/heli sim"; tail -30 "$scratch/first-run.log"; exit 1; }
run_dir=heli-runs/readme-run
while IFS= read -r line; do
  cmd=$(echo "$line" | sed -E 's/[[:space:]]+#.*$//; s/^[[:space:]]+//; s/[[:space:]]+$//')
  [ -z "$cmd" ] && continue
  [[ $cmd == \#* ]] && continue
  if reason=$(skip_reason "$cmd"); then
    echo "left out: $cmd  ($reason)"
    continue
  fi
  # The placeholder stands for the run folder made above.
  cmd=${cmd//heli-runs\/<date-time>/$run_dir}
  echo "run: $cmd"
  if ! (cd "$scratch" && timeout 600 bash -c "$cmd") > "$scratch/out.log" 2>&1; then
    echo "FAIL: $cmd"
    tail -30 "$scratch/out.log"
    status=1
  fi
  ran=$((ran + 1))
done < <(extract)
# Commands must have been found (an extraction that finds nothing would pass anything).
[ "$ran" -ge 5 ] || { echo "FAIL: only $ran commands ran"; status=1; }
[ $status = 0 ] && rm -rf "$scratch"
exit $status
