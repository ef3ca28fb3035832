#!/usr/bin/env bash
# Regenerates the full study reports in docs/study/ (a few minutes on 2 cores):
#   docs/study/convergence.{md,csv}, convergence_dt.png, convergence_wall.png
#   docs/study/stability.{md,csv}
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
./target/release/vibrobowl study convergence --out docs/study
./target/release/vibrobowl study stability --out docs/study
rm -rf docs/study/runs
