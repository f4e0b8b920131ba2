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
  chromium fonts-dejavu-core  # the browser tests/web drives through playwright-core, and a font
  zlib1g-dev  # PNG plots of bench/
  libspectra-dev  # the stability analysis: sparse shift-invert eigensolver (engine/src/stability.cpp)
  # clients/python (plateau_client) and its tests: installed into a venv made by Debian's
  # python3 with --system-site-packages (PEP 668), built offline by pip --no-build-isolation
  # with setuptools and wheel; websockets 10.4 (asyncio) for sessions, numpy for frame arrays,
  # pytest for its tests
  python3 python3-venv python3-pip python3-setuptools python3-wheel python3-websockets
  python3-numpy python3-pytest
  libpq-dev  # the PostgreSQL job store (plateau serve --store postgresql://...): libpq
  postgresql  # tests/deploy: a real PostgreSQL server (initdb, postgres) for two replicas
  haproxy  # tests/deploy: the replicas behind docker/haproxy.cfg, as deployed
  iproute2  # ss: tests/abuse reads the HTTP listen backlog
  clang-14 libclang-rt-14-dev  # the libFuzzer harnesses of tests/fuzz (ASan, UBSan, libFuzzer runtimes)
)
RUNTIME_PACKAGES=(
  # the shared libraries the plateau binary links (ldd build/server/plateau)
  libcpp-httplib0.11 libdraco7 libtinygltf2d libstb0 libspdlog1.10 libfmt9 libsqlite3-0
  libgomp1 libpq5 libssl3 libbrotli1 zlib1g ca-certificates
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

# Node.js and npm (tests and the web client): Debian's packages unless a node with npm is
# already installed (a Nodesource nodejs bundles npm and conflicts with Debian's npm package).
if [[ "${1:-}" != "--runtime" ]] && ! { command -v node >/dev/null && command -v npm >/dev/null; }; then
  for p in nodejs npm; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi

if ((${#missing[@]} == 0)); then
  echo "install-deps: all Debian packages already installed"
else
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# npm packages pinned in web/package-lock.json (glTF validator, web client, browser tests).
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [[ "${1:-}" != "--runtime" && -f "$here/web/package-lock.json" ]]; then
  if [[ -d "$here/web/node_modules" && "$here/web/node_modules/.package-lock.json" -nt "$here/web/package-lock.json" ]]; then
    echo "install-deps: web/node_modules is up to date"
  else
    echo "install-deps: npm ci in web/"
    (cd "$here/web" && npm ci --no-audit --no-fund)
  fi
fi
# npm packages pinned in tests/deploy/k8s-check/package-lock.json: kubernetes-models (the
# Kubernetes API schemas) and js-yaml, for the offline check of docker/k8s/.
if [[ "${1:-}" != "--runtime" && -f "$here/tests/deploy/k8s-check/package-lock.json" ]]; then
  k8s="$here/tests/deploy/k8s-check"
  if [[ -d "$k8s/node_modules" && "$k8s/node_modules/.package-lock.json" -nt "$k8s/package-lock.json" ]]; then
    echo "install-deps: tests/deploy/k8s-check/node_modules is up to date"
  else
    echo "install-deps: npm ci in tests/deploy/k8s-check/"
    (cd "$k8s" && npm ci --no-audit --no-fund)
  fi
fi
echo "install-deps: done"
