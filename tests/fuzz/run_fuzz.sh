#!/usr/bin/env bash
# The fuzzers from ctest (tests/CMakeLists.txt):
#   run_fuzz.sh build SOURCE_DIR BUILD_DIR CLANGXX [LAUNCHER]  configures and builds tests/fuzz
#   run_fuzz.sh run BUILD_DIR NAME CORPUS_DIR SECONDS          fuzzes NAME for SECONDS
# A run starts from a scratch copy of the committed seed corpus (the source tree is never
# written), replays every committed file first (each past crash is one of them), then fuzzes
# with ASan and UBSan for the bounded time. Any finding fails the test; the crashing input is
# kept under BUILD_DIR/artifacts. The final line gives executions per second and corpus size.
set -euo pipefail

case "${1:-}" in
  build)
    src=$2 build=$3 cxx=$4 launcher=${5:-}
    args=(-S "$src/tests/fuzz" -B "$build" -DCMAKE_CXX_COMPILER="$cxx")
    [[ -n "$launcher" ]] && args+=(-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher")
    cmake "${args[@]}"
    cmake --build "$build" -j2
    ;;
  run)
    build=$2 name=$3 seeds=$4 seconds=$5
    exe="$build/fuzz_$name"
    [[ -x "$exe" ]] || { echo "run_fuzz: $exe is missing (did fuzz_build pass?)" >&2; exit 1; }
    [[ -d "$seeds" ]] && compgen -G "$seeds/*" >/dev/null \
      || { echo "run_fuzz: no seed corpus in $seeds" >&2; exit 1; }
    work="$build/work/$name"
    rm -rf "$work"
    mkdir -p "$work/corpus" "$build/artifacts"
    cp "$seeds"/* "$work/corpus/"
    export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:allocator_may_return_null=1
    export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
    # Replay: every committed input once (past crashes are regression inputs).
    "$exe" "$seeds"/* > "$work/replay.log" 2>&1 \
      || { cat "$work/replay.log" >&2; echo "run_fuzz: $name: a committed input fails" >&2; exit 1; }
    status=0
    "$exe" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
      -print_final_stats=1 -artifact_prefix="$build/artifacts/$name-" "$work/corpus" \
      > "$work/fuzz.log" 2>&1 || status=$?
    if ((status != 0)); then
      tail -n 60 "$work/fuzz.log" >&2
      echo "run_fuzz: $name: finding (exit $status); input in $build/artifacts/" >&2
      exit 1
    fi
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/fuzz.log" | tail -1)
    rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$work/fuzz.log" | tail -1)
    files=$(find "$work/corpus" -type f | wc -l)
    bytes=$(du -sb "$work/corpus" | cut -f1)
    echo "run_fuzz: $name: ${seconds} s, ${execs:-?} executions, ${rate:-?} exec/s, corpus $(ls "$seeds" | wc -l) seeds -> $files files ($bytes bytes), no finding"
    ;;
  *)
    echo "usage: run_fuzz.sh build SOURCE BUILD CLANGXX [LAUNCHER] | run BUILD NAME CORPUS SECONDS" >&2
    exit 2
    ;;
esac
