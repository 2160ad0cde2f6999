#!/usr/bin/env bash
# Installs every build and test dependency of heli from Debian packages.
# Idempotent: re-running only installs what is missing. Needs root (or sudo), no prompts.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools libssl-dev openssl cyclonedds-dev cyclonedds-tools
  libeigen3-dev libbullet-dev
  libyaml-cpp-dev libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  libwebsocketpp-dev libasio-dev nodejs
  libgtest-dev libgmock-dev libbenchmark-dev
  gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib qemu-system-arm
  clang-14 libclang-rt-14-dev
  gnuplot-nox tmux iproute2
)
# npm (the Foxglove client of the bridge test): Debian's package, unless a nodejs that bundles npm
# is already installed (it would conflict with Debian's npm).
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
echo "setup: installing ${missing[*]}"
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -q
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
