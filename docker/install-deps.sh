#!/usr/bin/env bash
# Installs exactly the Debian 12 packages that Plateau's build, tests and benchmarks need.
# Used by the README's two commands, by CI (.ci/run) and by docker/Dockerfile.
# Idempotent: a second run finds everything installed and changes nothing.
# Usage: docker/install-deps.sh [--runtime]   (--runtime: only what the plateau binary needs)
set -euo pipefail

BUILD_PACKAGES=(
  build-essential cmake pkg-config ca-certificates git
  libeigen3-dev libopenmesh-dev libcpp-httplib-dev nlohmann-json3-dev
  libdraco-dev draco libtinygltf-dev libspdlog-dev doctest-dev liblbfgspp-dev
  libwebsocketpp-dev libasio-dev libsqlite3-dev
  evolver-nox
)
RUNTIME_PACKAGES=(
  libopenmesh-dev libcpp-httplib-dev libdraco-dev libspdlog1.10 libsqlite3-0 ca-certificates
)

if [[ "${1:-}" == "--runtime" ]]; then
  packages=("${RUNTIME_PACKAGES[@]}")
else
  packages=("${BUILD_PACKAGES[@]}")
fi

SUDO=""
if [[ "$(id -u)" != "0" ]]; then
  command -v sudo >/dev/null || { echo "install-deps: must run as root or with sudo" >&2; exit 1; }
  SUDO="sudo"
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
echo "install-deps: done"
