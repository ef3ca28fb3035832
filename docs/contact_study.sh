#!/usr/bin/env bash
# The contact-parameter study of the paper machine with its fixtured ring (docs/contact-study.md): the
# sweeps presets/sweeps/contact-stiffness.toml (Young's modulus 1e7 .. 3e11 Pa), contact-stiffness-soft-
# fill.toml (the same from another fill), contact-friction.toml and contact-restitution.toml, two seeds
# each, their plots and spectra, and the report with its tables and conclusions.
#
#   docs/contact_study.sh              # ~1.5-2 h on 2 cores: the two 3e11 Pa points take ~50 min each
#   OUT=out/contact-study docs/contact_study.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/contact-study}
cargo build --release --quiet --no-default-features --features plots
B=./target/release/vibrobowl
PLOTS=(--plot rollover --plot impact_speed_p90 --plot ring.sliding_work_per_area_j_m2 --plot ring.impact_energy_per_area_j_m2 --plot ring.mean_pressure_pa)
mkdir -p docs/contact-study
for s in contact-stiffness contact-stiffness-soft-fill contact-friction contact-restitution; do
  $B sweep "presets/sweeps/$s.toml" --out "$OUT/$s"
  $B sweep collect "$OUT/$s" "${PLOTS[@]}"
done
for s in stiffness friction restitution; do
  for f in "$OUT/contact-$s"/results*.png "$OUT/contact-$s"/spectra.png; do cp "$f" "docs/contact-study/$s-$(basename "$f")"; done
done
python3 docs/contact_tables.py "$OUT" > docs/contact-study.md
