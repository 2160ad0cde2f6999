#!/usr/bin/env bash
# Sets up, builds and runs every test (unit, integration and end-to-end over real processes).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
ctest --test-dir build -j"$(nproc)" --output-on-failure
