#!/usr/bin/env bash
# Builds the benchmarks in Release and runs them: Plateau against Surface Evolver side by side
#, the microbenchmarks with scaling exponents, the engine table, the frame
# table and the session table (a warm-started ring move to done over a real WebSocket).
# Writes bench/results/ (markdown, CSV, PNG plots) and prints every table.
# Not part of the tests or CI. On a shared, loaded 2-core machine the full run takes about an hour
# (the 8k class dominates: Evolver plain gradient and Plateau each 1-5 min per case); cut it with
# -- --gd-repeats 3,1,0 --sizes 0,1 and the like. --quick: about 3 minutes (session: 3 moves).
#
#   bench/run.sh [--quick] [--build-dir DIR] [--out DIR] [--plateau-density default|off]
#                [--only compare|micro|engine|frame|session] [-- extra plateau_bench_compare options]
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build="$here/build-bench"
out="$here/bench/results"
quick=()
session_quick=()
density=()
only=""
extra=()
while (($#)); do
  case "$1" in
    --quick) quick=(--quick); session_quick=(--moves 3) ;;
    --build-dir) build=$2; shift ;;
    --out) out=$2; shift ;;
    --plateau-density) density=(--plateau-density "$2"); shift ;;
    --only) only=$2; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,11p' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "run.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
command -v evolver >/dev/null || { echo "run.sh: evolver not found (Debian evolver-nox)" >&2; exit 1; }
evdir="$here/bench/evolver"  # Evolver datafiles and their recorded results
[[ -d "$evdir/fe" ]] || { echo "run.sh: no Evolver datafiles in $evdir" >&2; exit 1; }

cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release -DPLATEAU_BUILD_TESTS=OFF >/dev/null
cmake --build "$build" -j"$(nproc)" --target plateau_bench_compare plateau_bench_micro \
  plateau_bench_engine plateau_bench_frame plateau_bench_session >/dev/null
mkdir -p "$out"

git_rev=$(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo unknown)
if [[ -n "$(git -C "$here" status --porcelain 2>/dev/null | grep -v '^??' | grep -v ' bench/' || true)" ]]; then
  git_rev="$git_rev + uncommitted changes"
fi
export PLATEAU_BENCH_GIT="$git_rev"
machine() {
  echo "$(date -u '+%Y-%m-%d %H:%M:%S UTC'), nproc $(nproc), load average $(cut -d' ' -f1-3 /proc/loadavg), commit $git_rev"
}
echo "# Plateau benchmarks: $(machine)"
echo

run() {  # name, output file, command...
  local name=$1 file=$2; shift 2
  if [[ -n "$only" && "$only" != "$name" ]]; then return; fi
  local t0=$SECONDS
  { echo "<!-- $(machine) -->"; "$@"; } | tee "$out/$file"
  echo
  echo "($name: $((SECONDS - t0)) s)"
  echo
}

run micro micro.md "$build/bench/plateau_bench_micro" "${quick[@]}"
run engine engine.md "$build/bench/plateau_bench_engine" "${quick[@]}" "${density[@]}"
run frame frame.md "$build/bench/plateau_bench_frame" "${quick[@]}"
run session session.md "$build/bench/plateau_bench_session" "${session_quick[@]}"
# The side-by-side comparison writes compare.md itself (and compare.csv, the PNGs); its progress
# lines go to stderr.
if [[ -z "$only" || "$only" == compare ]]; then
  t0=$SECONDS
  "$build/bench/plateau_bench_compare" --evolver-dir "$evdir" --out "$out" "${quick[@]}" \
    "${density[@]}" "${extra[@]}"
  rm -rf "$out/work"
  echo
  echo "(compare: $((SECONDS - t0)) s)"
fi
echo "# done: $(machine)"
