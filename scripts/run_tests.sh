#!/usr/bin/env bash
# The whole test suite: install, build, then every GoogleTest case through CTest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 900
