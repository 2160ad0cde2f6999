#!/usr/bin/env bash
# Sets up, builds and flies the paper's two-step test in simulation (arguments go to `heli sim`).
set -euo pipefail
cd "$(dirname "$0")/.."
./scripts/build.sh
exec ./build/app/heli sim "$@"
