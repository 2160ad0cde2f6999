#!/usr/bin/env bash
# Installs the dependencies (if missing) and builds heli into ./build (Release).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
cmake --build build -j"$(nproc)"
