#!/usr/bin/env bash
# The finishing study (docs/finishing-study.md): the paper machine with a fixtured steel ring, phase angle
# x shaft speed x two seeds, then three phases at a 10x stiffer modulus; plots and tables from the sweeps.
#
#   docs/finishing_study.sh            # ~16 min on 2 cores for the main sweep, ~12 for the stiff one
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out}
cargo build --release --quiet
B=${CARGO_TARGET_DIR:-target}/release/vibrobowl
$B sweep presets/sweeps/finishing.toml --out "$OUT/finishing"
$B sweep presets/sweeps/finishing-stiff.toml --out "$OUT/finishing-stiff"
metrics="ring.impact_energy_per_area_j_m2 ring.sliding_work_per_area_j_m2 ring.energy_per_area_cov ring.low_intensity_area_fraction circulation"
$B sweep collect "$OUT/finishing" $(for m in $metrics; do printf -- '--plot %s ' "$m"; done)
$B sweep collect "$OUT/finishing-stiff"
mkdir -p docs/study/finishing
cp "$OUT/finishing/results.csv" docs/study/finishing/results.csv
cp "$OUT/finishing-stiff/results.csv" docs/study/finishing/results-stiff.csv
for m in $metrics; do cp "$OUT/finishing/results_${m//./-}.png" docs/study/finishing/; done
# the tables of docs/finishing-study.md: mean and half range over the seeds
python3 docs/finishing_tables.py docs/study/finishing/results.csv docs/study/finishing/results-stiff.csv
