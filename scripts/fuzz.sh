#!/usr/bin/env bash
# scripts/fuzz.sh [SECONDS]: builds the libFuzzer targets of fuzz/ with clang, AddressSanitizer and
# UndefinedBehaviorSanitizer into build-fuzz/, and runs each for SECONDS (default 20) from its seed
# corpus fuzz/corpus/<target>/. Inputs that found new coverage go to build-fuzz/corpus/<target>/
# (kept between runs), crashing inputs of the last run to build-fuzz/findings/<target>/ beside its log.
# Exits non-zero when any target found a crash, an uncaught exception, a leak, a sanitizer report
# or an input that ran longer than 10 s. Reproduce a finding: build-fuzz/fuzz/<target> FILE.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-20}
targets=(fuzz_config fuzz_step fuzz_client_message fuzz_http_path)

launcher=()
if command -v ccache >/dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" \
  -DSTEALTHCOV_BUILD_TESTS=OFF -DSTEALTHCOV_BUILD_BENCHMARKS=OFF \
  -DSTEALTHCOV_WITH_PYTHON=OFF -DSTEALTHCOV_BUILD_EXAMPLES=OFF \
  -DSTEALTHCOV_BUILD_FUZZERS=ON -DSTEALTHCOV_SANITIZE=address,undefined >/dev/null
cmake --build build-fuzz --parallel "$(nproc)" --target "${targets[@]}"

export ASAN_OPTIONS=abort_on_error=1:detect_stack_use_after_return=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
status=0
for target in "${targets[@]}"; do
  corpus=build-fuzz/corpus/$target findings=build-fuzz/findings/$target
  rm -rf "$findings"  # this run's findings only; the corpus grows from run to run
  mkdir -p "$corpus" "$findings"
  log=$findings/run.log
  result=ok
  if ! "build-fuzz/fuzz/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$findings/" "$corpus" "fuzz/corpus/$target" >"$log" 2>&1; then
    result=FINDING
    status=1
  fi
  executions=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log")
  found=$(find "$findings" -type f ! -name run.log | wc -l)
  printf 'fuzz: %-20s %-7s executions %-9s corpus %-5s findings %s\n' "$target" "$result" \
    "${executions:-?}" "$(find "$corpus" -type f | wc -l)" "$found"
  if [ "$result" != ok ]; then
    grep -E -m1 -A30 'ERROR: |runtime error|terminate called|deadly signal|Test unit written' "$log" || tail -40 "$log"
  fi
done
exit $status
