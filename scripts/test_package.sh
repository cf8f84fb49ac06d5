#!/usr/bin/env bash
# The controller as a library, the way another project takes it: a core-only build (Eigen and
# oneTBB, nothing else), installed into a prefix, then examples/ configured and built from a separate
# directory against the installed package (find_package(stealthcov CONFIG)), and run.
# Usage: bash scripts/test_package.sh [WORK_DIR]   (default build-package/)
set -euo pipefail
cd "$(dirname "$0")/.."
work=$(realpath -m "${1:-build-package}")
rm -rf "$work"
start=$SECONDS
cmake -S . -B "$work/core" -G Ninja -DCMAKE_BUILD_TYPE=Release -DSTEALTHCOV_WITH_RECON=OFF \
  -DSTEALTHCOV_WITH_SERVE=OFF -DSTEALTHCOV_BUILD_TESTS=OFF -DSTEALTHCOV_BUILD_EXAMPLES=OFF \
  -DSTEALTHCOV_BUILD_BENCHMARKS=OFF
cmake --build "$work/core" --parallel "$(nproc)"
core_seconds=$((SECONDS - start))
cmake --install "$work/core" --prefix "$work/prefix"

cmake -S examples -B "$work/examples" -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH="$work/prefix"
cmake --build "$work/examples" --parallel "$(nproc)"
"$work/examples/example_01_one_step"
"$work/examples/example_02_circle" 30
"$work/examples/example_03_custom_operator"

echo "test_package: shared libraries of a core-only consumer (example_02_circle):"
ldd "$work/examples/example_02_circle"
echo "test_package: installed tree:"
(cd "$work/prefix" && find . -type f | sort)
echo "test_package: core-only build took ${core_seconds} s; examples built against the installed package and run"
