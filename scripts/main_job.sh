#!/usr/bin/env bash
# The main job: install, build, then run the default scenario (E-circle of the paper, all three
# stealth modes at paper scale) and write its results to out/paper_circle/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
./build/bin/stealthcov run configs/paper_circle.yaml --out out/paper_circle "$@"
