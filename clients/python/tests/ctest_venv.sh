#!/usr/bin/env bash
# ctest glue for plateau_client (tests/CMakeLists.txt):
#   ctest_venv.sh setup VENV                 makes VENV with Debian's python3
#                                            (--system-site-packages: websockets, numpy, pytest)
#                                            and installs clients/python into it, offline
#   ctest_venv.sh run VENV N PLATEAU [ARGS]  runs pytest (ARGS: files, -k ...) from VENV against
#                                            the plateau binary; fails unless N tests passed
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
package=$(cd "$here/.." && pwd)
mode=$1 venv=$(realpath -m "$2")
case "$mode" in
  setup)
    rm -rf "$venv"
    /usr/bin/python3 -m venv --system-site-packages "$venv"
    # pip builds in the source folder; build a copy so the checkout stays clean.
    src="$venv/src/plateau_client"
    mkdir -p "$src"
    cp -r "$package/pyproject.toml" "$package/README.md" "$package/plateau_client" "$src/"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --root-user-action=ignore \
      --no-build-isolation \
      --no-index "$src"
    "$venv/bin/python" -c 'import plateau_client, sys; print("plateau_client", plateau_client.__version__, "in", sys.prefix)'
    ;;
  run)
    required=$3 plateau=$4
    shift 4
    cd "$here"
    # The installed package, not the source folder, is what the tests import.
    export PLATEAU_EXPECT_VENV="$venv"
    export PYTHONDONTWRITEBYTECODE=1  # no __pycache__ in the checkout
    status=0
    "$venv/bin/python" -m pytest -p no:cacheprovider -q -rs "--plateau=$plateau" \
      "--require-passed=$required" "$@" || status=$?
    # pytest's 5 (nothing collected) and every other non-zero status fail the test.
    exit "$status"
    ;;
  *)
    echo "usage: ctest_venv.sh setup VENV | run VENV N PLATEAU [PYTEST ARGS]" >&2
    exit 2
    ;;
esac
