#!/usr/bin/env bash
# The firmware as its own cross build (arm-none-eabi): the K64F (at 115200 and 500000 baud) and QEMU images, their heap /
# exception / size checks, and the QEMU instruction-count bench, whose numbers it prints.
set -euo pipefail
source_dir="$1"
build_dir="$2"
cmake -S "$source_dir/firmware" -B "$build_dir" -DCMAKE_TOOLCHAIN_FILE="$source_dir/firmware/cmake/arm-none-eabi.cmake" > "$build_dir.configure.log"
cmake --build "$build_dir" -j"$(nproc)"
# The K64F image at a fast rate too (its divisor and rate are checked at compile time; FIFO path).
cmake -S "$source_dir/firmware" -B "$build_dir-500k" -DCMAKE_TOOLCHAIN_FILE="$source_dir/firmware/cmake/arm-none-eabi.cmake" \
      -DHELI_BAUD=500000 > "$build_dir-500k.configure.log"
cmake --build "$build_dir-500k" -j"$(nproc)" --target heli_k64f
ctest --test-dir "$build_dir" --output-on-failure -V | grep -E "instructions|flash|RAM|median|worst|Test +#|tests passed" || true
ctest --test-dir "$build_dir" --output-on-failure > /dev/null
cat "$build_dir"/heli_k64f.size.txt 2>/dev/null | head -20
