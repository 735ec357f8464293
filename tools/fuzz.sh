#!/usr/bin/env bash
# Build the libFuzzer targets (fuzz/, clang with -fsanitize=fuzzer,address,undefined) and run
# each for SECONDS on a seed corpus made by fuzz_seeds, with its dictionary. A finding (a crash,
# a leak, an abort of a target's oracle) stops with the reproducer under build-fuzz/findings.
# Usage: tools/fuzz.sh [SECONDS per target, default 60] [target ...]
#   tools/fuzz.sh 20                  the smoke run of tools/test.sh
#   tools/fuzz.sh 3600 mesh http      an hour each for two targets
# The fuzz build keeps warnings as warnings (-DGM_WERROR=OFF): gcc is the build that gates them.
# Environment: FUZZ_JOBS (parallel libFuzzer workers per target, default 1), FUZZ_BUILD
# (build directory, default build-fuzz), FUZZ_RUNS (stop a target after this many executions
# even if SECONDS have not passed: FUZZ_RUNS=10000000 tools/fuzz.sh 3600 mesh).
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(mesh image constraints job http)
build=$(realpath -m "${FUZZ_BUILD:-build-fuzz}")
jobs=${FUZZ_JOBS:-1}
runs=${FUZZ_RUNS:-}

tools/deps.sh
mkdir -p "$build"
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGM_FUZZ=ON \
    -DGM_SANITIZE=address,undefined -DGM_BUILD_TESTS=OFF -DGM_BUILD_BENCH=OFF -DGM_WERROR=OFF \
    -DCMAKE_C_FLAGS="-UNDEBUG" >"$build/build.log" 2>&1 || { cat "$build/build.log"; exit 1; }
fi
cmake --build "$build" -j "$(nproc 2>/dev/null || echo 2)" \
  --target fuzz_seeds "${targets[@]/#/fuzz_}" >"$build/build.log" 2>&1 ||
  { tail -40 "$build/build.log"; exit 1; }

seeds="$build/seeds"
rm -rf "$seeds"
"$build/fuzz/fuzz_seeds" "$seeds"
dict_of() { case "$1" in mesh) echo "$PWD/fuzz/mesh.dict" ;;
  constraints|job) echo "$PWD/fuzz/json.dict" ;; http) echo "$PWD/fuzz/http.dict" ;; esac; }
seed_of() { case "$1" in *) echo "$seeds/$1" ;; esac; }

# a 16 MiB quarantine (default 256) halves the time spent faulting in fresh pages (measured on
# fuzz_mesh: 40000 runs in 7 s instead of 15); a use-after-free is still caught while the freed
# block is among the last 16 MiB freed
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:quarantine_size_mb=16:malloc_context_size=8
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
mkdir -p "$build/findings" "$build/corpus"
status=0
printf '%-12s %12s %10s %8s %9s\n' target executions exec/s cov findings
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  dict=$(dict_of "$t")
  log="$build/fuzz_$t.log"
  par=()
  [ "$jobs" -gt 1 ] && par=(-jobs="$jobs" -workers="$jobs")
  [ -n "$runs" ] && par+=(-runs="$runs")
  set +e
  # from the build directory: parallel jobs write their fuzz-N.log files there
  (cd "$build" && "$build/fuzz/fuzz_$t" "$corpus" "$(seed_of "$t")" -max_total_time="$secs" \
    -max_len=65536 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "${par[@]}" \
    -artifact_prefix="$build/findings/$t-" ${dict:+-dict="$dict"}) >"$log" 2>&1
  rc=$?
  set -e
  stats=$(cat "$log" "$build"/fuzz-*.log 2>/dev/null || true)
  rm -f "$build"/fuzz-*.log
  execs=$( (grep -o 'stat::number_of_executed_units: *[0-9]*' <<<"$stats" || true) |
    awk '{s+=$2} END {print s+0}')
  speed=$( (grep -o 'stat::average_exec_per_sec: *[0-9]*' <<<"$stats" || true) |
    awk '{s+=$2} END {print s+0}')
  cov=$( (grep -o 'cov: [0-9]*' <<<"$stats" || true) | tail -1 | awk '{print $2}')
  found=$(ls "$build/findings" | grep -c "^$t-" || true)
  printf '%-12s %12s %10s %8s %9s\n' "$t" "$execs" "$speed" "${cov:-?}" "$found"
  if [ $rc -ne 0 ] || [ "$found" -gt 0 ]; then
    echo "fuzz: $t found something (exit $rc); see $log and $build/findings/" >&2
    tail -30 "$log" >&2
    status=1
  fi
done
exit $status
