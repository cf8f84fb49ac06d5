#!/usr/bin/env bash
# scripts/sanitize.sh: the C++ test suite built with gcc's AddressSanitizer and
# UndefinedBehaviorSanitizer into build-asan/ and run under CTest; any report ends its test with a
# failure. Left out: the browser tests (web.*: a software-rendered Chromium against a sanitized
# server is minutes per test and checks the page, not the C++), ReducedPaperRoom and
# ReducedConditions (the end-to-end experiment, its reconstruction runs cell by cell; their C++ is
# covered by the recon and io tests), and
# ServerSecurity.AcceptsAgainAfterRunningOutOfDescriptors: the sanitizer runtime cannot check a
# process that is out of file descriptors. Its vptr check reads the vtable through
# IsAccessibleMemoryRange, which probes memory by writing it into a fresh pipe and returns false
# when pipe() fails, so every virtual call reports an invalid vptr (`<memory cannot be printed>`),
# first in Boost.Beast's async_base, then, suppressed, in TBB's ets_base. The test passes in the
# ordinary build, and the server's other descriptor paths run here.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$(id -u)" -eq 0 ]; then bash scripts/install_deps.sh; fi

launcher=()
if command -v ccache >/dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo "${launcher[@]}" \
  -DSTEALTHCOV_BUILD_BENCHMARKS=OFF -DSTEALTHCOV_WITH_PYTHON=OFF -DSTEALTHCOV_SANITIZE=address,undefined >/dev/null
cmake --build build-asan --parallel "$(nproc)"

# tests/ros2/CMakeLists.txt repeats these options for the tests that run a Fast DDS participant,
# with new_delete_type_mismatch off (a defect of Debian's Fast DDS 2.9.1; see there).
export ASAN_OPTIONS=abort_on_error=1:detect_stack_use_after_return=1:strict_string_checks=1
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
ctest --test-dir build-asan --output-on-failure --parallel "$(nproc)" --timeout 1800 \
  --exclude-regex '^(web\.|ReducedPaperRoom$|ReducedConditions$|ServerSecurity\.AcceptsAgainAfterRunningOutOfDescriptors$)'
