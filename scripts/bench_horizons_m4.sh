#!/usr/bin/env bash
# The MPC step on the Cortex-M4 (float) over a grid of horizons (issue 12): one QEMU mps2-an386
# image per control horizon m, its MPC sized for exactly m, each flying every p and sample time
# (firmware/qemu/horizons_main.cpp) under `-icount shift=0`.
#   scripts/bench_horizons_m4.sh [--build-dir DIR] [--m LIST] [--p LIST] [--ts-us LIST] [--cpi X]
# Defaults: DIR ./build/firmware-horizons, m 1,2,3,5,7,10, p 10,20,50,100,150,200, Ts 50000,2000 us
# (20 Hz, 500 Hz), CPI 1.5. Writes DIR/horizons_m4.csv, horizons_m4.txt (printed) and
# horizons_m4.png, and names the largest tuning the board runs at each rate.
#
# Time on the K64F = instructions x CPI / 120 MHz. QEMU counts instructions, not cycles; the CPI is
# an assumption: the M4 issues most instructions in 1 cycle, loads and taken branches in 2-3, a
# float divide or square root in 14, and the K64F's flash (24 MHz) runs at 120 MHz through its
# prefetch buffer and cache. A tuning runs at a rate if, at that CPI, its worst step takes at most
# half the sample time (the other half is for the estimator, the link, the interrupts and an error
# in the CPI), its image fits the board (1 MiB flash, 256 KiB RAM, the stack high-water mark within
# the 16 KiB main stack), and configure() takes at most half the 2 s start-up watchdog.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build/firmware-horizons"
ms="1,2,3,5,7,10" ps="10,20,50,100,150,200" ts="50000,2000" cpi="1.5"
usage() { sed -n 2,8p "$0"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) build="$(realpath -m "$2")"; shift 2 ;;
    --m) ms="$2"; shift 2 ;;
    --p) ps="$2"; shift 2 ;;
    --ts-us) ts="$2"; shift 2 ;;
    --cpi) cpi="$2"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "bench_horizons_m4.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done
list() {  # list NAME VALUE MIN MAX: comma-separated integers in [MIN, MAX], or exit 2 naming it
  [[ "$2" =~ ^[0-9]+(,[0-9]+)*$ ]] || { echo "bench_horizons_m4.sh: $1 '$2': want comma-separated integers" >&2; exit 2; }
  local v; for v in ${2//,/ }; do
    [ "$v" -ge "$3" ] && [ "$v" -le "$4" ] || { echo "bench_horizons_m4.sh: $1 $v: must be in [$3, $4]" >&2; exit 2; }
  done
}
list --m "$ms" 1 10
list --p "$ps" 10 1000
list --ts-us "$ts" 1000 1000000
[[ "$cpi" =~ ^[0-9]+(\.[0-9]+)?$ ]] && awk -v c="$cpi" 'BEGIN { exit !(c >= 1 && c <= 10) }' ||
  { echo "bench_horizons_m4.sh: --cpi '$cpi': must be a number in [1, 10]" >&2; exit 2; }
for tool in arm-none-eabi-g++ arm-none-eabi-size qemu-system-arm gnuplot; do
  command -v "$tool" > /dev/null || { echo "bench_horizons_m4.sh: $tool not found (scripts/setup.sh installs it)" >&2; exit 1; }
done

mkdir -p "$build"
log="$build/bench.log"
: > "$log"
run() { "$@" >> "$log" 2>&1 || { echo "bench_horizons_m4.sh: '$*' failed, see $log" >&2; tail -20 "$log" >&2; exit 1; }; }
run cmake -S "$root/firmware" -B "$build" -DCMAKE_TOOLCHAIN_FILE="$root/firmware/cmake/arm-none-eabi.cmake" \
    "-DHELI_HORIZON_BENCH_M=${ms//,/;}" "-DHELI_HORIZON_BENCH_P=$ps" "-DHELI_HORIZON_BENCH_TS_US=$ts"
targets=()
for m in ${ms//,/ }; do targets+=(--target "heli_qemu_horizons_m$m"); done
run cmake --build "$build" -j"$(nproc)" "${targets[@]}"

raw="$build/horizons_m4.raw"
: > "$raw"
for m in ${ms//,/ }; do
  elf="$build/heli_qemu_horizons_m$m.elf"
  out="$build/horizons_m$m.out"
  qemu-system-arm -M mps2-an386 -display none -monitor none -serial stdio -semihosting-config enable=on,target=native \
    -no-reboot -icount shift=0 -kernel "$elf" < /dev/null | tr -d '\r' > "$out" ||
    { echo "bench_horizons_m4.sh: $elf failed under QEMU:" >&2; cat "$out" >&2; exit 1; }
  grep -q "RESULT: PASS" "$out" || { echo "bench_horizons_m4.sh: $elf: no RESULT: PASS" >&2; cat "$out" >&2; exit 1; }
  read -r text data bss < <(arm-none-eabi-size -B -d "$elf" | awk 'NR == 2 { print $1, $2, $3 }')
  awk -v text="$text" -v data="$data" -v bss="$bss" '
    /^heli_qemu_horizons:/ { for (i = 1; i <= NF; ++i) if (split($i, kv, "=") == 2) image[kv[1]] = kv[2] }
    /^point / {
      line = $0
      for (k in image) line = line " " k "=" image[k]
      print line " flash=" text + data " ram=" data + bss - image["bench_buffer_bytes"]
    }' "$out" >> "$raw"
done

csv="$build/horizons_m4.csv" txt="$build/horizons_m4.txt"
awk -v cpi="$cpi" -v csv="$csv" '
  function f(k) { return v[k] }
  function us(instructions) { return instructions * cpi / 120 }
  {
    delete v
    for (i = 2; i <= NF; ++i) { split($i, kv, "="); v[kv[1]] = kv[2] }
    n = ++rows
    for (k in v) cell[n, k] = v[k]
  }
  END {
    print "ts_ms,p,m,configure_instructions,configure_ms,free_n,free_median,free_worst,bound_n,bound_median," \
          "bound_worst,worst_instructions,worst_us,preview_median,preview_worst,preview_worst_us,max_iterations," \
          "stack_configure,stack_step,mpc_bytes,flash,ram,fits_board,runs_at_rate" > csv
    for (n = 1; n <= rows; ++n) {
      ts_ms = cell[n, "ts_us"] / 1000
      worst = cell[n, "free_worst"] > cell[n, "bound_worst"] ? cell[n, "free_worst"] : cell[n, "bound_worst"]
      stack = cell[n, "stack_configure"] > cell[n, "stack_step"] ? cell[n, "stack_configure"] : cell[n, "stack_step"]
      fits = cell[n, "flash"] <= 1048576 && cell[n, "ram"] <= 262144 && stack <= cell[n, "stack_bytes"] &&
             us(cell[n, "configure"]) <= 1e6
      runs = fits && us(worst) <= 0.5 * ts_ms * 1000
      printf "%g,%d,%d,%d,%.1f,%d,%d,%d,%d,%d,%d,%d,%.1f,%d,%d,%.1f,%d,%d,%d,%d,%d,%d,%s,%s\n", ts_ms, cell[n, "p"],
             cell[n, "m"], cell[n, "configure"], us(cell[n, "configure"]) / 1000, cell[n, "free_n"],
             cell[n, "free_median"], cell[n, "free_worst"], cell[n, "bound_n"], cell[n, "bound_median"],
             cell[n, "bound_worst"], worst, us(worst), cell[n, "preview_median"], cell[n, "preview_worst"],
             us(cell[n, "preview_worst"]), cell[n, "max_iterations"], cell[n, "stack_configure"],
             cell[n, "stack_step"], cell[n, "mpc_bytes"], cell[n, "flash"], cell[n, "ram"],
             (fits ? "yes" : "no"), (runs ? "yes" : "no") > csv
    }
  }' "$raw"

# The table, per sample time sorted by m then p, and the largest tuning (largest m, then p) that
# runs at each rate.
{
  echo "MPC step on the Cortex-M4 (QEMU mps2-an386, float, -icount shift=0): instructions per step,"
  echo "time at 120 MHz and CPI $cpi; 'free': no active constraint, 'bound': constraints active"
  echo "(two-step test in closed loop + 500 fixed random states); held set-point unless 'preview'."
  sort -t, -k1,1gr -k3,3n -k2,2n <(tail -n +2 "$csv") | awk -F, -v cpi="$cpi" '
    $1 != ts {
      ts = $1
      printf "\nTs = %g ms (%g Hz): a tuning runs if its worst step <= %g us (half the sample time)\n", ts, 1000 / ts, ts * 500
      printf "%4s %3s %11s %8s %13s %19s %13s %9s %17s %11s %6s %6s %7s %4s\n", "p", "m", "configure", "conf ms",
             "free med/wst", "bound n med/worst", "worst (us)", "preview", "preview worst us", "stack c/s",
             "MPC B", "flash", "RAM", "runs"
    }
    { printf "%4d %3d %11d %8.1f %6d/%-6d %4d %6d/%-7d %6d %6.1f %9d %17.1f %5d/%-5d %6d %6d %7d %4s\n", $2, $3, $4, $5,
             $7, $8, $9, $10, $11, $12, $13, $14, $16, $18, $19, $20, $21, $22, $24 }' 
  echo
  awk -F, 'NR > 1 && $24 == "yes" {
      if (!($1 in best) || $3 > bm[$1] || ($3 == bm[$1] && $2 > bp[$1])) { best[$1] = 1; bm[$1] = $3; bp[$1] = $2; bw[$1] = $13 }
    }
    NR > 1 { seen[$1] = 1 }
    END {
      for (ts in seen)
        if (ts in best)
          printf "largest tuning at %g Hz (Ts %g ms): p = %d, m = %d (worst step %.1f us of %g us)\n", 1000 / ts, ts, bp[ts], bm[ts], bw[ts], ts * 500
        else
          printf "largest tuning at %g Hz (Ts %g ms): none of the grid\n", 1000 / ts, ts
    }' "$csv" | sort -t' ' -k4,4n
} > "$txt"
cat "$txt"

# The plot: worst step (held set-point) and the previewed step's worst against p, one line per m,
# with each rate's budget; one panel per sample time.
png="$build/horizons_m4.png"
gp="$build/horizons_m4.gp"
{
  echo "set terminal pngcairo size 1400,560 font ',10'"
  echo "set output '$png'"
  echo "set datafile separator ','"
  echo "set multiplot layout 1,$(echo "${ts//,/ }" | wc -w)"
  echo "set logscale y; set grid; set key outside right top; set xlabel 'prediction horizon p'"
  echo "set ylabel 'instructions per MPC step (Cortex-M4, float)'"
  for t in ${ts//,/ }; do
    ts_ms=$(awk -v t="$t" 'BEGIN { printf "%g", t / 1000 }')
    budget=$(awk -v t="$t" -v c="$cpi" 'BEGIN { printf "%d", 0.5 * t * 120 / c }')
    echo "set title 'Ts = $ts_ms ms: worst held step (solid), worst previewed step (dashed); budget at CPI $cpi'"
    plot="plot $budget w l lw 2 lc 'black' dt 3 t 'half of Ts'"
    colour=0
    for m in ${ms//,/ }; do
      colour=$((colour + 1))
      sel="(\$1 == $ts_ms && \$3 == $m ? \$2 : 1/0)"
      plot+=", '$csv' u $sel:12 every ::1 w lp lc $colour pt 7 t 'm = $m'"
      plot+=", '$csv' u $sel:15 every ::1 w l lc $colour dt 2 notitle"
    done
    echo "$plot"
  done
  echo "unset multiplot"
} > "$gp"
gnuplot "$gp" 2> "$build/horizons_m4.gnuplot.log" || { echo "bench_horizons_m4.sh: gnuplot failed, see $build/horizons_m4.gnuplot.log" >&2; exit 1; }
echo "table: $csv, $txt; plot: $png"
